//! `cargo xtask sweep plan|run EXP`: the runs of an experiment, and running them locally,
//! N processes at a time with the cores split between them. Finished runs are skipped and
//! interrupted ones resumed from their checkpoints, so a sweep can be stopped and started
//! again at any moment.

use crate::experiment::{Experiment, Run, RunStatus};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// `sweep` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum SweepCommand {
    /// Print each run of the experiment, its directory, what a sweep would do with it
    /// (start, resume, or nothing: finished) and its command.
    Plan(SweepArgs),
    /// Run the experiment's unfinished runs here, `--jobs` at a time.
    Run {
        #[command(flatten)]
        sweep: SweepArgs,
        /// Runs at a time; the cores are split between them (RAYON_NUM_THREADS).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        jobs: u64,
    },
    /// Write a manifest and an `sbatch --array` script of the unfinished runs (one array
    /// task each, resuming from its checkpoint when requeued) and submit it.
    Slurm {
        #[command(flatten)]
        sweep: SweepArgs,
        #[command(flatten)]
        options: crate::slurm::SlurmOptions,
    },
}

/// What every sweep subcommand takes.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// An experiment name (`experiments/NAME.toml`) or file.
    experiment: String,
    /// Where the run directories go: `RUNS/EXP/VARIANT/TASK/seed-N`.
    #[arg(long, default_value = "runs", value_name = "RUNS")]
    runs: PathBuf,
    /// Run every run on this backend (`--set backend=B`); `wgpu` or `cuda` builds `simoun`
    /// with that feature (docs/gpu.md). An experiment that sets `backend` itself gets
    /// the same build.
    #[arg(long, value_name = "BACKEND")]
    backend: Option<String>,
    /// Only these variants (comma-separated names), for example the methods a ranking
    /// needs first.
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    variants: Vec<String>,
    /// Only these seeds (comma-separated), for example one seed's runs to finish on a
    /// machine of their own while the others' files are elsewhere.
    #[arg(long, value_delimiter = ',', value_name = "SEEDS")]
    seeds: Vec<u64>,
}

impl SweepArgs {
    /// The root of the run directories, absolute.
    fn runs_root(&self, root: &Path) -> PathBuf {
        if self.runs.is_absolute() {
            self.runs.clone()
        } else {
            root.join(&self.runs)
        }
    }
}

