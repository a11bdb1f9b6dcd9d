//! Table A2's settings per task as files, `configs/tasks/NAME.toml`: what `simoun train
//! --task NAME` starts from. The files are embedded in the binary (a run needs no checkout
//! of the repository); `simoun config show --task NAME` prints one resolved.

use crate::config::{ConfigError, TrainConfig};

/// The presets: task name and file contents.
const PRESETS: [(&str, &str); 7] = [
    (
        "cartpole-swingup",
        include_str!("../../../configs/tasks/cartpole-swingup.toml"),
    ),
    (
        "reacher-easy",
        include_str!("../../../configs/tasks/reacher-easy.toml"),
    ),
    (
        "cheetah-run",
        include_str!("../../../configs/tasks/cheetah-run.toml"),
    ),
    (
        "walker-walk",
        include_str!("../../../configs/tasks/walker-walk.toml"),
    ),
    (
        "finger-spin",
        include_str!("../../../configs/tasks/finger-spin.toml"),
    ),
    (
        "ball-in-cup-catch",
        include_str!("../../../configs/tasks/ball-in-cup-catch.toml"),
    ),
    (
        "driving",
        include_str!("../../../configs/tasks/driving.toml"),
    ),
];

/// The tasks with a preset.
pub fn preset_tasks() -> Vec<&'static str> {
    PRESETS.iter().map(|(name, _)| *name).collect()
}

/// The preset of `task`, parsed; an unknown task is an error listing the known ones.
pub fn preset(task: &str) -> Result<TrainConfig, ConfigError> {
    let (_, text) = PRESETS
        .iter()
        .find(|(name, _)| *name == task)
        .ok_or_else(|| ConfigError::Invalid {
            key: "task".into(),
            reason: format!(
                "unknown task `{task}`; known: {}",
                preset_tasks().join(", ")
            ),
        })?;
    toml::from_str(text).map_err(|e| ConfigError::File {
        path: format!("configs/tasks/{task}.toml (embedded)"),
        reason: e.to_string(),
    })
}
