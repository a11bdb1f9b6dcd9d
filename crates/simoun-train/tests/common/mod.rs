//! What the simoun-train integration tests share (each test binary uses a part of it).

#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// `simoun train --observation state --run-dir DIR --set S...`: a small state run for a
/// test, to which more arguments or environment may be added.
pub fn state_run(dir: &Path, sets: &[&str]) -> Command {
    let mut command = train(dir, sets);
    command.args(["--observation", "state"]);
    command
}

/// `simoun train --run-dir DIR --set S...`: a run of the task preset's pixels (Simoun
/// unless an `--agent` is added), to which more arguments may be added.
pub fn pixel_run(dir: &Path, sets: &[&str]) -> Command {
    train(dir, sets)
}

/// `--set`s of a pixel run small enough for a test: 24x24 frames rendered fast, small
/// networks and batch, 800 env steps, one evaluation episode, no video.
pub const TINY_PIXELS: [&str; 14] = [
    "frame_size=24",
    "render_size=32",
    "render_quality=fast",
    "agent.encoder.height=24",
    "agent.encoder.width=24",
    "agent.hidden_dim=16",
    "agent.aux_hidden_dim=16",
    "batch_size=4",
    "init_env_steps=400",
    "total_env_steps=800",
    "eval_every=800",
    "eval_episodes=1",
    "checkpoint_every=800",
    "eval_video=false",
];

fn train(dir: &Path, sets: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_simoun"));
    command.args(["train", "--run-dir"]).arg(dir);
    for s in sets {
        command.args(["--set", s]);
    }
    command
}
