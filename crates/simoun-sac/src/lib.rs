//! Soft actor-critic (clipped double Q, momentum targets, learned temperature) and the
//! Simoun agent, whose update reads like Eq. 2:
//! `L = L_tran + L_con + L_re + L_Q + L_pi`.

pub mod adam;
pub mod agent;
pub mod config;
#[cfg(any(feature = "flex", feature = "ndarray"))]
mod host_ops;
pub mod soft_update;
pub mod temperature;

pub use adam::{FusedAdam, Moments};
pub use agent::{
    Agent, AgentSnapshot, BatchTensors, LoggedMeans, NonFiniteLoss, SnapshotError, UpdateStats,
    device_reads,
};
pub use config::{
    ActorHead, ActorState, AgentConfig, ConfigError, EncoderSettings, LossSwitches, RlAugmentation,
    SveaWeights,
};
pub use soft_update::soft_update;
pub use temperature::Temperature;
