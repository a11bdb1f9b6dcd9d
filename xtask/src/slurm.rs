//! `cargo xtask sweep slurm EXP`: an experiment as one Slurm job array, one array task per
//! run. Each task starts its run, or resumes it when a checkpoint exists, so a task that
//! is preempted or requeued continues where it stopped: Slurm's SIGTERM (preemption, the
//! time limit, `scancel --signal=TERM`) reaches `simoun`, which writes a checkpoint and
//! exits 0.

use crate::experiment::{Experiment, Run, RunStatus};
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The sbatch options a user sets.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SlurmOptions {
    /// Write the manifest and the script, print the sbatch command, submit nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// `--partition`.
    #[arg(long)]
    pub partition: Option<String>,
    /// `--time` of each task (e.g. `2-00:00:00`); Slurm's SIGTERM comes 120 s before.
    #[arg(long)]
    pub time: Option<String>,
    /// `--cpus-per-task` (also each run's RAYON_NUM_THREADS).
    #[arg(long, default_value_t = 2)]
    pub cpus_per_task: u32,
    /// GPUs per task (`--gres=gpu:N`); pair with `--set backend=cuda` in the experiment.
    #[arg(long)]
    pub gpus: Option<u32>,
    /// `--mem` of each task (e.g. `16G`).
    #[arg(long)]
    pub mem: Option<String>,
    /// Any other sbatch option, written as given (repeatable), e.g. `--sbatch=--qos=long`.
    #[arg(long = "sbatch", value_name = "OPTION")]
    pub extra: Vec<String>,
}

/// What `sweep slurm` wrote, and the job it submitted.
#[derive(Debug)]
pub struct Submission {
    /// The job array's script.
    pub script: PathBuf,
    /// One line per array task: run directory, then its `simoun train` arguments.
    pub manifest: PathBuf,
    /// The runs in array order.
    pub runs: Vec<Run>,
    /// The job id (none with `--dry-run`, or when nothing is left to run).
    pub job: Option<String>,
}

