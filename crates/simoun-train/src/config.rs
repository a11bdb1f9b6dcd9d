//! One config with every hyperparameter: Table A2's defaults per domain, loadable from
//! TOML, overridable with `--set key=value`, written beside the run.

use crate::eval_setting::EvalSetting;
use serde::{Deserialize, Serialize};
use simoun_envs::DistractionMode;
use simoun_envs::dmc::{RenderQuality, task_info};
use simoun_envs::gym::driving::DRIVING;
use simoun_envs::gym::{
    AtariConfig, DRAWER_TASKS, DrawerConfig, DrivingConfig, TableTexture, is_atari_task,
    is_drawer_task,
};
use simoun_envs::optical_flow::FarnebackParams;
use simoun_envs::wrappers::WeatherConfig;
use simoun_sac::AgentConfig;
use simoun_spr::SprConfig;
use std::path::{Path, PathBuf};

/// What the agent observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObservationMode {
    /// Rendered frames through the dual-path encoder (Simoun).
    Pixels,
    /// State vectors with plain SAC (a fast check of the RL core).
    State,
}

/// What the trainer does when an update meets a NaN or infinite loss (no optimizer has
/// stepped on it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NonFinitePolicy {
    /// Stop the run with an error naming the loss; the last checkpoint stays.
    #[default]
    Stop,
    /// Drop that update and go on (counted in `train.csv`'s `skipped_updates`).
    SkipUpdate,
}

/// DMControl-GB's setting of the training env, and where the video modes' clips are.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistractionConfig {
    /// `train` (dm_control's scene), `color-easy`, `color-hard`, `video-easy` or
    /// `video-hard`: the setting the agent trains in (Table A3 trains in `video-hard`).
    pub mode: DistractionMode,
    /// The folder holding `video_easy/` and `video_hard/` (DMControl-GB's `data` folder);
    /// unset: the stand-in set in `.deps/dmcgb-standin`, written on first use.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub videos: Option<PathBuf>,
}

impl DistractionConfig {
    /// True for dm_control's scene and no clip folder (what older configs meant).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// The learning algorithm of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// SAC (continuous, or discrete for Atari) with the `[agent]` table: Simoun and its
    /// SAC baselines.
    #[default]
    Sac,
    /// SPR (Schwarzer et al. 2021) with the `[spr]` table, on Atari only: the baseline of
    /// Table A6 (`--agent spr`). The `[agent]` table is not used.
    Spr,
}

impl Algorithm {
    fn is_sac(&self) -> bool {
        *self == Self::Sac
    }
}

