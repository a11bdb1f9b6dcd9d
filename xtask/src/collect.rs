//! `cargo xtask collect RUNS/EXP --out DIR`: copies an experiment's finished runs out of
//! their run directories (which hold checkpoints, weights and event files, none of which a
//! repository keeps) into a results tree that `cargo xtask report` reads as it reads the
//! runs themselves: each run's text files, and its wall time from the event files as
//! `cost.toml`.

use crate::experiment::{Experiment, evaluated_to, run_dir};
use crate::run_cost::{COST_FILE, event_wall_time};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// Options of `cargo xtask collect`.
#[derive(clap::Args, Debug)]
pub struct CollectArgs {
    /// The experiment's run directory, `RUNS/EXP` as `sweep` lays it out.
    exp_dir: PathBuf,
    /// The experiment (name or file) [default: the directory's name].
    #[arg(long)]
    experiment: Option<String>,
    /// The results tree: each run goes to `DIR/VARIANT/TASK/seed-N/`.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// The files of a run that a report reads, copied where they exist.
const RUN_FILES: [&str; 5] = [
    "config.toml",
    "eval.csv",
    "sweep-args.txt",
    "train.csv",
    "versions.csv",
];

/// What `collect` did with one run.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// Copied, with its wall time when it has event files.
    Copied { cost: bool },
    /// Started but not finished: left where it is.
    Unfinished,
    /// No run directory here.
    Absent,
}

/// Runs `cargo xtask collect`.
pub fn run(root: &Path, args: &CollectArgs) -> Result<()> {
    let experiment = Experiment::of_runs(root, &args.exp_dir, args.experiment.as_deref())?;
    if same_dir(&args.exp_dir, &args.out) {
        bail!(
            "--out {}: the run directory itself; name a results tree elsewhere",
            args.out.display()
        );
    }
    for (variant, task, seed) in experiment.run_keys() {
        let from = run_dir(&args.exp_dir, &variant.name, task, seed);
        let to = run_dir(&args.out, &variant.name, task, seed);
        match collect_run(&from, &to, experiment.env_steps)? {
            Outcome::Copied { cost: true } => println!("copied    {}", to.display()),
            Outcome::Copied { cost: false } => println!(
                "copied    {} (no event files: no {COST_FILE})",
                to.display()
            ),
            Outcome::Unfinished => println!("unfinished {}", from.display()),
            Outcome::Absent => println!("absent    {}", from.display()),
        }
    }
    Ok(())
}

/// Whether two paths name one directory (compared canonically where both exist).
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Copies the run in `from` to `to` if its evaluations reach `env_steps`.
fn collect_run(from: &Path, to: &Path, env_steps: u64) -> Result<Outcome> {
    if !from.is_dir() {
        return Ok(Outcome::Absent);
    }
    if evaluated_to(&from.join("eval.csv")).is_none_or(|s| s < env_steps) {
        return Ok(Outcome::Unfinished);
    }
    std::fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for name in RUN_FILES {
        let source = from.join(name);
        if source.exists() {
            let target = to.join(name);
            std::fs::copy(&source, &target)
                .with_context(|| format!("copying {} to {}", source.display(), target.display()))?;
        }
    }
    let wall = event_wall_time(from)?;
    if let Some(wall) = wall {
        let path = to.join(COST_FILE);
        std::fs::write(&path, wall.cost_toml())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(Outcome::Copied {
        cost: wall.is_some(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_cost::{RunCost, event_record};

    /// A finished run's files and wall time reach the results tree, where the report's
    /// reader finds the same cost; an unfinished run stays behind, a missing one is named
    /// as such.
    #[test]
    fn a_finished_run_is_copied_with_its_wall_time_and_an_unfinished_or_absent_one_is_not() {
        let base = std::env::temp_dir().join(format!("xtask-collect-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let (done, part) = (base.join("runs/a/t/seed-1"), base.join("runs/a/t/seed-2"));
        for dir in [&done, &part] {
            std::fs::create_dir_all(dir.join("checkpoint")).unwrap();
            std::fs::write(dir.join("checkpoint/state.bin"), b"weights").unwrap();
            std::fs::write(dir.join("config.toml"), "eval_every = 1000\n").unwrap();
        }
        std::fs::write(done.join("eval.csv"), "env_step,mean_return\n0,1\n2000,5\n").unwrap();
        std::fs::write(part.join("eval.csv"), "env_step,mean_return\n0,1\n1000,3\n").unwrap();
        std::fs::write(
            done.join("train.csv"),
            "env_step,updates_per_s\n1000,0.000\n2000,2.000\n",
        )
        .unwrap();
        let events = [event_record(10.0, 0), event_record(70.0, 2000)].concat();
        std::fs::write(done.join("events.out.tfevents.10.host.1"), events).unwrap();

        let out = base.join("results");
        let copied = collect_run(&done, &out.join("a/t/seed-1"), 2000).unwrap();
        assert_eq!(copied, Outcome::Copied { cost: true });
        let left = collect_run(&part, &out.join("a/t/seed-2"), 2000).unwrap();
        assert_eq!(left, Outcome::Unfinished);
        assert!(!out.join("a/t/seed-2").exists());
        let none = collect_run(&base.join("runs/a/t/seed-3"), &out.join("a/t/seed-3"), 2000);
        assert_eq!(none.unwrap(), Outcome::Absent);

        let kept = out.join("a/t/seed-1");
        for name in ["config.toml", "eval.csv", "train.csv", COST_FILE] {
            assert!(kept.join(name).exists(), "{name} not copied");
        }
        assert!(!kept.join("checkpoint").exists() && !kept.join("versions.csv").exists());
        let train = std::fs::read_to_string(kept.join("train.csv")).unwrap();
        assert_eq!(
            RunCost::read(&kept, Some(&train)).unwrap(),
            RunCost::read(&done, Some(&train)).unwrap()
        );
        assert_eq!(
            RunCost::read(&kept, Some(&train)).unwrap().wall_s,
            Some(60.0)
        );
        assert!(same_dir(&base.join("runs"), &base.join("runs/a/..")));
        let _ = std::fs::remove_dir_all(&base);
    }
}