/// Writes the manifest and the job-array script of `experiment`'s unfinished runs, and
/// submits it unless `dry_run`.
pub fn submit(
    experiment: &Experiment,
    runs: Vec<Run>,
    runs_root: &Path,
    simoun: &Path,
    options: &SlurmOptions,
) -> Result<Submission> {
    let runs: Vec<Run> = runs
        .into_iter()
        .filter(|r| RunStatus::of(r) != RunStatus::Finished)
        .collect();
    // A run started with other arguments would resume with its own config, not the
    // file's: refuse before anything is submitted.
    if let Some((run, change)) = runs.iter().find_map(|r| r.changed_args().map(|c| (r, c))) {
        bail!(
            "{}: {change}; move the run away to start it afresh, or restore the experiment file",
            run.dir.display()
        );
    }
    if !options.dry_run {
        for run in runs.iter().filter(|r| RunStatus::of(r) == RunStatus::New) {
            run.record_args()?;
        }
    }
    let dir = runs_root.join(&experiment.name).join("slurm");
    std::fs::create_dir_all(dir.join("logs"))
        .with_context(|| format!("creating {}", dir.display()))?;
    let manifest = dir.join("manifest.tsv");
    let mut text = String::new();
    for run in &runs {
        let fields = std::iter::once(run.dir.display().to_string()).chain(run.train_args.clone());
        let fields: Vec<String> = fields.collect();
        if let Some(bad) = fields.iter().find(|f| f.contains(['\t', '\n'])) {
            bail!("`{bad}`: a tab or newline cannot go into the manifest");
        }
        writeln!(text, "{}", fields.join("\t")).expect("a String takes writes");
    }
    std::fs::write(&manifest, text).with_context(|| format!("writing {}", manifest.display()))?;
    let script = dir.join("sweep.sbatch");
    std::fs::write(
        &script,
        script_text(experiment, &runs, &manifest, &dir, simoun, options),
    )
    .with_context(|| format!("writing {}", script.display()))?;
    let mut submission = Submission {
        script,
        manifest,
        runs,
        job: None,
    };
    if submission.runs.is_empty() {
        println!("sweep slurm {}: every run is finished", experiment.name);
        return Ok(submission);
    }
    println!(
        "sweep slurm {}: {} array tasks; manifest {}, script {}",
        experiment.name,
        submission.runs.len(),
        submission.manifest.display(),
        submission.script.display()
    );
    if options.dry_run {
        println!("submit with: sbatch {}", submission.script.display());
        return Ok(submission);
    }
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(&submission.script)
        .output()
        .context("running sbatch (is Slurm installed here?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            submission.script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let job = String::from_utf8_lossy(&out.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    println!("submitted job array {job}");
    submission.job = Some(job);
    Ok(submission)
}

/// The job-array script: each task reads its line of the manifest and starts or resumes
/// that run through `srun`, so that Slurm's signals reach `simoun`.
fn script_text(
    experiment: &Experiment,
    runs: &[Run],
    manifest: &Path,
    dir: &Path,
    simoun: &Path,
    o: &SlurmOptions,
) -> String {
    let mut s = String::from("#!/bin/bash\n");
    let mut opt = |line: String| {
        s.push_str("#SBATCH ");
        s.push_str(&line);
        s.push('\n');
    };
    opt(format!("--job-name=simoun-{}", experiment.name));
    opt(format!("--array=0-{}", runs.len().saturating_sub(1)));
    opt("--ntasks=1".into());
    opt(format!("--cpus-per-task={}", o.cpus_per_task));
    opt(format!("--output={}/logs/%A_%a.out", dir.display()));
    opt("--open-mode=append".into());
    // Preemption and requeue: the task may run again; it resumes from its checkpoint.
    opt("--requeue".into());
    // SIGTERM to the run 120 s before the time limit, time enough for a checkpoint.
    opt("--signal=TERM@120".into());
    if let Some(p) = &o.partition {
        opt(format!("--partition={p}"));
    }
    if let Some(t) = &o.time {
        opt(format!("--time={t}"));
    }
    if let Some(g) = o.gpus {
        opt(format!("--gres=gpu:{g}"));
    }
    if let Some(m) = &o.mem {
        opt(format!("--mem={m}"));
    }
    for e in &o.extra {
        opt(e.clone());
    }
    let _ = write!(
        s,
        r#"# {description}
# One array task per line of {manifest} (run directory, then `simoun train` arguments).
set -euo pipefail
IFS=$'\t' read -r -a fields < <(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" {manifest_q})
dir="${{fields[0]}}"
export RAYON_NUM_THREADS="${{SLURM_CPUS_PER_TASK:-1}}"
if [ -f "$dir/checkpoint/state.bin" ] || [ -f "$dir/checkpoint.old/state.bin" ]; then
  echo "task $SLURM_ARRAY_TASK_ID (restart ${{SLURM_RESTART_COUNT:-0}}): resuming $dir"
  args=(train --resume "$dir")
else
  echo "task $SLURM_ARRAY_TASK_ID (restart ${{SLURM_RESTART_COUNT:-0}}): starting $dir"
  args=(train "${{fields[@]:1}}")
fi
mkdir -p "$(dirname "$dir")"
exec srun --ntasks=1 {simoun_q} "${{args[@]}}"
"#,
        description = experiment.description,
        manifest = manifest.display(),
        manifest_q = shell_quote(&manifest.display().to_string()),
        simoun_q = shell_quote(&simoun.display().to_string()),
    );
    s
}

/// `text` as one single-quoted shell word.
fn shell_quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_carries_the_options_and_reads_its_manifest_line() {
        let e = Experiment::parse(
            "e",
            "description = \"d\"\ntasks = [\"cartpole-swingup\"]\nseeds = [1, 2, 3]\n\
             env_steps = 10\n[[variants]]\nname = \"v\"\nset = [\"agent.encoder.beta={ fixed = 0.5 }\"]\n",
        )
        .unwrap();
        let root = std::env::temp_dir().join(format!("xtask-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let runs = e.runs(&root);
        let options = SlurmOptions {
            dry_run: true,
            partition: Some("gpu".into()),
            time: Some("1-00:00:00".into()),
            cpus_per_task: 8,
            gpus: Some(1),
            mem: Some("32G".into()),
            extra: vec!["--qos=long".into()],
        };
        let s = submit(&e, runs, &root, Path::new("/opt/simoun"), &options).unwrap();
        assert!(s.job.is_none(), "a dry run submits nothing");
        let script = std::fs::read_to_string(&s.script).unwrap();
        for line in [
            "#SBATCH --array=0-2",
            "#SBATCH --cpus-per-task=8",
            "#SBATCH --partition=gpu",
            "#SBATCH --time=1-00:00:00",
            "#SBATCH --gres=gpu:1",
            "#SBATCH --mem=32G",
            "#SBATCH --qos=long",
            "#SBATCH --requeue",
            "#SBATCH --signal=TERM@120",
            "exec srun --ntasks=1 '/opt/simoun'",
        ] {
            assert!(script.contains(line), "{line} in:\n{script}");
        }
        let manifest = std::fs::read_to_string(&s.manifest).unwrap();
        let lines: Vec<&str> = manifest.lines().collect();
        assert_eq!(lines.len(), 3);
        let fields: Vec<&str> = lines[2].split('\t').collect();
        assert!(fields[0].ends_with("e/v/cartpole-swingup/seed-3"));
        assert!(
            fields.contains(&"agent.encoder.beta={ fixed = 0.5 }"),
            "{fields:?}"
        );
        let _ = std::fs::remove_dir_all(root);
    }
}

/// A sweep on a real one-node Slurm cluster (`tests/slurm/one-node.sh`), where this machine
/// can run one: root, Debian's slurm-wlm and munge, and the release `simoun` that the
/// workspace's test build makes. Elsewhere it prints why it skips.
#[cfg(test)]
mod one_node {
    use super::*;
    use std::time::{Duration, Instant};

    /// The cluster, stopped on drop.
    struct Cluster(PathBuf, PathBuf);

    impl Drop for Cluster {
        fn drop(&mut self) {
            let _ = Command::new(&self.0).arg("stop").arg(&self.1).status();
        }
    }

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    /// Why this machine cannot run the test, if it cannot.
    fn missing(simoun: &Path) -> Option<String> {
        let uid = Command::new("id").arg("-u").output().ok()?;
        if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
            return Some("not root (the cluster's daemons run as root)".into());
        }
        for tool in ["sbatch", "slurmctld", "slurmd", "munged", "scontrol"] {
            let found = Command::new("sh")
                .args(["-c", &format!("command -v {tool}")])
                .output()
                .is_ok_and(|o| o.status.success());
            if !found {
                return Some(format!(
                    "`{tool}` is not installed (apt-get install slurm-wlm munge)"
                ));
            }
        }
        if !simoun.exists() {
            return Some(format!("{} is not built", simoun.display()));
        }
        None
    }

    fn queue_holds(job: &str) -> bool {
        let out = Command::new("squeue")
            .args(["-h", "-j", job, "-o", "%i"])
            .output()
            .unwrap();
        !String::from_utf8_lossy(&out.stdout).trim().is_empty()
    }

    fn wait_for(what: &str, limit: Duration, mut done: impl FnMut() -> bool) {
        let start = Instant::now();
        while !done() {
            assert!(start.elapsed() < limit, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    fn train_rows(dir: &Path) -> usize {
        std::fs::read_to_string(dir.join("train.csv"))
            .map_or(0, |t| t.lines().count().saturating_sub(1))
    }

    #[test]
    fn a_job_array_finishes_resumes_a_cancelled_task_and_equals_local_runs() {
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map_or_else(|| repo().join("target"), PathBuf::from);
        let simoun = target.join("release/simoun");
        if let Some(why) = missing(&simoun) {
            eprintln!("skipped: no one-node Slurm cluster here: {why}");
            return;
        }
        let base = std::env::temp_dir().join(format!("xtask-slurm-cluster-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let script = repo().join("tests/slurm/one-node.sh");
        let started = Command::new(&script)
            .arg("start")
            .arg(base.join("cluster"))
            .output()
            .unwrap();
        if !started.status.success() {
            eprintln!(
                "skipped: the one-node cluster did not start: {}",
                String::from_utf8_lossy(&started.stderr)
            );
            return;
        }
        let cluster = Cluster(script, base.join("cluster"));
        // SAFETY (env): SLURM_CONF is read by this test's Slurm commands only.
        unsafe { std::env::set_var("SLURM_CONF", base.join("cluster/slurm.conf")) };

        let experiment = Experiment::parse(
            "slurm-test",
            "description = \"two deterministic state runs\"\n\
             tasks = [\"cartpole-swingup\"]\nseeds = [1, 2]\nobservation = \"state\"\n\
             env_steps = 16000\neval_every = 4000\n\
             set = [\"action_repeat=2\", \"init_transitions=500\", \"eval_episodes=1\", \
             \"checkpoint_every=1000\", \"agent.hidden_dim=128\", \"deterministic=true\"]\n\
             [[variants]]\nname = \"sac\"\n",
        )
        .unwrap();
        let on_slurm = base.join("slurm-runs");
        let options = SlurmOptions {
            cpus_per_task: 1,
            ..SlurmOptions::default()
        };
        let submission = submit(
            &experiment,
            experiment.runs(&on_slurm),
            &on_slurm,
            &simoun,
            &options,
        )
        .unwrap();
        let job = submission.job.clone().expect("submitted");
        let second = &submission.runs[1];
        wait_for(
            "the second run's fourth episode",
            Duration::from_secs(300),
            || train_rows(&second.dir) >= 4,
        );
        let task = format!("{job}_1");
        let cancelled = Command::new("scancel")
            .args(["--signal=TERM", &task])
            .status()
            .unwrap();
        assert!(cancelled.success());
        wait_for(
            "the cancelled task to end",
            Duration::from_secs(120),
            || !queue_holds(&task),
        );
        assert_eq!(
            RunStatus::of(second),
            RunStatus::Interrupted,
            "SIGTERM left a checkpoint and an unfinished run"
        );
        // The SIGTERM checkpoint's step: the cut episode's train.csv row.
        let cut: u64 = std::fs::read_to_string(second.dir.join("train.csv"))
            .unwrap()
            .lines()
            .last()
            .and_then(|l| l.split(',').next()?.parse().ok())
            .unwrap();
        let requeued = Command::new("scontrol")
            .args(["requeue", &task])
            .output()
            .unwrap();
        assert!(
            requeued.status.success(),
            "{}",
            String::from_utf8_lossy(&requeued.stderr)
        );
        wait_for("the job array to finish", Duration::from_secs(600), || {
            !queue_holds(&job)
        });
        for run in &submission.runs {
            assert_eq!(
                RunStatus::of(run),
                RunStatus::Finished,
                "{}",
                run.dir.display()
            );
        }
        let logs = std::fs::read_to_string(
            submission
                .script
                .parent()
                .unwrap()
                .join(format!("logs/{job}_1.out")),
        )
        .unwrap();
        assert!(
            logs.contains("starting") && logs.contains("resuming"),
            "{logs}"
        );

        // The same runs here, one after another. Deterministic: the uninterrupted task's
        // eval.csv is the local run's byte for byte; the cancelled one's up to its SIGTERM
        // checkpoint, which cut an episode (the resumed run starts a new one, so it goes on
        // along another trajectory), with every later evaluation logged once.
        let here = base.join("local-runs");
        for run in experiment.runs(&here) {
            let out = Command::new(&simoun)
                .arg("train")
                .args(&run.train_args)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let rows = |dir: &Path| -> Vec<String> {
            std::fs::read_to_string(dir.join("eval.csv"))
                .unwrap()
                .lines()
                .map(str::to_string)
                .collect()
        };
        let local = experiment.runs(&here);
        assert_eq!(
            rows(&submission.runs[0].dir),
            rows(&local[0].dir),
            "task 0 = local run"
        );
        let (resumed, twin) = (rows(&second.dir), rows(&local[1].dir));
        assert_eq!(
            resumed.len(),
            twin.len(),
            "one row per evaluation:\n{resumed:?}"
        );
        for (r, t) in resumed.iter().zip(&twin).skip(1) {
            let step: u64 = r.split(',').next().unwrap().parse().unwrap();
            if step <= cut {
                assert_eq!(r, t, "before the cut at env step {cut}");
            }
        }
        eprintln!(
            "one-node Slurm: job array {job} of 2 runs finished; task 1 stopped by SIGTERM at \
             env step {cut}, requeued and resumed; task 0's eval.csv equals the local run's, \
             task 1's up to the cut"
        );
        // Stopped before its state directory, which holds the daemons' pid files, goes.
        drop(cluster);
        let _ = std::fs::remove_dir_all(&base);
    }
}