/// A training run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// The learning algorithm: `sac` (default) or `spr`.
    #[serde(default, skip_serializing_if = "Algorithm::is_sac")]
    pub algorithm: Algorithm,
    /// Task name.
    pub task: String,
    /// Seed of everything random in the run.
    pub seed: u64,
    /// Pixels or state.
    pub observation: ObservationMode,
    /// Square render size before the center crop (DMControl).
    pub render_size: usize,
    /// Square frame size after the crop (DMControl).
    pub frame_size: usize,
    /// Render quality (`dmc` as published, or `fast`; DMControl).
    pub render_quality: RenderQuality,
    /// The driving task's settings (used when `task = "driving"`).
    #[serde(default)]
    pub driving: DrivingConfig,
    /// The DrawerWorld tasks' settings (used when `task` is `drawer-open` or
    /// `drawer-close`).
    #[serde(default)]
    pub drawer: DrawerConfig,
    /// The Atari-100k settings (used when `task` is `atari-GAME`).
    #[serde(default)]
    pub atari: AtariConfig,
    /// The table textures each evaluation of a DrawerWorld task runs its episodes on, one
    /// `eval.csv` row per texture and evaluation (Table A5: `["grid", "fabric"]`); empty:
    /// the training texture only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub eval_textures: Vec<TableTexture>,
    /// Draw changing weather on the frames (Table A3's harder setting).
    #[serde(default)]
    pub variable_weather: bool,
    /// The weather's effects and seed (used when `variable_weather = true`).
    #[serde(default)]
    pub weather: WeatherConfig,
    /// **[R]** The Farnebäck flow's settings, OpenCV's argument names (used when
    /// `agent.encoder.motion_input = "optical-flow"`; absent: OpenCV's tutorial values).
    #[serde(default, skip_serializing_if = "is_default_flow")]
    pub optical_flow: FarnebackParams,
    /// DMControl-GB's colour and video settings of the training env (DMControl pixels).
    #[serde(default, skip_serializing_if = "DistractionConfig::is_default")]
    pub distraction: DistractionConfig,
    /// The settings each evaluation runs its episodes in, one `eval.csv` row per mode and
    /// evaluation (Fig. 8: `["train", "color-easy", "color-hard", "video-easy",
    /// "video-hard"]`); empty: the training setting only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub eval_modes: Vec<DistractionMode>,
    /// Inner steps per agent step.
    pub action_repeat: usize,
    /// Environment steps (action repeat counted) to train for.
    pub total_env_steps: u64,
    /// Transitions (agent steps, each `action_repeat` env steps) of uniformly random
    /// actions before learning; updates start once this many are stored (the
    /// supplementary's 1000, CURL's and DrQ's seed steps).
    pub init_transitions: u64,
    /// Replay capacity in transitions.
    pub replay_capacity: usize,
    /// Batch size.
    pub batch_size: usize,
    /// Evaluate every this many environment steps.
    pub eval_every: u64,
    /// Episodes per evaluation (mean action).
    pub eval_episodes: usize,
    /// The probability that an evaluation step takes a uniformly random action instead
    /// of the deterministic one (Atari's epsilon-greedy evaluation; 0 elsewhere).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub eval_epsilon: f64,
    /// Save each evaluation's first episode as `videos/eval-ENVSTEP.gif` (pixel runs).
    #[serde(default)]
    pub eval_video: bool,
    /// Checkpoint every this many environment steps (and at the end).
    pub checkpoint_every: u64,
    /// Compute backend: `flex` (default), `ndarray`, or `wgpu` / `cuda` when built with them.
    pub backend: String,
    /// What a NaN or infinite loss does: `stop` the run (default) or `skip-update`.
    #[serde(default)]
    pub on_nonfinite: NonFinitePolicy,
    /// Keep the checkpoint before the last as `checkpoint.old` (twice the disk), so that
    /// a damaged last checkpoint leaves one to resume from.
    #[serde(default)]
    pub keep_previous_checkpoint: bool,
    /// Also keep each checkpoint's `state.bin` (weights, optimizer moments, counters; no
    /// replay) as `checkpoints/env-step-N.bin`, for `simoun eval --checkpoint N`.
    #[serde(default)]
    pub keep_checkpoint_weights: bool,
    /// Run every parallel loop on one thread, so that sums are added in one order: two
    /// runs of one seed, and a killed-and-resumed run, are then bit-identical (at about
    /// half the speed on two cores; docs/reliability.md).
    #[serde(default)]
    pub deterministic: bool,
    /// The agent.
    pub agent: AgentConfig,
    /// SPR's settings (used when `algorithm = "spr"`; absent: SPR's defaults). The run's
    /// `batch_size`, `init_transitions` and `eval_epsilon` must equal their copies here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spr: Option<SprConfig>,
}

/// A config that cannot be used, naming the key and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A file could not be read or parsed.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: String,
        /// What went wrong (the TOML error names the key and line).
        reason: String,
    },
    /// A `--set` override is malformed or names an unknown key.
    #[error("--set {assignment}: {reason}")]
    Override {
        /// The override as given.
        assignment: String,
        /// What went wrong.
        reason: String,
    },
    /// A value is out of range.
    #[error("config key `{key}`: {reason}")]
    Invalid {
        /// The key.
        key: String,
        /// What was expected.
        reason: String,
    },
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The first item of `items` that an earlier one equals (a setting listed twice).
fn first_repeat<T: PartialEq>(items: &[T]) -> Option<&T> {
    items
        .iter()
        .enumerate()
        .find_map(|(i, x)| items[..i].contains(x).then_some(x))
}

impl TrainConfig {
    /// The settings evaluations run in, in `eval.csv`'s order: `eval_textures` for a
    /// DrawerWorld task, else `eval_modes`, or the training setting alone.
    pub fn evaluation_settings(&self) -> Vec<EvalSetting> {
        if self.is_drawer() {
            if self.eval_textures.is_empty() {
                vec![self.drawer.texture.into()]
            } else {
                self.eval_textures.iter().map(|&t| t.into()).collect()
            }
        } else if self.eval_modes.is_empty() {
            vec![self.distraction.mode.into()]
        } else {
            self.eval_modes.iter().map(|&m| m.into()).collect()
        }
    }

