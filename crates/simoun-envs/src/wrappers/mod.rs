//! Environment wrappers: each takes an [`Env`](crate::Env) and is one.

mod action_repeat;
mod frame_stack;
#[cfg(feature = "video")]
mod video_background;
mod weather;

pub use action_repeat::ActionRepeat;
pub use frame_stack::FrameStack;
#[cfg(feature = "video")]
pub use video_background::{HsvKey, VideoBackground, clip_paths, composite};
pub use weather::{Weather, WeatherConfig};
