//! `simoun`: the command line behind `cargo xtask train|eval|bench`.

use anyhow::{Context, Result, bail};
use simoun_train::bench::{EnvBenchArgs, bench_env};
use std::path::PathBuf;

const USAGE: &str = "usage: simoun <command> [options]

commands:
  bench env [--task NAME] [--action-repeat N] [--steps N] [--repeats N]
      pixel env steps/s, ours vs dm_control (same task, repeat, frame size, quality)
  train, eval
      the Simoun agent (not in this build yet: see the README's status table)";

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("bench") => bench(&args[1..]),
        Some(cmd @ ("train" | "eval")) => bail!(
            "`{cmd}` is not available yet: the agent (replay, networks, losses, SAC) is being built; see the README's status table"
        ),
        Some("-h" | "--help") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => bail!("unknown command `{other}`\n{USAGE}"),
    }
}

fn bench(args: &[String]) -> Result<()> {
    let Some(part) = args.first() else {
        bail!("bench needs a part: env\n{USAGE}");
    };
    let opts = Options::parse(&args[1..])?;
    match part.as_str() {
        "env" => {
            let root = repo_root()?;
            bench_env(&EnvBenchArgs {
                task: opts.get("task").unwrap_or("cartpole-swingup").to_string(),
                action_repeat: opts.number("action-repeat")?,
                steps: opts.number("steps")?.unwrap_or(200),
                repeats: opts.number("repeats")?.unwrap_or(3),
                python: root.join(".venv/bin/python"),
                root,
            })
        }
        other => bail!("unknown bench part `{other}` (available: env)"),
    }
}

/// `--key value` pairs.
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

    fn get(&self, key: &str) -> Option<&str> {
        self.0
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn number(&self, key: &str) -> Result<Option<usize>> {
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