    /// The setting the agent trains in.
    pub fn training_setting(&self) -> EvalSetting {
        if self.is_drawer() {
            self.drawer.texture.into()
        } else {
            self.distraction.mode.into()
        }
    }

    /// The paper's DMControl setup for `task` (Table A2), pixels, 84x84 from 100x100.
    pub fn dmc(task: &str) -> Result<Self, ConfigError> {
        let info = task_info(task).map_err(|e| ConfigError::Invalid {
            key: "task".into(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            algorithm: Algorithm::Sac,
            task: info.name.into(),
            seed: 1,
            observation: ObservationMode::Pixels,
            render_size: 100,
            frame_size: 84,
            render_quality: RenderQuality::Dmc,
            driving: DrivingConfig::default(),
            drawer: DrawerConfig::default(),
            atari: AtariConfig::default(),
            eval_textures: Vec::new(),
            variable_weather: false,
            weather: WeatherConfig::default(),
            optical_flow: FarnebackParams::default(),
            distraction: DistractionConfig::default(),
            eval_modes: Vec::new(),
            action_repeat: info.default_action_repeat,
            total_env_steps: 500_000,
            init_transitions: 1000,
            replay_capacity: 500_000,
            batch_size: 128,
            eval_every: 20_000,
            eval_episodes: 20,
            eval_epsilon: 0.0,
            eval_video: true,
            checkpoint_every: 20_000,
            backend: "flex".into(),
            on_nonfinite: NonFinitePolicy::Stop,
            keep_previous_checkpoint: false,
            keep_checkpoint_weights: false,
            deterministic: false,
            agent: AgentConfig::simoun_dmc(3, 84),
            spr: None,
        })
    }

    /// The paper's driving setup (Table A2's CARLA column) on highway-env: 84x252 frames,
    /// stride 2 on every conv, no tanh after the LayerNorm, action repeat 4, 100 random
    /// steps, replay 100,000, log-alpha lr 1e-3.
    pub fn driving() -> Self {
        let mut agent = AgentConfig::simoun_dmc(3, 84);
        agent.alpha_lr = 1e-3;
        let driving = DrivingConfig::default();
        if let Some(e) = &mut agent.encoder {
            e.height = driving.height;
            e.width = driving.width;
            e.later_stride = 2;
            e.tanh = false;
        }
        Self {
            algorithm: Algorithm::Sac,
            task: DRIVING.into(),
            seed: 1,
            observation: ObservationMode::Pixels,
            render_size: 84,
            frame_size: 84,
            render_quality: RenderQuality::Dmc,
            driving,
            drawer: DrawerConfig::default(),
            atari: AtariConfig::default(),
            eval_textures: Vec::new(),
            variable_weather: false,
            weather: WeatherConfig::default(),
            optical_flow: FarnebackParams::default(),
            distraction: DistractionConfig::default(),
            eval_modes: Vec::new(),
            action_repeat: 4,
            total_env_steps: 100_000,
            init_transitions: 100,
            replay_capacity: 100_000,
            batch_size: 128,
            eval_every: 20_000,
            eval_episodes: 20,
            eval_epsilon: 0.0,
            eval_video: true,
            checkpoint_every: 20_000,
            backend: "flex".into(),
            on_nonfinite: NonFinitePolicy::Stop,
            keep_previous_checkpoint: false,
            keep_checkpoint_weights: false,
            deterministic: false,
            agent,
            spr: None,
        }
    }

    /// **[R]** DrawerWorld (Table A5; Table A2 gives no DrawerWorld column): Meta-World's
    /// drawer task from the `corner` camera at 84x84 on the `grid` table, evaluated on
    /// `grid` and `fabric` over 100 attempts each; action repeat 2 (250 agent steps per
    /// 500-step episode), 250,000 env steps, replay 100,000, and the DMControl agent
    /// (stride 2 then 1, tanh after the LayerNorm) with its learning rates.
    pub fn drawer(task: &str) -> Result<Self, ConfigError> {
        if !is_drawer_task(task) {
            return Err(ConfigError::Invalid {
                key: "task".into(),
                reason: format!(
                    "`{task}` is not a DrawerWorld task; known: {}",
                    DRAWER_TASKS.join(", ")
                ),
            });
        }
        let drawer = DrawerConfig::default();
        // DrawerConfig's frames are square: the encoder takes them at their size.
        let agent = AgentConfig::simoun_dmc(3, drawer.height);
        Ok(Self {
            task: task.into(),
            render_size: drawer.height,
            frame_size: drawer.height,
            drawer,
            eval_textures: vec![TableTexture::Grid, TableTexture::Fabric],
            action_repeat: 2,
            total_env_steps: 250_000,
            init_transitions: 1000,
            replay_capacity: 100_000,
            eval_every: 25_000,
            eval_episodes: 100,
            checkpoint_every: 25_000,
            agent,
            ..Self::dmc("cartpole-swingup")?
        })
    }

    /// **[R]** Atari-100k (Table A6; Table A2 has no Atari column): the protocol's env
    /// (docs/envs.md), a stack of 4 grey frames repeated to RGB, 100,000 agent steps
    /// (400,000 frames: the frame skip is the env's, so `action_repeat = 1` and env steps
    /// count agent steps), 1,600 random steps first, replay 100,000, batch 32 (CURL's and
    /// DrQ's Atari settings), one evaluation at the start and one at the end over 100
    /// episodes with epsilon-greedy 0.05 (Mnih et al. 2015), no GIFs. The agent is
    /// discrete SAC with the Simoun encoder, losses and curiosity, Table A2's DMControl
    /// learning rates.
    pub fn atari(task: &str) -> Result<Self, ConfigError> {
        if !is_atari_task(task) {
            return Err(ConfigError::Invalid {
                key: "task".into(),
                reason: format!(
                    "`{task}` is not an Atari task: expected atari-GAME (atari-breakout, \
                     atari-hero, atari-ms-pacman, ...)"
                ),
            });
        }
        let atari = AtariConfig::default();
        let agent = AgentConfig::simoun_dmc(4, atari.screen_size);
        Ok(Self {
            task: task.into(),
            render_size: atari.screen_size,
            frame_size: atari.screen_size,
            atari,
            action_repeat: 1,
            total_env_steps: 100_000,
            init_transitions: 1600,
            replay_capacity: 100_000,
            batch_size: 32,
            eval_every: 100_000,
            eval_episodes: 100,
            eval_epsilon: 0.05,
            eval_video: false,
            checkpoint_every: 10_000,
            agent,
            ..Self::dmc("cartpole-swingup")?
        })
    }

    /// The preset of `task`: its file under `configs/tasks/` (Table A2; the same values
    /// as [`Self::driving`], [`Self::drawer`], [`Self::atari`] and [`Self::dmc`], which a
    /// test checks). An Atari game without a file gets [`Self::atari`].
    pub fn for_task(task: &str) -> Result<Self, ConfigError> {
        match crate::presets::preset(task) {
            Err(_) if is_atari_task(task) => Self::atari(task),
            found => found,
        }
    }

    /// Table A2's settings for `task` as code: [`Self::driving`], [`Self::drawer`] or
    /// [`Self::dmc`].
    pub fn table_a2(task: &str) -> Result<Self, ConfigError> {
        if task == DRIVING {
            Ok(Self::driving())
        } else if is_drawer_task(task) {
            Self::drawer(task)
        } else if is_atari_task(task) {
            Self::atari(task)
        } else {
            Self::dmc(task)
        }
    }

    /// Whether this is the driving task.
    pub fn is_driving(&self) -> bool {
        self.task == DRIVING
    }

    /// Whether this is a DrawerWorld task.
    pub fn is_drawer(&self) -> bool {
        is_drawer_task(&self.task)
    }

    /// Whether this is an Atari game.
    pub fn is_atari(&self) -> bool {
        is_atari_task(&self.task)
    }

    /// Whether the task runs through the gymnasium bridge (pixels only, no DMC scene).
    fn is_gym_task(&self) -> bool {
        self.is_driving() || self.is_drawer() || self.is_atari()
    }

    /// Plain SAC on `task`'s state vectors, with the same SAC settings.
    pub fn dmc_state(task: &str) -> Result<Self, ConfigError> {
        Ok(Self {
            observation: ObservationMode::State,
            eval_video: false,
            agent: AgentConfig::state_sac(),
            ..Self::dmc(task)?
        })
    }

    /// Parses a TOML config file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Parses a config's TOML text, `origin` naming where it came from in errors; a key
    /// that was renamed is refused with the new key's name.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let file_error = |reason: String| ConfigError::File {
            path: origin.to_string(),
            reason,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| file_error(e.to_string()))?;
        if let Some(reason) = table.keys().find_map(|k| renamed_key(k)) {
            return Err(file_error(reason));
        }
        // Parsed again from the text, so that an error names its line and column.
        toml::from_str(text).map_err(|e: toml::de::Error| file_error(e.to_string()))
    }

    /// The config as TOML (what is written beside a run).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a TrainConfig always serialises")
    }

    /// The agent preset `name` (`configs/agents/NAME.toml`) merged over this config:
    /// its tables replace the keys they name and leave the others; an unknown key is an
    /// error naming the preset's file.
    pub fn with_agent(self, name: &str) -> Result<Self, ConfigError> {
        let (preset, file) = crate::presets::agent_preset(name)?;
        let mut value = toml::Value::try_from(&self).expect("a TrainConfig always serialises");
        merge(&mut value, preset);
        value
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::File {
                path: file,
                reason: e.to_string(),
            })
    }

    /// Applies `key=value` overrides; dotted keys reach nested tables
    /// (`agent.critic_lr=3e-4`, `agent.encoder.frames=2`). Values are TOML literals; bare
    /// words are taken as strings.
    pub fn with_overrides(self, assignments: &[String]) -> Result<Self, ConfigError> {
        let mut value = toml::Value::try_from(&self).expect("a TrainConfig always serialises");
        let template = key_template();
        for assignment in assignments {
            let err = |reason: String| ConfigError::Override {
                assignment: assignment.clone(),
                reason,
            };
            let (key, raw) = assignment
                .split_once('=')
                .ok_or_else(|| err("expected key=value".into()))?;
            let parsed = parse_literal(raw.trim());
            let mut slot = &mut value;
            let mut known_slot = Some(&template);
            let path: Vec<&str> = key.trim().split('.').collect();
            for (i, part) in path.iter().enumerate() {
                let table = slot
                    .as_table_mut()
                    .ok_or_else(|| err(format!("`{}` is not a table", path[..i].join("."))))?;
                known_slot = known_slot.and_then(|t| t.get(*part));
                // Optional keys (absent from a config until set) are known to the template.
                if !table.contains_key(*part) && i + 1 == path.len() && known_slot.is_some() {
                    table.insert((*part).to_string(), parsed.clone());
                }
                // So are optional tables (`[distraction]`), made empty to be filled.
                if !table.contains_key(*part) && known_slot.is_some_and(toml::Value::is_table) {
                    table.insert((*part).to_string(), toml::Value::Table(toml::Table::new()));
                }
                if let Some(reason) = renamed_key(part).filter(|_| i == 0) {
                    return Err(err(reason));
                }
                if !table.contains_key(*part) {
                    let known: Vec<&str> = table.keys().map(String::as_str).collect();
                    return Err(err(format!(
                        "unknown key `{part}`; known here: {}",
                        known.join(", ")
                    )));
                }
                slot = table.get_mut(*part).expect("checked above");
            }
            *slot = parsed;
        }
        value
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Override {
                assignment: assignments.join(" "),
                reason: e.to_string(),
            })
    }

    /// The frames' `[height, width]` as the environment gives them and the replay stores
    /// them (the driving task's, or `frame_size` square).
    pub fn frame_dims(&self) -> [usize; 2] {
        if self.is_driving() {
            [self.driving.height, self.driving.width]
        } else if self.is_drawer() {
            [self.drawer.height, self.drawer.width]
        } else if self.is_atari() {
            [self.atari.screen_size, self.atari.screen_size]
        } else {
            [self.frame_size, self.frame_size]
        }
    }

    /// Checks values that would otherwise fail deep inside a run.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: &str| {
            Err(ConfigError::Invalid {
                key: key.into(),
                reason: reason.into(),
            })
        };
        if !self.is_gym_task() {
            task_info(&self.task).map_err(|e| ConfigError::Invalid {
                key: "task".into(),
                reason: format!(
                    "{e}, {DRIVING}, {}, atari-GAME (atari-breakout, atari-hero, ...)",
                    DRAWER_TASKS.join(", ")
                ),
            })?;
        }
        if self.observation == ObservationMode::State && self.is_gym_task() {
            return bad(
                "observation",
                &format!("the {} task observes pixels only", self.task),
            );
        }
        // Checked for every task, as the [driving] table is.
        self.drawer.validate().map_err(|e| ConfigError::Invalid {
            key: "drawer".into(),
            reason: e.to_string(),
        })?;
        self.atari.validate().map_err(|e| ConfigError::Invalid {
            key: "atari".into(),
            reason: e.to_string(),
        })?;
        if !(0.0..=1.0).contains(&self.eval_epsilon) {
            return bad("eval_epsilon", "is a probability: 0 to 1");
        }
        if !self.is_drawer() && !self.eval_textures.is_empty() {
            return bad(
                "eval_textures",
                "table textures are DrawerWorld's (task drawer-open or drawer-close)",
            );
        }
        if let Some(t) = first_repeat(&self.eval_textures) {
            return bad("eval_textures", &format!("`{}` is listed twice", t.name()));
        }
        if self.observation == ObservationMode::State && self.agent.encoder.is_some() {
            return bad(
                "observation",
                "`state` with a pixel agent (it has [agent.encoder]); start from the state \
                 preset with --observation state instead of setting observation",
            );
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1");
        }
        if self.action_repeat == 0 {
            return bad("action_repeat", "must be at least 1");
        }
        if self.frame_size < 16 {
            return bad("frame_size", "frames must be at least 16x16");
        }
        if self.frame_size > self.render_size {
            return bad("frame_size", "must not exceed render_size");
        }
        if self.eval_every == 0 || self.checkpoint_every == 0 {
            return bad("eval_every/checkpoint_every", "must be at least 1");
        }
        if self.eval_episodes == 0 {
            return bad("eval_episodes", "must be at least 1");
        }
        if self.replay_capacity == 0 {
            return bad("replay_capacity", "must be at least 1");
        }
        if self.total_env_steps == 0 {
            return bad("total_env_steps", "must be at least 1");
        }
        self.validate_driving()?;
        let backends = crate::trainer::available_backends();
        if !backends.contains(&self.backend.as_str()) {
            return bad(
                "backend",
                &format!(
                    "expected one of this build's backends: {}",
                    backends.join(", ")
                ),
            );
        }
        if self.is_driving() && self.observation == ObservationMode::State {
            return bad("observation", "the driving task observes pixels only");
        }
        let [height, width] = self.frame_dims();
        if self.eval_video && self.observation == ObservationMode::State {
            return bad(
                "eval_video",
                "state runs have no frames to record; set eval_video = false",
            );
        }
        if self.variable_weather && self.observation == ObservationMode::State {
            return bad(
                "variable_weather",
                "weather is drawn on pixels; state runs have none",
            );
        }
        let distracted = self.distraction.mode != DistractionMode::Train
            || self.eval_modes.iter().any(|m| *m != DistractionMode::Train);
        if distracted && (self.is_gym_task() || self.observation == ObservationMode::State) {
            return bad(
                if self.distraction.mode != DistractionMode::Train {
                    "distraction.mode"
                } else {
                    "eval_modes"
                },
                "DMControl-GB's colour and video modes change rendered DMControl scenes: \
                 they need a DMControl task with pixel observations",
            );
        }
        if let Some(m) = first_repeat(&self.eval_modes) {
            return bad("eval_modes", &format!("`{m}` is listed twice"));
        }
        if self.algorithm == Algorithm::Spr {
            return self.validate_spr();
        }
        if self.spr.is_some() {
            return bad(
                "spr",
                "the [spr] table is SPR's: set algorithm = \"spr\" (--agent spr) or remove it",
            );
        }
        if self.observation == ObservationMode::Pixels {
            let crops = self.agent.rl_augmentation == simoun_sac::RlAugmentation::Crop
                || self.agent.augmentation == simoun_losses::Augmentation::Crop;
            match &self.agent.encoder {
                Some(e) if !crops && (e.height != height || e.width != width) => {
                    return bad(
                        "agent.encoder.height/width",
                        &format!(
                            "must equal the frames ({height}x{width}); only a crop \
                             (agent.rl_augmentation or agent.augmentation = \"crop\") \
                             reads frames larger than the encoder's input"
                        ),
                    );
                }
                Some(e) if crops && (e.height >= height || e.width >= width) => {
                    return bad(
                        "agent.encoder.height/width",
                        &format!(
                            "a crop needs frames larger than the encoder's input, got \
                             {}x{} of {height}x{width} (CURL: frame_size = 100, encoder \
                             84x84)",
                            e.height, e.width
                        ),
                    );
                }
                Some(_) => {}
                None => return bad("agent.encoder", "pixel observations need an encoder"),
            }
        }
        self.validate_optical_flow()?;
        self.agent.validate().map_err(|e| ConfigError::Invalid {
            key: format!("agent.{}", e.field),
            reason: e.reason,
        })
    }
}

