//! What the simoun-train integration tests share.

use std::path::Path;
use std::process::Command;

/// `simoun train --observation state --run-dir DIR --set S...`: a small state run for a
/// test, to which more arguments or environment may be added.
pub fn state_run(dir: &Path, sets: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_simoun"));
    command
        .args(["train", "--observation", "state", "--run-dir"])
        .arg(dir);
    for s in sets {
        command.args(["--set", s]);
    }
    command
}
