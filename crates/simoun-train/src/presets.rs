//! Table A2's settings per task as files, `configs/tasks/NAME.toml`: what `simoun train
//! --task NAME` starts from; and the agents as files, `configs/agents/NAME.toml`: tables
//! that `--agent NAME` merges over the task's config (Simoun's baselines). The files are
//! embedded in the binary (a run needs no checkout of the repository); `simoun config
//! show --task NAME --agent NAME` prints one resolved.

use crate::config::{ConfigError, TrainConfig};

/// The presets: task name and file contents.
const PRESETS: [(&str, &str); 11] = [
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
    (
        "drawer-open",
        include_str!("../../../configs/tasks/drawer-open.toml"),
    ),
    (
        "drawer-close",
        include_str!("../../../configs/tasks/drawer-close.toml"),
    ),
    (
        "atari-breakout",
        include_str!("../../../configs/tasks/atari-breakout.toml"),
    ),
    (
        "atari-hero",
        include_str!("../../../configs/tasks/atari-hero.toml"),
    ),
];

/// The tasks with a preset.
pub fn preset_tasks() -> Vec<&'static str> {
    PRESETS.iter().map(|(name, _)| *name).collect()
}

/// The preset of `task`, parsed; an unknown task is an error listing the known ones.
pub fn preset(task: &str) -> Result<TrainConfig, ConfigError> {
    let text = embedded(&PRESETS, "task", task)?;
    TrainConfig::from_toml(text, &format!("configs/tasks/{task}.toml (embedded)"))
}

/// The text of the embedded file `name` of `list`, or an error under `key` that lists the
/// known names.
fn embedded(
    list: &[(&str, &'static str)],
    key: &str,
    name: &str,
) -> Result<&'static str, ConfigError> {
    list.iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| ConfigError::Invalid {
            key: key.into(),
            reason: format!(
                "unknown {key} `{name}`; known: {}",
                list.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
            ),
        })
}

/// The agent presets: name and file contents.
const AGENTS: [(&str, &str); 10] = [
    (
        "simoun",
        include_str!("../../../configs/agents/simoun.toml"),
    ),
    (
        "sac-pixel",
        include_str!("../../../configs/agents/sac-pixel.toml"),
    ),
    ("curl", include_str!("../../../configs/agents/curl.toml")),
    ("drq", include_str!("../../../configs/agents/drq.toml")),
    ("svea", include_str!("../../../configs/agents/svea.toml")),
    ("flare", include_str!("../../../configs/agents/flare.toml")),
    (
        "deepmdp",
        include_str!("../../../configs/agents/deepmdp.toml"),
    ),
    ("spr", include_str!("../../../configs/agents/spr.toml")),
    (
        "late-fusion",
        include_str!("../../../configs/agents/late-fusion.toml"),
    ),
    (
        "early-fusion",
        include_str!("../../../configs/agents/early-fusion.toml"),
    ),
];

/// The agents with a preset.
pub fn agent_names() -> Vec<&'static str> {
    AGENTS.iter().map(|(name, _)| *name).collect()
}

/// The agent preset `name` as a table to merge over a config, with the file it came from
/// (for error messages); an unknown name is an error listing the known ones.
pub fn agent_preset(name: &str) -> Result<(toml::Table, String), ConfigError> {
    let text = embedded(&AGENTS, "agent", name)?;
    let file = format!("configs/agents/{name}.toml (embedded)");
    let table = text.parse::<toml::Table>().map_err(|e| ConfigError::File {
        path: file.clone(),
        reason: e.to_string(),
    })?;
    Ok((table, file))
}