/// Whether the flow's settings are the defaults (then left out of a written config).
fn is_default_flow(p: &FarnebackParams) -> bool {
    *p == FarnebackParams::default()
}

impl TrainConfig {
    /// The Farnebäck settings of a run (checked whether or not its motion path reads the
    /// flow, as the other tables are).
    fn validate_optical_flow(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| {
            Err(ConfigError::Invalid {
                key: key.into(),
                reason,
            })
        };
        if let Some((field, expected)) = self.optical_flow.invalid() {
            return bad(
                &format!("optical_flow.{field}"),
                format!("expected {expected}"),
            );
        }
        Ok(())
    }

    /// SPR's settings of this run: the `[spr]` table, or SPR's defaults.
    pub fn spr_config(&self) -> SprConfig {
        self.spr.clone().unwrap_or_default()
    }

    /// An SPR run's checks: an Atari task, a valid `[spr]` table, and the run's copies of
    /// its batch size, learning start and evaluation epsilon equal to the table's.
    fn validate_spr(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| {
            Err(ConfigError::Invalid {
                key: key.into(),
                reason,
            })
        };
        if !self.is_atari() {
            return bad(
                "algorithm",
                format!(
                    "SPR runs on Atari games (task atari-GAME), not on `{}`",
                    self.task
                ),
            );
        }
        let spr = self
            .spr_config()
            .validated()
            .map_err(|e| ConfigError::Invalid {
                key: "spr".into(),
                reason: e.to_string(),
            })?;
        let copies = [
            (
                "batch_size",
                "spr.batch_size",
                self.batch_size as f64,
                spr.batch_size as f64,
            ),
            (
                "init_transitions",
                "spr.min_steps_learn",
                self.init_transitions as f64,
                spr.min_steps_learn as f64,
            ),
            (
                "eval_epsilon",
                "spr.eval_epsilon",
                self.eval_epsilon,
                spr.eval_epsilon,
            ),
        ];
        for (key, copy, run, table) in copies {
            if run != table {
                return bad(
                    key,
                    format!(
                        "is {run} but {copy} is {table}: an SPR run reads the [spr] table, so \
                         set both to the value you mean"
                    ),
                );
            }
        }
        if (self.replay_capacity as u64) < self.total_env_steps {
            return bad(
                "replay_capacity",
                format!(
                    "SPR's replay keeps every step of the run: at least total_env_steps ({}), \
                     got {}",
                    self.total_env_steps, self.replay_capacity
                ),
            );
        }
        if self.action_repeat != 1 {
            return bad(
                "action_repeat",
                "must be 1 for SPR: the Atari env's frame skip is the repeat".into(),
            );
        }
        if self.atari.screen_size < 36 {
            return bad(
                "atari.screen_size",
                format!(
                    "SPR's encoder (three convolutions) needs frames of at least 36 pixels, got {}",
                    self.atari.screen_size
                ),
            );
        }
        if self.keep_checkpoint_weights {
            return bad(
                "keep_checkpoint_weights",
                "simoun eval reads SAC runs only; an SPR run keeps its last checkpoint".into(),
            );
        }
        Ok(())
    }

