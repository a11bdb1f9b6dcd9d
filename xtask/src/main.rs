//! `cargo xtask <command>`: sets up the project-local dependencies, then runs the command.
//!
//! xtask links nothing native, so it builds on a machine that has never seen MuJoCo; it
//! prepares `.venv` and `.deps/mujoco` and only then builds the crates that link them.

mod aggregates;
mod collect;
mod diagnostics;
mod experiment;
mod fonts;
mod plot;
mod report;
mod run_cost;
mod setup;
mod slurm;
mod statistics;
mod sweep;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::Command;

/// The project's orchestrator: makes the project-local dependencies ready, then runs the
/// command (`simoun train|eval|bench` or the test suite).
#[derive(Parser, Debug)]
#[command(name = "cargo xtask", bin_name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    command: XCommand,
}

#[derive(Subcommand, Debug)]
enum XCommand {
    /// Make the venv, the MuJoCo library and the EGL packages ready (a no-op once they
    /// exist).
    Setup,
    /// Setup, then `cargo test --workspace --release [ARGS]`.
    #[command(disable_help_flag = true)]
    Test(PassThrough),
    /// Setup, then train (`cargo xtask train --help` lists its options).
    #[command(disable_help_flag = true)]
    Train(PassThrough),
    /// Setup, then evaluate a saved run (`cargo xtask eval --help`).
    #[command(disable_help_flag = true)]
    Eval(PassThrough),
    /// Setup, then the embedding analysis of a run (Table A7; `cargo xtask analyze --help`).
    #[command(disable_help_flag = true)]
    Analyze(PassThrough),
    /// Setup, then run benchmarks (`cargo xtask bench --help`; docs/performance.md).
    #[command(disable_help_flag = true)]
    Bench(PassThrough),
    /// Learning curves (SVG) and a per-seed summary from runs' eval.csv (no setup needed).
    Plot(plot::PlotArgs),
    /// An experiment's runs as report.md with PNG learning curves: the paper's tables
    /// with its numbers beside ours, and every run's state (no setup needed).
    Report(report::ReportArgs),
    /// Copy an experiment's finished runs (their text files, and their wall time as
    /// cost.toml) into a results tree that `report` reads (no setup needed).
    Collect(collect::CollectArgs),
    /// An experiment's runs (`experiments/NAME.toml`): `plan` lists them, `run` runs the
    /// unfinished ones here, `slurm` submits them as a job array (docs/experiments.md).
    Sweep {
        #[command(subcommand)]
        command: sweep::SweepCommand,
    },
}

/// Arguments handed on unchanged (`--help` included, so the command behind answers it).
#[derive(clap::Args, Debug)]
struct PassThrough {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    args: Vec<String>,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    if let XCommand::Plot(args) = &cli.command {
        return plot::run(args);
    }
    let layout = setup::Layout::discover()?;
    if let XCommand::Report(args) = &cli.command {
        return report::run(&layout.root, args);
    }
    if let XCommand::Collect(args) = &cli.command {
        return collect::run(&layout.root, args);
    }
    if let XCommand::Sweep {
        command: sweep::SweepCommand::Plan(args),
    } = &cli.command
    {
        return sweep::plan(&layout.root, args);
    }
    setup::ensure(&layout)?;
    let (command, rest) = match cli.command {
        XCommand::Setup => return Ok(()),
        XCommand::Test(p) => {
            return setup::run(
                Command::new(cargo())
                    .current_dir(&layout.root)
                    .args(["test", "--workspace", "--release"])
                    .args(&p.args),
            );
        }
        XCommand::Train(p) => ("train", p.args),
        XCommand::Eval(p) => ("eval", p.args),
        XCommand::Analyze(p) => ("analyze", p.args),
        XCommand::Bench(p) => ("bench", p.args),
        XCommand::Sweep {
            command: sweep::SweepCommand::Run { sweep, jobs },
        } => return sweep::run(&layout.root, &sweep, jobs, &cargo()),
        XCommand::Sweep {
            command: sweep::SweepCommand::Slurm { sweep, options },
        } => return sweep::slurm(&layout.root, &sweep, &options, &cargo()).map(drop),
        XCommand::Plot(_) | XCommand::Report(_) | XCommand::Collect(_) | XCommand::Sweep { .. } => {
            unreachable!("handled before setup")
        }
    };
    let mut run = Command::new(cargo());
    run.current_dir(&layout.root).args([
        // Not quiet: the first build takes many minutes, and its progress (or the lack of
        // any `Compiling` line after `cargo xtask test`) should show.
        "run",
        "--release",
        "-p",
        "simoun-train",
        "--bin",
        "simoun",
    ]);
    // `--backend wgpu` or `cuda` builds the binary with that backend's feature, as does a
    // resumed run whose config names one.
    if let Some(feature) = gpu_backend(&rest).or_else(|| resumed_backend(&rest)) {
        run.args(["--features", feature]);
    }
    setup::run(run.arg("--").arg(command).args(&rest))
}

