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

fn train(dir: &Path, sets: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_simoun"));
    command.args(["train", "--run-dir"]).arg(dir);
    for s in sets {
        command.args(["--set", s]);
    }
    command
}