    /// The `[driving]` table's ranges (checked for every task, so that a bad value never
    /// waits in a config until someone runs the driving task with it).
    fn validate_driving(&self) -> Result<(), ConfigError> {
        let d = &self.driving;
        let bad = |key: &str, reason: &str| {
            Err(ConfigError::Invalid {
                key: format!("driving.{key}"),
                reason: reason.into(),
            })
        };
        if d.env_id.trim().is_empty() {
            return bad("env_id", "must name a highway-env environment");
        }
        for (key, v) in [
            ("lanes", d.lanes),
            ("episode_steps", d.episode_steps),
            ("policy_frequency", d.policy_frequency),
        ] {
            if v == 0 {
                return bad(key, "must be at least 1");
            }
        }
        if d.simulation_frequency < d.policy_frequency {
            return bad(
                "simulation_frequency",
                "must be at least policy_frequency (one physics step per env step)",
            );
        }
        if d.height < 16 || d.width < 16 {
            return bad("height/width", "frames must be at least 16x16");
        }
        for (key, v) in [("scaling", d.scaling), ("vehicle_mass", d.vehicle_mass)] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(key, "must be a positive number");
            }
        }
        for (key, v) in [
            ("collision_weight", d.collision_weight),
            ("steer_weight", d.steer_weight),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(key, "must be a non-negative number");
            }
        }
        Ok(())
    }
}

