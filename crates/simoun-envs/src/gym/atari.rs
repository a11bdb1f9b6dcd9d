//! Atari-100k (supplementary Table A6): ALE games through ale-py, which bundles the ROMs.
//!
//! `--task atari-GAME` names any ALE game in kebab case (`atari-breakout`, `atari-hero`,
//! `atari-ms-pacman`). The protocol is the one of the Atari-100k papers (Kaiser et al.
//! 2020; van Hasselt et al. 2019's data-efficient Rainbow; SPR): no sticky actions, the
//! minimal action set, up to 30 no-ops at reset, 4 frames per agent step with the last two
//! max-pooled, 84x84 grey frames (gymnasium's AtariPreprocessing, OpenCV's area resize),
//! a 27,000-agent-step (108,000-frame) episode cap. In training a lost life stops
//! bootstrapping (the game goes on) and rewards are clipped to `[-1, 1]`; evaluation sees
//! whole games and raw scores. The frame stack of 4 is the trainer's `FrameStack`.

use super::adapter::{FrameSource, GymConfig, GymEnv, ImageLayout};
use crate::{Env, EnvError, EnvSpec, Observation, Outcome, Pixels};
use serde::{Deserialize, Serialize};

/// The prefix of Atari task names.
pub const ATARI_PREFIX: &str = "atari-";

/// The ALE game of an `atari-...` task (`atari-ms-pacman` -> `MsPacman`), if it is one.
pub fn atari_game(task: &str) -> Option<String> {
    let game = task.strip_prefix(ATARI_PREFIX)?;
    if game.is_empty()
        || !game
            .split('-')
            .all(|w| !w.is_empty() && w.chars().all(|c| c.is_ascii_alphanumeric()))
    {
        return None;
    }
    Some(
        game.split('-')
            .map(|w| {
                let mut chars = w.chars();
                let first = chars.next().map(|c| c.to_ascii_uppercase());
                first.into_iter().chain(chars).collect::<String>()
            })
            .collect(),
    )
}

/// Whether `task` names an Atari game.
pub fn is_atari_task(task: &str) -> bool {
    atari_game(task).is_some()
}

/// The Atari-100k settings (defaults: the protocol).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AtariConfig {
    /// Emulator frames per agent step (the last two are max-pooled).
    pub frame_skip: usize,
    /// At most this many no-op actions at reset (drawn from the reset seed).
    pub noop_max: usize,
    /// Side of the square grey frames.
    pub screen_size: usize,
    /// The probability that the emulator repeats the previous action (0: Atari-100k;
    /// Machado et al.'s protocol uses 0.25).
    pub sticky_actions: f64,
    /// All 18 actions instead of the game's minimal set.
    pub full_action_space: bool,
    /// Agent steps per episode (27,000 = 108,000 frames).
    pub max_episode_steps: usize,
    /// In training, a lost life stops bootstrapping (the game continues).
    pub life_loss_terminal: bool,
    /// In training, rewards are clipped to `[-1, 1]`.
    pub clip_rewards: bool,
}

impl Default for AtariConfig {
    fn default() -> Self {
        Self {
            frame_skip: 4,
            noop_max: 30,
            screen_size: 84,
            sticky_actions: 0.0,
            full_action_space: false,
            max_episode_steps: 27_000,
            life_loss_terminal: true,
            clip_rewards: true,
        }
    }
}

/// Whether an Atari env serves training (life loss, clipped rewards) or evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AtariRole {
    /// Life loss stops bootstrapping and rewards are clipped, as configured.
    Training,
    /// Whole games, raw scores.
    Evaluation,
}

impl AtariConfig {
    /// The gymnasium config of `task` (also used by the plain-Python benchmark).
    pub fn gym_config(&self, task: &str) -> Result<GymConfig, EnvError> {
        let game = atari_game(task).ok_or_else(|| EnvError::Gym {
            task: task.into(),
            reason: "not an Atari task: expected atari-GAME, e.g. atari-breakout".into(),
        })?;
        Ok(GymConfig {
            name: task.into(),
            id: "simoun/Atari-v0".into(),
            imports: vec!["simoun_atari".into()],
            kwargs: serde_json::json!({
                "game": game,
                "frame_skip": self.frame_skip,
                "noop_max": self.noop_max,
                "screen_size": self.screen_size,
                "sticky_actions": self.sticky_actions,
                "full_action_space": self.full_action_space,
            }),
            frames: FrameSource::Observation,
            layout: ImageLayout::Hwc,
            height: self.screen_size,
            width: self.screen_size,
            max_episode_steps: self.max_episode_steps,
            allow_blank_frames: true,
        })
    }

    /// Checks the values before Python is started, naming the field.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |reason: String| {
            Err(EnvError::Gym {
                task: "atari".into(),
                reason,
            })
        };
        if self.frame_skip == 0 {
            return bad("atari.frame_skip must be at least 1".into());
        }
        if self.screen_size < 16 {
            return bad(format!(
                "atari.screen_size must be at least 16, got {}",
                self.screen_size
            ));
        }
        if !(0.0..=1.0).contains(&self.sticky_actions) {
            return bad(format!(
                "atari.sticky_actions is a probability (0 to 1), got {}",
                self.sticky_actions
            ));
        }
        if self.max_episode_steps == 0 {
            return bad("atari.max_episode_steps must be at least 1".into());
        }
        Ok(())
    }
}

/// An ALE game behind [`Env`] with discrete (one-hot) actions.
#[derive(Debug)]
pub struct AtariEnv {
    gym: GymEnv,
    config: AtariConfig,
    role: AtariRole,
}

impl AtariEnv {
    /// Makes the game of `task` (`atari-breakout`, ...) for `role`.
    pub fn new(task: &str, config: &AtariConfig, role: AtariRole) -> Result<Self, EnvError> {
        config.validate()?;
        let gym = GymEnv::new(config.gym_config(task)?)?;
        if !gym.spec().action.is_discrete() {
            return Err(EnvError::Gym {
                task: task.into(),
                reason: "the ALE env's actions are not discrete".into(),
            });
        }
        Ok(Self {
            gym,
            config: config.clone(),
            role,
        })
    }

    /// Whether the last step lost a life.
    pub fn life_lost(&self) -> Result<bool, EnvError> {
        self.gym.flag("life_lost", "reading the life-loss flag")
    }
}

impl Env for AtariEnv {
    fn spec(&self) -> &EnvSpec {
        self.gym.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        self.gym.reset(seed)
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let outcome = self.gym.act(action)?;
        if self.role == AtariRole::Evaluation {
            return Ok(outcome);
        }
        let reward = if self.config.clip_rewards {
            outcome.reward.clamp(-1.0, 1.0)
        } else {
            outcome.reward
        };
        let discount = if self.config.life_loss_terminal && self.life_lost()? {
            0.0
        } else {
            outcome.discount
        };
        Ok(Outcome {
            reward,
            discount,
            ..outcome
        })
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        self.gym.observe()
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        self.gym.render()
    }
}