/// The experiment and its runs.
fn load(root: &Path, args: &SweepArgs) -> Result<(Experiment, Vec<Run>)> {
    let experiment = Experiment::load(&Experiment::resolve(root, &args.experiment))?;
    let mut runs = experiment.runs(&args.runs_root(root));
    if let Some(unknown) = args
        .variants
        .iter()
        .find(|name| !experiment.variants.iter().any(|v| &v.name == *name))
    {
        bail!(
            "--variants: {} has no variant `{unknown}` (it has {})",
            args.experiment,
            experiment
                .variants
                .iter()
                .map(|v| v.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(unknown) = args.seeds.iter().find(|s| !experiment.seeds.contains(s)) {
        bail!(
            "--seeds: {} has no seed {unknown} (it has {})",
            args.experiment,
            experiment
                .seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if !args.variants.is_empty() {
        runs.retain(|r| args.variants.contains(&r.variant));
    }
    if !args.seeds.is_empty() {
        runs.retain(|r| args.seeds.contains(&r.seed));
    }
    if let Some(backend) = &args.backend {
        for run in &mut runs {
            run.train_args
                .extend(["--set".to_string(), format!("backend={backend}")]);
        }
    }
    Ok((experiment, runs))
}

/// The GPU feature the runs need `simoun` built with, if any of them asks for one.
fn gpu_feature(runs: &[Run]) -> Option<&'static str> {
    runs.iter().find_map(|r| crate::gpu_backend(&r.train_args))
}

/// The `simoun` binary: `SIMOUN_BIN` (one built elsewhere, or a stand-in in the tests),
/// or the release build, built now.
fn simoun_binary(root: &Path, cargo: &str, build: bool, feature: Option<&str>) -> Result<PathBuf> {
    if let Some(bin) = std::env::var_os("SIMOUN_BIN") {
        return Ok(PathBuf::from(bin));
    }
    if build {
        let mut command = Command::new(cargo);
        command.current_dir(root).args([
            "build",
            "--release",
            "-p",
            "simoun-train",
            "--bin",
            "simoun",
        ]);
        if let Some(feature) = feature {
            command.args(["--features", feature]);
        }
        crate::setup::run(&mut command)?;
    }
    Ok(root.join("target/release/simoun"))
}

/// `sweep slurm`.
pub fn slurm(
    root: &Path,
    args: &SweepArgs,
    options: &crate::slurm::SlurmOptions,
    cargo: &str,
) -> Result<crate::slurm::Submission> {
    let (experiment, runs) = load(root, args)?;
    let feature = gpu_feature(&runs);
    let simoun = simoun_binary(root, cargo, !options.dry_run, feature)?;
    // A GPU backend asks each array task for a GPU unless --gpus says how many.
    let mut options = options.clone();
    if feature.is_some() && options.gpus.is_none() {
        options.gpus = Some(1);
    }
    crate::slurm::submit(&experiment, runs, &args.runs_root(root), &simoun, &options)
}

/// `sweep plan`.
pub fn plan(root: &Path, args: &SweepArgs) -> Result<()> {
    let (experiment, runs) = load(root, args)?;
    println!(
        "{}: {} ({} runs: {} variants x {} tasks x {} seeds, {} env steps each)",
        experiment.name,
        experiment.description,
        runs.len(),
        experiment.variants.len(),
        experiment.tasks.len(),
        experiment.seeds.len(),
        experiment.env_steps
    );
    for run in &runs {
        let status = RunStatus::of(run);
        if let Some(change) = run.changed_args() {
            println!("{:<9} {}", "CHANGED", run.dir.display());
            println!("          {change}: move the run away or restore the file");
            continue;
        }
        println!("{:<9} {}", status.label(), run.dir.display());
        let command = match status {
            RunStatus::New => format!("simoun train {}", run.train_args.join(" ")),
            RunStatus::Interrupted => format!("simoun train --resume {}", run.dir.display()),
            RunStatus::Finished => continue,
        };
        println!("          {command}");
    }
    Ok(())
}

/// Orders runs seed by seed (every variant and task of a seed before the next seed), so
/// that a sweep stopped part-way leaves each method with the same seeds, which a
/// comparison needs.
fn seed_by_seed(runs: &mut [Run], seeds: &[u64]) {
    runs.sort_by_key(|r| seeds.iter().position(|&s| s == r.seed));
}

/// A run in progress.
struct Running {
    run: Run,
    child: Child,
    log: PathBuf,
}

/// `sweep run`: builds `simoun` once, then keeps `jobs` runs going until every run is
/// finished or has failed.
pub fn run(root: &Path, args: &SweepArgs, jobs: u64, cargo: &str) -> Result<()> {
    let (experiment, runs) = load(root, args)?;
    let mut changed = 0;
    let mut todo = Vec::new();
    for run in runs {
        match RunStatus::of(&run) {
            RunStatus::Finished => {}
            RunStatus::Interrupted if let Some(change) = run.changed_args() => {
                changed += 1;
                println!(
                    "CHANGED   {}: {change}; it is not resumed (move it away to start it \
                     afresh, or restore the experiment file)",
                    run.dir.display()
                );
            }
            _ => todo.push(run),
        }
    }
    seed_by_seed(&mut todo, &experiment.seeds);
    println!(
        "sweep {}: {} runs to start or resume, {jobs} at a time",
        experiment.name,
        todo.len()
    );
    if todo.is_empty() && changed == 0 {
        return Ok(());
    }
    let simoun = simoun_binary(root, cargo, !todo.is_empty(), gpu_feature(&todo))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs as usize).max(1);
    let mut queue = todo.into_iter();
    let mut running: Vec<Running> = Vec::new();
    let mut failed: Vec<(Run, PathBuf)> = Vec::new();
    let mut done = 0;
    let mut stopped = 0;
    loop {
        while running.len() < jobs as usize {
            let Some(run) = queue.next() else { break };
            running.push(start(&simoun, run, threads)?);
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < running.len() {
            if let Some(status) = running[i].child.try_wait()? {
                let r = running.swap_remove(i);
                if status.success() && RunStatus::of(&r.run) == RunStatus::Finished {
                    done += 1;
                    println!("finished  {}", r.run.dir.display());
                } else if status.success() {
                    // SIGTERM or Ctrl-C: the run wrote a checkpoint and exited 0.
                    stopped += 1;
                    println!("stopped   {} (it resumes next time)", r.run.dir.display());
                } else {
                    println!(
                        "FAILED    {} ({status}); its log: {}",
                        r.run.dir.display(),
                        r.log.display()
                    );
                    failed.push((r.run, r.log));
                }
            } else {
                i += 1;
            }
        }
    }
    println!(
        "sweep {}: {done} finished, {stopped} stopped, {} failed",
        experiment.name,
        failed.len()
    );
    if changed > 0 {
        bail!(
            "{} runs were started with other arguments than {} now gives (named above)",
            changed,
            args.experiment
        );
    }
    if !failed.is_empty() {
        bail!(
            "{} runs failed (their logs are named above); `cargo xtask sweep run {}` again \
             resumes them",
            failed.len(),
            args.experiment
        );
    }
    Ok(())
}

/// Starts (or resumes) one run, its output going to `RUN_DIR.log`.
fn start(simoun: &Path, run: Run, threads: usize) -> Result<Running> {
    let status = RunStatus::of(&run);
    if let Some(parent) = run.dir.parent() {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let log = run.dir.with_extension("log");
    let out = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .with_context(|| format!("opening {}", log.display()))?;
    let mut command = Command::new(simoun);
    command.arg("train");
    match status {
        RunStatus::Interrupted => {
            command.arg("--resume").arg(&run.dir);
        }
        _ => {
            run.record_args()?;
            command.args(&run.train_args);
        }
    }
    command
        .env("RAYON_NUM_THREADS", threads.to_string())
        .stdin(Stdio::null())
        .stdout(out.try_clone()?)
        .stderr(out);
    let child = command
        .spawn()
        .with_context(|| format!("starting {}", simoun.display()))?;
    println!("{:<9} {}", status.label(), run.dir.display());
    Ok(Running { run, child, log })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// A stand-in for `simoun train`: records its arguments, and for a new run writes a
    /// checkpoint and an evaluation at the budget (a resumed one too), except for seed 9,
    /// which fails.
    const STAND_IN: &str = r#"#!/bin/sh
echo "$@" >> "$SWEEP_CALLS"
dir=""
prev=""
for a in "$@"; do
  if [ "$prev" = "--run-dir" ] || [ "$prev" = "--resume" ]; then dir="$a"; fi
  if [ "$prev" = "--seed" ] && [ "$a" = "9" ]; then exit 3; fi
  prev="$a"
done
mkdir -p "$dir/checkpoint"
: > "$dir/checkpoint/state.bin"
printf 'env_step,mean_return,std_return,episodes
0,1,0,1
2000,5,0,1
' > "$dir/eval.csv"
"#;

    fn experiment_runs(root: &Path, args: &SweepArgs) -> Vec<Run> {
        load(root, args).unwrap().1
    }

    #[test]
    fn a_sweep_skips_finished_runs_resumes_interrupted_ones_and_names_failures() {
        let base = std::env::temp_dir().join(format!("xtask-sweep-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(base.join("experiments")).unwrap();
        let bin = base.join("simoun");
        std::fs::write(&bin, STAND_IN).unwrap();
        std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
        let calls = base.join("calls.txt");
        let text = "description = \"t\"\ntasks = [\"cartpole-swingup\"]\nseeds = [1, 2]\n\
                    observation = \"state\"\nenv_steps = 2000\n[[variants]]\nname = \"a\"\n";
        std::fs::write(base.join("experiments/t.toml"), text).unwrap();
        // SAFETY (env): this crate's tests touch no other variable and read these only here.
        unsafe {
            std::env::set_var("SIMOUN_BIN", &bin);
            std::env::set_var("SWEEP_CALLS", &calls);
        }
        let args = SweepArgs {
            experiment: "t".into(),
            runs: base.join("runs"),
            backend: None,
            variants: Vec::new(),
            seeds: Vec::new(),
        };
        run(&base, &args, 2, "cargo").unwrap();
        let first = std::fs::read_to_string(&calls).unwrap();
        assert_eq!(first.lines().count(), 2, "both runs started: {first}");
        assert!(
            first
                .lines()
                .all(|l| l.starts_with("train --task cartpole-swingup"))
        );

        run(&base, &args, 2, "cargo").unwrap();
        assert_eq!(
            std::fs::read_to_string(&calls).unwrap(),
            first,
            "finished runs are not started again"
        );

        let seed2 = base.join("runs/t/a/cartpole-swingup/seed-2");
        std::fs::write(
            seed2.join("eval.csv"),
            "env_step,mean_return,std_return,episodes\n0,1,0,1\n",
        )
        .unwrap();
        run(&base, &args, 1, "cargo").unwrap();
        let third = std::fs::read_to_string(&calls).unwrap();
        let last = third.lines().last().unwrap();
        assert_eq!(
            last,
            format!("train --resume {}", seed2.display()),
            "{third}"
        );

        // An edited experiment does not resume a run started with other arguments.
        std::fs::write(
            seed2.join("eval.csv"),
            "env_step,mean_return,std_return,episodes\n0,1,0,1\n",
        )
        .unwrap();
        std::fs::write(
            base.join("experiments/t.toml"),
            text.replace(
                "env_steps = 2000",
                "env_steps = 2000\nset = [\"batch_size=7\"]",
            ),
        )
        .unwrap();
        let err = run(&base, &args, 1, "cargo").unwrap_err().to_string();
        assert!(
            err.contains("1 runs were started with other arguments"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_to_string(&calls).unwrap(),
            third,
            "the changed run is not resumed"
        );
        let change = experiment_runs(&base, &args)
            .into_iter()
            .find(|r| r.dir == seed2)
            .unwrap()
            .changed_args()
            .unwrap();
        assert!(change.contains("batch_size=7"), "{change}");
        std::fs::write(base.join("experiments/t.toml"), text).unwrap();

        let failing = SweepArgs {
            experiment: base.join("experiments/f.toml").display().to_string(),
            runs: base.join("runs"),
            backend: None,
            variants: Vec::new(),
            seeds: Vec::new(),
        };
        std::fs::write(
            base.join("experiments/f.toml"),
            text.replace("[1, 2]", "[9]"),
        )
        .unwrap();
        let err = run(&base, &failing, 1, "cargo").unwrap_err().to_string();
        assert!(err.contains("1 runs failed"), "{err}");
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn variants_and_seeds_filter_the_runs_and_a_sweep_takes_them_seed_by_seed() {
        let base = std::env::temp_dir().join(format!("xtask-order-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(base.join("experiments")).unwrap();
        let text = "description = \"t\"\ntasks = [\"cartpole-swingup\"]\nseeds = [3, 1]\n\
                    observation = \"state\"\nenv_steps = 2000\n[[variants]]\nname = \"a\"\n\
                    [[variants]]\nname = \"b\"\n[[variants]]\nname = \"c\"\n";
        std::fs::write(base.join("experiments/t.toml"), text).unwrap();
        let filtered = |variants: &[&str], seeds: &[u64]| SweepArgs {
            experiment: "t".into(),
            runs: base.join("runs"),
            backend: None,
            variants: variants.iter().map(|v| v.to_string()).collect(),
            seeds: seeds.to_vec(),
        };
        let args = |variants: &[&str]| filtered(variants, &[]);
        let names = |runs: &[Run]| {
            runs.iter()
                .map(|r| format!("{}{}", r.variant, r.seed))
                .collect::<Vec<_>>()
        };
        let mut all = experiment_runs(&base, &args(&[]));
        assert_eq!(names(&all), ["a3", "a1", "b3", "b1", "c3", "c1"]);
        seed_by_seed(&mut all, &[3, 1]);
        assert_eq!(names(&all), ["a3", "b3", "c3", "a1", "b1", "c1"]);
        let some = experiment_runs(&base, &args(&["c", "a"]));
        assert_eq!(names(&some), ["a3", "a1", "c3", "c1"]);
        let err = load(&base, &args(&["a", "d"])).unwrap_err().to_string();
        assert!(
            err.contains("no variant `d`") && err.contains("a, b, c"),
            "{err}"
        );
        let one_seed = experiment_runs(&base, &filtered(&["b"], &[1]));
        assert_eq!(names(&one_seed), ["b1"]);
        let err = load(&base, &filtered(&[], &[3, 2]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("no seed 2") && err.contains("3, 1"), "{err}");
        let _ = std::fs::remove_dir_all(&base);
    }
}