/// Every key a config can have, optional ones included (they are absent from a
/// serialised config until set): the DMControl pixel config with every option filled.
/// `overlay`'s keys into `base`, tables recursively.
fn merge(base: &mut toml::Value, overlay: toml::Table) {
    let Some(table) = base.as_table_mut() else {
        return;
    };
    for (key, value) in overlay {
        match (table.get_mut(&key), value) {
            (Some(existing @ toml::Value::Table(_)), toml::Value::Table(inner)) => {
                merge(existing, inner)
            }
            (_, value) => {
                table.insert(key, value);
            }
        }
    }
}

/// Top-level keys that were renamed, with their new names and what changed: a config
/// still using one is refused with this message instead of running with another meaning.
const RENAMED_KEYS: [(&str, &str, &str); 1] = [(
    "init_env_steps",
    "init_transitions",
    "the random phase now counts transitions (agent steps), as the supplementary's 1000 \
     and CURL's and DrQ's seed steps do, not env steps; divide the old value by \
     action_repeat to keep the same phase",
)];

/// The refusal of `key` if it was renamed.
fn renamed_key(key: &str) -> Option<String> {
    RENAMED_KEYS
        .iter()
        .find(|(old, _, _)| *old == key)
        .map(|(old, new, why)| format!("`{old}` was renamed to `{new}`: {why}"))
}

