//! DrawerWorld (Wang et al. 2021, supplementary Table A5): Meta-World's drawer tasks seen
//! from a fixed camera, trained on one table texture and tested on others.
//!
//! `drawer-open` and `drawer-close` are Meta-World's `drawer-open-v3` / `drawer-close-v3`
//! (its dense reward, 4-d action: hand motion and gripper, 500-step episodes), rendered
//! from the `corner` camera. Each reset draws the drawer's position from the reset seed.
//! The table-top texture is `grid` (training) or `fabric`, `metal`, `wood` (testing), or
//! any image a user gives. The episode counts as a success if the drawer reaches its goal
//! at any step (Meta-World's `info["success"]`); evaluation reports the percentage.

use super::adapter::{FrameSource, GymConfig, GymEnv, ImageLayout};
use crate::{Env, EnvError, EnvSpec, Observation, Outcome, Pixels};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The drawer tasks, by the names `--task` takes.
pub const DRAWER_TASKS: [&str; 2] = ["drawer-open", "drawer-close"];

/// Whether `task` is one of the DrawerWorld tasks.
pub fn is_drawer_task(task: &str) -> bool {
    DRAWER_TASKS.contains(&task)
}

/// The table's texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TableTexture {
    /// Light lines on grey tiles, drawn by simoun (the training texture).
    #[default]
    Grid,
    /// Meta-World's `navy_blue.png`, a woven blue cloth (test).
    Fabric,
    /// Meta-World's `metal.png`, brushed steel (test).
    Metal,
    /// Meta-World's `wood.png`, planks (test).
    Wood,
}

impl TableTexture {
    /// Every texture, training one first.
    pub const ALL: [TableTexture; 4] = [Self::Grid, Self::Fabric, Self::Metal, Self::Wood];

    /// The name configs use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Grid => "grid",
            Self::Fabric => "fabric",
            Self::Metal => "metal",
            Self::Wood => "wood",
        }
    }
}

/// How DrawerWorld frames are rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DrawerRender {
    /// Meta-World's own visual settings: three shadow-casting lights, mirrors (the floor,
    /// the table's rim), 4x multisampling; about 150 ms a frame on a 2-core software
    /// renderer.
    #[default]
    Metaworld,
    /// Shadows, mirrors and multisampling off: about 10x cheaper, visibly flatter. For
    /// pipeline checks and quick experiments.
    Fast,
}

impl DrawerRender {
    /// The name configs use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Metaworld => "metaworld",
            Self::Fast => "fast",
        }
    }
}

/// The settings of a DrawerWorld task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DrawerConfig {
    /// The table's texture.
    pub texture: TableTexture,
    /// An image file (PNG or JPEG) used as the table's texture instead of `texture`: a
    /// user's own copy of a benchmark's texture.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub texture_image: Option<PathBuf>,
    /// The Meta-World camera the frames come from.
    pub camera: String,
    /// Frame height.
    pub height: usize,
    /// Frame width.
    pub width: usize,
    /// Env steps per episode (Meta-World allows at most 500).
    pub episode_steps: usize,
    /// Meta-World's rendering or the fast one.
    pub render: DrawerRender,
}

impl Default for DrawerConfig {
    fn default() -> Self {
        Self {
            texture: TableTexture::Grid,
            texture_image: None,
            camera: "corner".into(),
            height: 84,
            width: 84,
            episode_steps: 500,
            render: DrawerRender::Metaworld,
        }
    }
}

impl DrawerConfig {
    /// Meta-World's longest episode.
    pub const MAX_EPISODE_STEPS: usize = 500;

    /// The gymnasium config of `task` (also used by the plain-Python benchmark).
    pub fn gym_config(&self, task: &str) -> GymConfig {
        GymConfig {
            name: task.into(),
            id: "simoun/DrawerWorld-v0".into(),
            imports: vec!["simoun_drawer_world".into()],
            kwargs: serde_json::json!({
                "task": task,
                "texture": self.texture.name(),
                "texture_path": self.texture_image.as_ref().map(|p| p.display().to_string()),
                "camera": self.camera,
                "width": self.width,
                "height": self.height,
                "quality": self.render.name(),
            }),
            frames: FrameSource::Render,
            layout: ImageLayout::Hwc,
            height: self.height,
            width: self.width,
            max_episode_steps: self.episode_steps,
            allow_blank_frames: false,
        }
    }

    /// Checks the values before Python is started, naming the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |reason: String| {
            Err(EnvError::Gym {
                task: "drawer".into(),
                reason,
            })
        };
        if self.episode_steps == 0 || self.episode_steps > Self::MAX_EPISODE_STEPS {
            return bad(format!(
                "drawer.episode_steps must be 1 to {}, got {}",
                Self::MAX_EPISODE_STEPS,
                self.episode_steps
            ));
        }
        if self.height < 16 || self.width < 16 {
            return bad(format!(
                "drawer.height/width: frames must be at least 16x16, got {}x{}",
                self.height, self.width
            ));
        }
        if self.camera.trim().is_empty() {
            return bad("drawer.camera must name a Meta-World camera (e.g. corner)".into());
        }
        if let Some(path) = &self.texture_image
            && !path.is_file()
        {
            return bad(format!(
                "drawer.texture_image: {} is not a file",
                path.display()
            ));
        }
        Ok(())
    }
}

/// A DrawerWorld task behind [`Env`], with the episode's success as its measure.
#[derive(Debug)]
pub struct DrawerEnv {
    gym: GymEnv,
    success: bool,
}

impl DrawerEnv {
    /// Makes `task` (`drawer-open` or `drawer-close`).
    pub fn new(task: &str, config: &DrawerConfig) -> Result<Self, EnvError> {
        if !is_drawer_task(task) {
            return Err(EnvError::Gym {
                task: task.into(),
                reason: format!("not a DrawerWorld task; known: {}", DRAWER_TASKS.join(", ")),
            });
        }
        config.validate()?;
        let gym = GymEnv::new(config.gym_config(task))?;
        Ok(Self {
            gym,
            success: false,
        })
    }

    /// Meta-World's 39-d state after the last reset or step (hand position, gripper,
    /// drawer handle position, ...): what a scripted controller reads; the agent sees
    /// only frames.
    pub fn state(&self) -> Result<Vec<f64>, EnvError> {
        self.gym.observation_values()
    }

    /// Whether the drawer reached its goal at some step of this episode.
    pub fn success(&self) -> bool {
        self.success
    }
}

impl Env for DrawerEnv {
    fn spec(&self) -> &EnvSpec {
        self.gym.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let obs = self.gym.reset(seed)?;
        self.success = false;
        Ok(obs)
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let outcome = self.gym.act(action)?;
        self.success = self
            .gym
            .flag("episode_success", "reading the success flag")?;
        Ok(outcome)
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        self.gym.observe()
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        self.gym.render()
    }

    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        vec![("success_pct", if self.success { 100.0 } else { 0.0 })]
    }
}
