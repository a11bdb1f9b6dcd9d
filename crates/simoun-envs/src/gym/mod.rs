//! gymnasium environments driven from Rust through an embedded Python (feature `gym`).
//!
//! [`GymEnv`] adapts any registered id (Box or Discrete actions, u8 image frames from the
//! observation or from `render()`) to the crate's [`Env`](crate::Env) trait; [`driving`]
//! builds the paper's CARLA stand-in on highway-env with the reward of Eq. 1.

mod adapter;
pub mod driving;
mod python;

pub use adapter::{FrameSource, GymConfig, GymEnv, ImageLayout};
pub use driving::{DrivingConfig, DrivingEnv, DrivingMeasures, EgoState};
pub use python::VENV_VAR;