fn key_template() -> toml::Value {
    let mut config = TrainConfig::dmc("cartpole-swingup").expect("a known task");
    if let Some(e) = &mut config.agent.encoder {
        e.interaction_key_dim = Some(32);
        e.interaction_positions = Some(simoun_nn::InteractionPositions::Full);
        e.interaction_scale = Some(simoun_nn::AttentionScale::None);
        e.interaction_outer = simoun_nn::OuterNorm::Mean;
        e.interaction_axis = simoun_nn::SoftmaxAxis::Queries;
        e.architecture = simoun_nn::EncoderArchitecture::Stacked;
        e.channels = Some(32);
        e.motion_input = simoun_nn::MotionInput::OpticalFlow;
        e.interaction_attention = simoun_nn::AttentionPath::OneMap;
    }
    // Tables and keys left out of a config while at their defaults.
    config.optical_flow.poly_n = 7;
    config.agent.actor_head = simoun_sac::ActorHead::Own;
    config.agent.structure_diagnostics_every = 7;
    config.agent.gradient_diagnostics_every = 7;
    config.distraction = DistractionConfig {
        mode: DistractionMode::VideoHard,
        videos: Some(PathBuf::from("videos")),
    };
    config.eval_modes = vec![DistractionMode::Train];
    config.eval_textures = vec![TableTexture::Grid];
    config.drawer.texture_image = Some(PathBuf::from("texture.png"));
    config.eval_epsilon = 0.05;
    config.algorithm = Algorithm::Spr;
    config.spr = Some(SprConfig::default());
    config.agent.rl_augmentation = simoun_sac::RlAugmentation::Shift;
    config.agent.target_augmentations = 2;
    config.agent.q_augmentations = 2;
    config.agent.svea = Some(simoun_sac::SveaWeights {
        alpha: 0.5,
        beta: 0.5,
    });
    toml::Value::try_from(&config).expect("a TrainConfig always serialises")
}

fn parse_literal(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}
