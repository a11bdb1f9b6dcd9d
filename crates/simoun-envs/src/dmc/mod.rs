//! The six DeepMind Control Suite tasks of the paper, on mujoco-rs.
//!
//! Same task logic as dm_control (`suite/*.py`): physics and control timesteps, initial-state
//! randomisation, rewards with `tolerance` shapes, episode length, and dm_control's legacy
//! step order. Models are dm_control's own suite XMLs, loaded from the project venv.

mod appearance;
mod assets;
mod ball_in_cup;
mod cartpole;
mod cheetah;
mod finger;
mod physics;
mod reacher;
mod render;
mod task;
mod tolerance;
mod walker;

pub use appearance::{
    Appearance, COLOR_SET_SIZE, EASY_COLOR_RANGE, GREEN_SCREEN, Rgb, SceneColors,
};
pub use assets::{SUITE_DIR_VAR, suite_dir};
pub use ball_in_cup::BallInCupCatch;
pub use cartpole::CartpoleSwingup;
pub use cheetah::CheetahRun;
pub use finger::FingerSpin;
pub use physics::Physics;
pub use reacher::ReacherEasy;
pub use render::{Camera, RenderQuality, crop_to_chw};
pub use task::{Task, TaskInfo};
pub use tolerance::{Sigmoid, tolerance};
pub use walker::WalkerWalk;

use crate::{ActionSpec, Env, EnvError, EnvSpec, Observation, ObservationKind, Outcome, Pixels};
use rand::SeedableRng;
use rand::rngs::StdRng;
use std::path::PathBuf;

/// Every task this module provides, in the paper's order.
pub const TASKS: [TaskInfo; 6] = [
    CartpoleSwingup::INFO,
    ReacherEasy::INFO,
    CheetahRun::INFO,
    WalkerWalk::INFO,
    FingerSpin::INFO,
    BallInCupCatch::INFO,
];

/// The static facts of a task by name (`ball_in_cup-catch` is accepted for
/// `ball-in-cup-catch`).
pub fn task_info(name: &str) -> Result<TaskInfo, EnvError> {
    let wanted = name.replace('_', "-");
    TASKS
        .iter()
        .find(|t| t.name == wanted)
        .copied()
        .ok_or_else(|| EnvError::UnknownTask {
            name: name.into(),
            valid: TASKS.iter().map(|t| t.name).collect(),
        })
}

fn make_task(name: &str, physics: &Physics) -> Result<Box<dyn Task>, EnvError> {
    Ok(match name {
        "cartpole-swingup" => Box::new(CartpoleSwingup::new(physics)?),
        "reacher-easy" => Box::new(ReacherEasy::new(physics)?),
        "cheetah-run" => Box::new(CheetahRun::new(physics)?),
        "walker-walk" => Box::new(WalkerWalk::new(physics)?),
        "finger-spin" => Box::new(FingerSpin::new(physics)?),
        "ball-in-cup-catch" => Box::new(BallInCupCatch::new(physics)?),
        _ => unreachable!("task_info validated the name"),
    })
}

/// What a [`DmcEnv`] observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DmcObservation {
    /// One rendered RGB frame per step.
    Pixels,
    /// dm_control's state observation, flattened.
    State,
}

/// How to build a [`DmcEnv`].
#[derive(Debug, Clone, PartialEq)]
pub struct DmcConfig {
    /// Task name, e.g. `cheetah-run`.
    pub task: String,
    /// Pixels or state.
    pub observation: DmcObservation,
    /// Square render size before cropping (100 in the paper).
    pub render_size: usize,
    /// Square frame size after the center crop (84 in the paper).
    pub frame_size: usize,
    /// Camera id (0 as in CURL/DrQ; the quadruped would use 2).
    pub camera: usize,
    /// Render quality.
    pub quality: RenderQuality,
    /// dm_control's suite directory; `None` finds it (see [`suite_dir`]).
    pub suite_dir: Option<PathBuf>,
    /// The scene's colours (DMControl-GB's colour modes and green screen); pixels only.
    pub colors: SceneColors,
}

impl DmcConfig {
    /// The paper's pixel setup for `task`: 100x100 rendered, 84x84 crop, camera 0.
    pub fn pixels(task: &str) -> Self {
        Self {
            task: task.into(),
            observation: DmcObservation::Pixels,
            render_size: 100,
            frame_size: 84,
            camera: 0,
            quality: RenderQuality::Dmc,
            suite_dir: None,
            colors: SceneColors::Dmc,
        }
    }

    /// State observations for `task` (no renderer is created).
    pub fn state(task: &str) -> Self {
        Self {
            observation: DmcObservation::State,
            ..Self::pixels(task)
        }
    }
}

/// One dm_control task as an [`Env`]; a step is one control step (no action repeat).
pub struct DmcEnv {
    task: Box<dyn Task>,
    physics: Physics,
    camera: Option<Camera>,
    colors: SceneColors,
    recolorer: Option<appearance::Recolorer>,
    color_set: Vec<Appearance>,
    resets: u64,
    rng: StdRng,
    spec: EnvSpec,
    n_sub_steps: usize,
    step_limit: f64,
    step_count: usize,
    running: bool,
}