/// The GPU backends and the `simoun-train` features that build them.
pub const GPU_BACKENDS: [&str; 2] = ["wgpu", "cuda"];

/// The GPU backend that `simoun` arguments ask for (`--backend B`, `--backend=B` or
/// `--set backend=B`), if any: the feature the binary must be built with.
pub fn gpu_backend(args: &[String]) -> Option<&'static str> {
    args.iter().enumerate().find_map(|(i, a)| {
        let value = match a.as_str() {
            "--backend" => args.get(i + 1).map(String::as_str),
            "--set" => args
                .get(i + 1)
                .and_then(|s| s.strip_prefix("backend="))
                .map(|v| v.trim_matches('"')),
            other => other
                .strip_prefix("--backend=")
                .or_else(|| other.strip_prefix("--set=backend=")),
        }?;
        GPU_BACKENDS.iter().find(|b| **b == value).copied()
    })
}

fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

/// The GPU backend of the run that `--resume RUN_DIR` continues, from its config.toml
/// (`None` for a CPU backend, or when the file cannot be read: `simoun` then says why).
pub fn resumed_backend(args: &[String]) -> Option<&'static str> {
    let dir = args
        .iter()
        .enumerate()
        .find_map(|(i, a)| match a.as_str() {
            "--resume" => args.get(i + 1).cloned(),
            other => other.strip_prefix("--resume=").map(str::to_string),
        })?;
    let text = std::fs::read_to_string(std::path::Path::new(&dir).join("config.toml")).ok()?;
    let table: toml::Table = text.parse().ok()?;
    let backend = table.get("backend")?.as_str()?;
    GPU_BACKENDS.iter().find(|b| **b == backend).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_run_on_a_gpu_backend_names_its_feature() {
        let dir = std::env::temp_dir().join(format!("xtask-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let args = |flag: &str| vec![flag.to_string(), dir.display().to_string()];
        std::fs::write(
            dir.join("config.toml"),
            "task = \"x\"\nbackend = \"wgpu\"\n",
        )
        .unwrap();
        assert_eq!(resumed_backend(&args("--resume")), Some("wgpu"));
        assert_eq!(
            resumed_backend(&[format!("--resume={}", dir.display())]),
            Some("wgpu")
        );
        std::fs::write(dir.join("config.toml"), "backend = \"flex\"\n").unwrap();
        assert_eq!(resumed_backend(&args("--resume")), None);
        std::fs::remove_file(dir.join("config.toml")).unwrap();
        assert_eq!(resumed_backend(&args("--resume")), None);
        assert_eq!(resumed_backend(&args("--task")), None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_gpu_backend_in_the_arguments_names_its_feature() {
        let args = |s: &str| s.split_whitespace().map(String::from).collect::<Vec<_>>();
        assert_eq!(
            gpu_backend(&args("--task cartpole-swingup --backend wgpu")),
            Some("wgpu")
        );
        assert_eq!(gpu_backend(&args("--backend=cuda")), Some("cuda"));
        assert_eq!(
            gpu_backend(&args("--set backend=cuda --seed 2")),
            Some("cuda")
        );
        assert_eq!(gpu_backend(&args("--backend flex")), None);
        assert_eq!(gpu_backend(&args("--task cartpole-swingup")), None);
    }
}
