//! The one error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong creating or driving an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The task name is not one this crate provides.
    #[error("unknown task `{name}`; valid tasks: {}", valid.join(", "))]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// Every valid name.
        valid: Vec<&'static str>,
    },
    /// The action has the wrong number of values.
    #[error("action has {got} values, but {task} expects {expected}")]
    ActionLength {
        /// The task.
        task: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An action value is NaN or outside the action bounds.
    #[error("action[{index}] = {value} is outside [{low}, {high}] for {task}")]
    ActionOutOfBounds {
        /// The task.
        task: String,
        /// Index of the offending value.
        index: usize,
        /// The value.
        value: f32,
        /// Lower bound.
        low: f32,
        /// Upper bound.
        high: f32,
    },
    /// `step` was called before `reset`, or after the episode ended.
    #[error("step() called on {task} without a running episode: call reset() first")]
    NeedsReset {
        /// The task.
        task: String,
    },
    /// A model or asset file is missing or unreadable.
    #[error("cannot load the model {}: {reason}", path.display())]
    Model {
        /// The file.
        path: PathBuf,
        /// What MuJoCo or the file system said.
        reason: String,
    },
    /// The dm_control suite assets could not be found.
    #[error(
        "dm_control's suite XMLs not found (looked in: {}); run `cargo xtask setup` or set SIMOUN_DMC_SUITE to the dm_control/suite directory",
        searched.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    AssetsNotFound {
        /// Every directory searched.
        searched: Vec<PathBuf>,
    },
    /// No usable EGL display for headless rendering.
    #[error(
        "headless rendering failed ({reason}); install the EGL/Mesa packages: apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri libglvnd0"
    )]
    Rendering {
        /// What the renderer said.
        reason: String,
    },
    /// The simulation diverged or could not be initialised.
    #[error("physics error in {task}: {reason}")]
    Physics {
        /// The task.
        task: String,
        /// What happened.
        reason: String,
    },
    /// An invalid option (frame size, stack size, action repeat, ...).
    #[error("invalid option `{option}`: {reason}")]
    InvalidOption {
        /// The option.
        option: &'static str,
        /// What was expected.
        reason: String,
    },
    /// A Python exception inside the gymnasium bridge, with its traceback.
    #[error("Python error in {task} while {during}:\n{error}{}", if hint.is_empty() { String::new() } else { format!("\nhint: {hint}") })]
    Python {
        /// The task.
        task: String,
        /// What the bridge was doing.
        during: String,
        /// The traceback text and the exception.
        error: String,
        /// What to do about it, where known.
        hint: String,
    },
    /// A frame had the wrong type, shape or layout, or a config field was malformed.
    #[error("{task}: {reason}")]
    Gym {
        /// The task.
        task: String,
        /// What was wrong and what was expected.
        reason: String,
    },
    /// Every pixel of a frame had the same value: the renderer is not drawing.
    #[error(
        "{task} returned a frame whose every byte is {value}: the renderer draws nothing. With pygame-based envs (highway-env) leave SDL_VIDEODRIVER unset or set it to `offscreen`, not `dummy`"
    )]
    BlankFrame {
        /// The task.
        task: String,
        /// The one value.
        value: u8,
    },
    /// A video file is missing, unreadable or not H.264 in MP4.
    #[error("video {}: {reason}", path.display())]
    Video {
        /// The file (or directory).
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}
