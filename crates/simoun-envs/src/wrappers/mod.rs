//! Environment wrappers: each takes an [`Env`](crate::Env) and is one.

mod action_repeat;
mod frame_stack;
mod weather;

pub use action_repeat::ActionRepeat;
pub use frame_stack::FrameStack;
pub use weather::{Weather, WeatherConfig};
