//! `cargo xtask <command>`: sets up the project-local dependencies, then runs the command.
//!
//! xtask links nothing native, so it builds on a machine that has never seen MuJoCo; it
//! prepares `.venv` and `.deps/mujoco` and only then builds the crates that link them.

mod setup;

use anyhow::{Result, bail};
use std::process::Command;

const USAGE: &str = "usage: cargo xtask <command> [args]

commands:
  setup              make the venv, the MuJoCo library and the EGL packages ready
  test [args]        setup, then `cargo test --workspace --release [args]`
  train [args]       setup, then train (see `cargo xtask train --help`)
  eval RUN_DIR       setup, then evaluate a saved run
  bench [part]       setup, then run benchmarks (see docs/performance.md)";

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let Some(command) = args.next() else {
        eprintln!("{USAGE}");
        bail!("no command given");
    };
    let rest: Vec<String> = args.collect();
    let layout = setup::Layout::discover()?;
    match command.as_str() {
        "setup" => setup::ensure(&layout),
        "test" => {
            setup::ensure(&layout)?;
            setup::run(
                Command::new(cargo())
                    .current_dir(&layout.root)
                    .args(["test", "--workspace", "--release"])
                    .args(&rest),
            )
        }
        "train" | "eval" | "bench" => {
            setup::ensure(&layout)?;
            setup::run(
                Command::new(cargo())
                    .current_dir(&layout.root)
                    .args([
                        "run",
                        "--quiet",
                        "--release",
                        "-p",
                        "simoun-train",
                        "--bin",
                        "simoun",
                        "--",
                    ])
                    .arg(&command)
                    .args(&rest),
            )
        }
        "-h" | "--help" | "help" => {
            println!("{USAGE}");
            Ok(())
        }
        other => {
            eprintln!("{USAGE}");
            bail!("unknown command `{other}`")
        }
    }
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}
