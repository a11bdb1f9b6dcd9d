//! Pixel RL environments for simoun.
//!
//! One [`Env`] trait, gymnasium-like (`reset(seed)`, `step(action)` with terminated and
//! truncated kept apart), implemented by the DeepMind Control Suite tasks on mujoco-rs
//! ([`dmc`], feature `dmc`) and by gymnasium environments through pyo3 ([`gym`], feature
//! `gym`, with highway-env's `driving` task), and composable with the [`wrappers`] (action
//! repeat, frame stacking, variable weather). The agent, replay and trainer see only the
//! trait.

mod env;
mod episode_key;
mod error;
pub mod optical_flow;
#[cfg(any(feature = "dmc", feature = "gym", feature = "video"))]
mod venv;
pub mod wrappers;

#[cfg(feature = "dmc")]
pub mod dmc;

#[cfg(feature = "gym")]
pub mod gym;

#[cfg(feature = "video")]
pub mod video;

#[cfg(all(feature = "dmc", feature = "video"))]
mod distraction;
#[cfg(all(feature = "dmc", feature = "video"))]
pub use distraction::DistractionMode;

pub use env::{
    ActionKind, ActionSpec, Env, EnvSpec, Observation, ObservationKind, Outcome, Pixels, Step,
};
pub use error::EnvError;
