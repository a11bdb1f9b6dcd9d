//! Environment wrappers: each takes an [`Env`](crate::Env) and is one.

mod action_repeat;
mod frame_stack;
mod optical_flow_planes;
#[cfg(feature = "video")]
mod video_background;
mod weather;

pub use action_repeat::ActionRepeat;
pub use frame_stack::FrameStack;
pub use optical_flow_planes::OpticalFlowPlanes;
#[cfg(feature = "video")]
pub use video_background::{HsvKey, VideoBackground, clip_paths, composite};
pub use weather::{Weather, WeatherConfig};
