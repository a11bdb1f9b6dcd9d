//! `simoun`: the command line behind `cargo xtask train|eval|bench`.

use anyhow::{Context, Result, bail};
use simoun_nn::InteractionKind;
use simoun_train::bench::{
    EnvBenchArgs, ReplayBenchArgs, UpdateBenchArgs, bench_env, bench_replay, bench_update,
};
use simoun_train::trainer::available_backends;
use simoun_train::{ObservationMode, TrainConfig, Trainer};
use std::path::PathBuf;

const USAGE: &str = "usage: simoun <command> [options]

commands:
  train [--task NAME] [--observation pixels|state] [--seed N] [--config FILE]
        [--run-dir DIR] [--set key=value]... [--stop-at ENV_STEP] [--backend NAME]
      train Simoun (pixels, the default) or plain SAC (state) with the paper's settings
      (docs/commands.md lists every config key); default task cartpole-swingup
  train --resume RUN_DIR [--stop-at ENV_STEP]
      continue a run from its last checkpoint
  eval RUN_DIR [--episodes N]
      evaluate a run's last checkpoint with the mean action
  bench env [--task NAME] [--action-repeat N] [--steps N] [--repeats N]
      pixel env steps/s, ours vs dm_control (same task, repeat, frame size, quality)
  bench replay [--transitions N] [--batch N] [--repeats N] [--skip-update true]
      replay bytes per transition, batch sampling time, and one update for scale
  bench update [--batch 128,64] [--encoder-batch N] [--size N] [--repeats N] [--rounds N]
      [--slow-references true] [--only-default true] [--backend NAME] [--reference-device cpu|cuda]
      [--skip-reference true] [--interaction structural|gated-r1]
      one encoder step and one full Simoun update per CPU backend, next to PyTorch";

fn main() -> Result<()> {
    simoun_train::allocator::keep_freed_memory();
    let args: Vec<String> = std::env::args().skip(1).collect();
    // `--help` anywhere (`simoun train --help`, `cargo xtask bench update --help`) is a
    // request for the usage, not an option missing its value.
    if args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return Ok(());
    }
    match args.first().map(String::as_str) {
        Some("bench") => bench(&args[1..]),
        Some("train") => train(&args[1..]),
        Some("eval") => eval(&args[1..]),
        None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => bail!("unknown command `{other}`\n{USAGE}"),
    }
}

fn train(args: &[String]) -> Result<()> {
    let opts = Options::parse(args)?;
    let stop_at = opts.number("stop-at")?;
    let mut trainer = if let Some(dir) = opts.get("resume") {
        opts.only(&["resume", "stop-at"])?;
        Trainer::resume(&PathBuf::from(dir))?
    } else {
        opts.only(&[
            "task",
            "observation",
            "seed",
            "config",
            "run-dir",
            "set",
            "stop-at",
            "backend",
        ])?;
        let task = opts.get("task").unwrap_or("cartpole-swingup");
        let mut config = match (opts.get("config"), opts.get("observation")) {
            (Some(file), _) => TrainConfig::from_file(&PathBuf::from(file))?,
            (None, None | Some("pixels")) => TrainConfig::for_task(task)?,
            (None, Some("state")) => TrainConfig::dmc_state(task)?,
            (None, Some(other)) => bail!("--observation expects pixels or state, got `{other}`"),
        };
        if opts.get("config").is_some() && opts.get("task").is_some() {
            config.task = task.to_string();
        }
        if let Some(seed) = opts.number("seed")? {
            config.seed = seed;
        }
        if let Some(backend) = opts.get("backend") {
            config.backend = backend.to_string();
        }
        let config = config.with_overrides(&opts.all("set"))?;
        config.validate()?;
        let obs = match config.observation {
            ObservationMode::Pixels => "pixels",
            ObservationMode::State => "state",
        };
        let run_dir = opts.get("run-dir").map(PathBuf::from).unwrap_or_else(|| {
            PathBuf::from(format!("runs/{}-{obs}-seed{}", config.task, config.seed))
        });
        Trainer::new(config, &run_dir)?
    };
    if let Some(step) = stop_at {
        trainer.stop_at(step);
    }
    trainer.run()
}

fn eval(args: &[String]) -> Result<()> {
    let dir = args.first().context("eval needs a run directory")?;
    let opts = Options::parse(&args[1..])?;
    opts.only(&["episodes"])?;
    let mut trainer = Trainer::resume(&PathBuf::from(dir))?;
    let episodes = opts.number("episodes")?.map(|n| n as usize).unwrap_or(20);
    let (mean, std, n) = trainer.evaluate(episodes)?;
    println!(
        "eval {dir} at env step {}: return {mean:.1} +- {std:.1} over {n} episodes (mean action)",
        trainer.env_step()
    );
    Ok(())
}

