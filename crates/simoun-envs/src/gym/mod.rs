//! gymnasium environments driven from Rust through an embedded Python (feature `gym`).
//!
//! [`GymEnv`] adapts any registered id (Box or Discrete actions, u8 image frames from the
//! observation or from `render()`) to the crate's [`Env`](crate::Env) trait; [`driving`]
//! builds the paper's CARLA stand-in on highway-env with the reward of Eq. 1;
//! [`drawer_world`] the DrawerWorld manipulation tasks on Meta-World; [`atari`] the
//! Atari-100k games on ale-py.

mod adapter;
pub mod atari;
pub mod drawer_world;
pub mod driving;
mod python;

pub use adapter::{FrameSource, GymConfig, GymEnv, ImageLayout};
pub use atari::{ATARI_PREFIX, AtariConfig, AtariEnv, AtariRole, atari_game, is_atari_task};
pub use drawer_world::{
    DRAWER_TASKS, DrawerConfig, DrawerEnv, DrawerRender, TableTexture, is_drawer_task,
};
pub use driving::{DrivingConfig, DrivingEnv, DrivingMeasures, EgoState};
pub use python::VENV_VAR;