impl DmcEnv {
    /// Loads the task's model and, for pixel observations, creates its renderer.
    pub fn new(config: &DmcConfig) -> Result<Self, EnvError> {
        let info = task_info(&config.task)?;
        let dir = match &config.suite_dir {
            Some(d) => d.clone(),
            None => suite_dir()?,
        };
        let mut physics = Physics::from_xml(&dir.join(info.xml))?;
        let task = make_task(info.name, &physics)?;
        let timestep = physics.timestep();
        let n_sub_steps = match info.control_timestep {
            Some(c) => (c / timestep).round() as usize,
            None => 1,
        };
        // dm_control compares the step count with this float, so keep its exact value.
        let step_limit = info.time_limit / (timestep * n_sub_steps as f64);
        let nu = physics.model().ffi().nu as usize;
        let (camera, observation) = match config.observation {
            DmcObservation::Pixels => (
                Some(Camera::new(
                    &mut physics,
                    config.camera,
                    config.render_size,
                    config.frame_size,
                    config.quality,
                )?),
                ObservationKind::Pixels {
                    frames: 1,
                    channels: 3,
                    height: config.frame_size,
                    width: config.frame_size,
                },
            ),
            DmcObservation::State => {
                physics.reset();
                let dim = task.state(&physics).len();
                (None, ObservationKind::State { dim })
            }
        };
        let recolorer = match (config.colors, config.observation) {
            (SceneColors::Dmc, _) => None,
            (_, DmcObservation::State) => {
                return Err(EnvError::InvalidOption {
                    option: "colors",
                    reason: "colour and video modes change what is rendered: they need pixel observations".into(),
                });
            }
            (_, DmcObservation::Pixels) => {
                Some(appearance::Recolorer::new(&dir.join(info.xml), &physics)?)
            }
        };
        let color_set = match config.colors {
            SceneColors::Random { hard, .. } => Appearance::color_set(hard),
            _ => Vec::new(),
        };
        let spec = EnvSpec {
            name: info.name.into(),
            action: ActionSpec::continuous(nu),
            observation,
            max_episode_steps: step_limit.ceil() as usize,
        };
        let mut env = Self {
            task,
            physics,
            camera,
            colors: config.colors,
            recolorer,
            color_set,
            resets: 0,
            rng: StdRng::seed_from_u64(0),
            spec,
            n_sub_steps,
            step_limit,
            step_count: 0,
            running: false,
        };
        if let SceneColors::GreenScreen { floor } = env.colors {
            env.set_appearance(&Appearance::green_screen(floor))?;
        }
        Ok(env)
    }

    /// Sets the scene's colours from now on (a pixel env made with colours other than
    /// [`SceneColors::Dmc`]; the colour modes set them again at each reset).
    pub fn set_appearance(&mut self, appearance: &Appearance) -> Result<(), EnvError> {
        match (&mut self.recolorer, &mut self.camera) {
            (Some(r), Some(camera)) => r.apply(appearance, &mut self.physics, camera),
            _ => Err(EnvError::InvalidOption {
                option: "colors",
                reason: "set_appearance needs a pixel env made with colours other than dmc".into(),
            }),
        }
    }

    /// The task's static facts.
    pub fn info(&self) -> TaskInfo {
        self.task.info()
    }

    /// Physics steps per control step.
    pub fn n_sub_steps(&self) -> usize {
        self.n_sub_steps
    }

    /// The simulation (read-only), e.g. for logging the state.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The simulation, mutably: for parity checks that impose a state from elsewhere.
    pub fn physics_mut(&mut self) -> &mut Physics {
        &mut self.physics
    }

    /// The task's reward for the current state.
    pub fn reward(&self) -> f64 {
        self.task.reward(&self.physics)
    }

    /// The full-size render (before the crop), HWC, for parity checks against dm_control.
    pub fn render_full(&mut self) -> Result<Vec<u8>, EnvError> {
        let camera = self.camera.as_mut().ok_or(EnvError::InvalidOption {
            option: "observation",
            reason: "render_full needs a pixel environment".into(),
        })?;
        camera.render_full(&mut self.physics)
    }

    fn observation(&mut self) -> Result<Observation, EnvError> {
        match &mut self.camera {
            Some(camera) => Ok(Observation::Pixels(camera.render(&mut self.physics)?)),
            None => Ok(Observation::State(
                self.task
                    .state(&self.physics)
                    .into_iter()
                    .map(|v| v as f32)
                    .collect(),
            )),
        }
    }
}

impl Env for DmcEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        if let Some(seed) = seed {
            self.rng = StdRng::seed_from_u64(seed);
        }
        if let SceneColors::Random { seed: stream, .. } = self.colors {
            let key = crate::episode_key::episode_key(stream, seed, self.resets);
            let appearance = self.color_set[appearance::color_index(key)];
            self.set_appearance(&appearance)?;
        }
        self.resets += 1;
        self.physics.reset();
        self.task
            .initialize_episode(&mut self.physics, &mut self.rng)?;
        self.physics.forward_without_actuation();
        self.step_count = 0;
        self.running = true;
        self.observation()
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        if !self.running {
            return Err(EnvError::NeedsReset {
                task: self.spec.name.clone(),
            });
        }
        self.spec.action.validate(&self.spec.name, action)?;
        self.physics.set_control(action);
        self.physics.step(self.n_sub_steps);
        if self.physics.diverged() {
            self.running = false;
            return Err(EnvError::Physics {
                task: self.spec.name.clone(),
                reason: "the simulation diverged (NaN or infinite state)".into(),
            });
        }
        let reward = self.task.reward(&self.physics);
        self.step_count += 1;
        let truncated = self.step_count as f64 >= self.step_limit;
        self.running = !truncated;
        Ok(Outcome {
            reward,
            terminated: false,
            truncated,
            discount: 1.0,
        })
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        self.observation()
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        match &mut self.camera {
            Some(camera) => camera.render(&mut self.physics),
            None => Err(EnvError::InvalidOption {
                option: "observation",
                reason: "render() needs a pixel environment (observation = pixels)".into(),
            }),
        }
    }
}
