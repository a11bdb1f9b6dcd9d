//! SPR (Schwarzer et al. 2021, "Data-efficient reinforcement learning with
//! self-predictive representations"), the Atari-100k baseline of the supplementary's
//! Table A6, built as its paper and public code (`mila-iqia/spr` at 0b9dd4e, on rlpyt at
//! b32d589) define it: a Rainbow agent (a C51 distributional, dueling head of noisy
//! layers on the Nature DQN encoder, n-step double-DQN targets, proportional prioritised
//! replay) plus the self-predictive loss, which rolls a transition model `K` steps forward
//! in latent space against a momentum target encoder. docs/experiments.md cites the file
//! and line of every value in [`SprConfig`].
//!
//! - [`config`]: the hyperparameters;
//! - [`sequence_replay`]: the replay of frames, actions, rewards and episode ends that
//!   gives each sample its `K + 1` stacks, its n-step target and its priority;
//! - [`frame_history`]: the stack the agent acts on while it plays;
//! - [`networks`]: the online networks;
//! - [`agent`]: acting and the update;
//! - [`snapshot`]: the agent's whole state for a checkpoint.

pub mod agent;
pub mod config;
pub mod error;
pub mod frame_history;
pub mod networks;
pub mod sequence_replay;
pub mod snapshot;

pub use agent::{SprAgent, SprLosses};
pub use config::SprConfig;
pub use error::SprError;
pub use frame_history::FrameHistory;
pub use networks::{SprNetworks, SprNetworksConfig};
pub use sequence_replay::{SequenceReplay, SprBatch};
pub use snapshot::SprSnapshot;