fn bench(args: &[String]) -> Result<()> {
    let Some(part) = args.first() else {
        bail!("bench needs a part: env, replay or update\n{USAGE}");
    };
    let opts = Options::parse(&args[1..])?;
    match part.as_str() {
        "env" => {
            opts.only(&["task", "action-repeat", "steps", "repeats"])?;
            let root = repo_root()?;
            bench_env(&EnvBenchArgs {
                task: opts.get("task").unwrap_or("cartpole-swingup").to_string(),
                action_repeat: opts.number("action-repeat")?.map(|n| n as usize),
                steps: opts.number("steps")?.map_or(200, |n| n as usize),
                repeats: opts.number("repeats")?.map_or(3, |n| n as usize),
                python: root.join(".venv/bin/python"),
                root,
            })
        }
        "replay" => {
            opts.only(&["transitions", "batch", "repeats", "skip-update"])?;
            bench_replay(&ReplayBenchArgs {
                transitions: opts.number("transitions")?.map_or(50_000, |n| n as usize),
                batch: opts.number("batch")?.map_or(128, |n| n as usize),
                repeats: opts.number("repeats")?.map_or(5, |n| n as usize),
                skip_update: opts.get("skip-update") == Some("true"),
            })
        }
        "update" => {
            opts.only(&[
                "batch",
                "encoder-batch",
                "size",
                "repeats",
                "rounds",
                "slow-references",
                "only-default",
                "backend",
                "reference-device",
                "skip-reference",
                "interaction",
            ])?;
            let root = repo_root()?;
            let batches = match opts.get("batch") {
                Some(list) => list
                    .split(',')
                    .map(|b| {
                        b.trim()
                            .parse::<usize>()
                            .with_context(|| format!("--batch: `{b}` is not a batch size"))
                    })
                    .collect::<Result<Vec<_>>>()?,
                None => vec![128, 64],
            };
            bench_update(&UpdateBenchArgs {
                batches,
                encoder_batch: opts.number("encoder-batch")?.map_or(128, |n| n as usize),
                size: opts.number("size")?.map_or(84, |n| n as usize),
                repeats: opts.number("repeats")?.map_or(3, |n| n as usize),
                rounds: match opts.number("rounds")? {
                    Some(0) => bail!("--rounds: at least 1 round"),
                    n => n.map_or(1, |n| n as usize),
                },
                slow_references: opts.get("slow-references") == Some("true"),
                only_default: opts.get("only-default") == Some("true"),
                backend: match opts.get("backend") {
                    Some(b) if available_backends().contains(&b) => Some(b.to_string()),
                    Some(other) => bail!(
                        "--backend: `{other}` is not a backend of this build ({})",
                        available_backends().join(", ")
                    ),
                    None => None,
                },
                reference_device: opts.get("reference-device").unwrap_or("cpu").to_string(),
                skip_reference: opts.get("skip-reference") == Some("true"),
                interaction: match opts.get("interaction").unwrap_or("structural") {
                    "structural" => InteractionKind::Structural,
                    "gated-r1" => InteractionKind::GatedR1,
                    other => bail!(
                        "--interaction: `{other}` is not a module the reference has \
                         (structural, gated-r1)"
                    ),
                },
                python: root.join(".venv/bin/python"),
                root,
            })
        }
        other => bail!("unknown bench part `{other}` (available: env, replay, update)"),
    }
}

/// `--key value` pairs, in order (a key may repeat, as `--set`).
struct Options(Vec<(String, String)>);

impl Options {
    fn parse(args: &[String]) -> Result<Self> {
        let mut pairs = Vec::new();
        let mut it = args.iter();
        while let Some(key) = it.next() {
            let key = key
                .strip_prefix("--")
                .with_context(|| format!("expected an option like --task, got `{key}`"))?;
            let value = it
                .next()
                .with_context(|| format!("--{key} needs a value"))?;
            pairs.push((key.to_string(), value.clone()));
        }
        Ok(Self(pairs))
    }

    fn only(&self, allowed: &[&str]) -> Result<()> {
        for (k, _) in &self.0 {
            if !allowed.contains(&k.as_str()) {
                bail!(
                    "unknown option --{k} here (allowed: --{})",
                    allowed.join(", --")
                );
            }
        }
        Ok(())
    }

    fn get(&self, key: &str) -> Option<&str> {
        self.0
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn all(&self, key: &str) -> Vec<String> {
        self.0
            .iter()
            .filter(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
            .collect()
    }

    fn number(&self, key: &str) -> Result<Option<u64>> {
        self.get(key)
            .map(|v| {
                v.parse()
                    .with_context(|| format!("--{key} expects a whole number, got `{v}`"))
            })
            .transpose()
    }
}

fn repo_root() -> Result<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .and_then(|p| p.parent())
        .context("cannot locate the repository root")?
        .to_path_buf();
    Ok(root)
}
