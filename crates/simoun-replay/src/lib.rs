//! A replay buffer for pixel (or state) RL that stores each observation frame once.
//!
//! An environment step adds one frame; the stacks of `k` frames for `obs` and `next_obs`
//! are assembled at sample time from the ring, never across an episode boundary (at an
//! episode's start the first frame is repeated, as frame-stacking wrappers do). No burn
//! dependency: batches are plain slices, converted to tensors by the caller.

mod batch;
mod buffer;
mod error;
mod persist;

pub use batch::Batch;
pub use buffer::{ReplayBuffer, ReplayConfig};
pub use error::ReplayError;
pub use persist::{Element, FORMAT_VERSION};
