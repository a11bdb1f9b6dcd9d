//! Experiments as files: `experiments/NAME.toml` lists tasks, seeds, variants (config
//! overrides over the task presets), the env-step budget and the evaluation points; each
//! (variant, task, seed) is one run with a directory of its own.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// One variant of an experiment: a name, an agent preset and the `--set` overrides that
/// make it.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Its directory name and label.
    pub name: String,
    /// The agent preset (`configs/agents/NAME.toml`, `simoun train --agent`); `None`:
    /// the task preset's Simoun.
    pub agent: Option<String>,
    /// `key=value` overrides, as `simoun train --set` takes them.
    pub set: Vec<String>,
    /// Further overrides for some tasks only (`task_set = { "cheetah-run" = [...] }`),
    /// after `set`: a method's per-task protocol, such as its action repeat.
    pub task_set: Vec<(String, Vec<String>)>,
}

/// A parsed experiment file.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The file's stem.
    pub name: String,
    /// The file it was read from (`NAME.toml` for a parsed text).
    pub file: PathBuf,
    /// What it reproduces.
    pub description: String,
    /// Task presets (`configs/tasks/`).
    pub tasks: Vec<String>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// `pixels` (default) or `state`.
    pub observation: String,
    /// Env steps of each run.
    pub env_steps: u64,
    /// Evaluate every this many env steps (the task preset's when absent).
    pub eval_every: Option<u64>,
    /// Overrides for every variant (before the variant's own).
    pub set: Vec<String>,
    /// The variants.
    pub variants: Vec<Variant>,
    /// Env steps at which `cargo xtask report` tabulates the runs (default: the budget).
    pub report_at: Vec<u64>,
    /// The paper's table the report prints beside ours (`experiments/paper/NAME.csv`).
    pub paper: Option<String>,
}

/// One run of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Its variant.
    pub variant: String,
    /// Its task.
    pub task: String,
    /// Its seed.
    pub seed: u64,
    /// Its run directory.
    pub dir: PathBuf,
    /// The arguments of `simoun train` that start it.
    pub train_args: Vec<String>,
    /// Its budget (for telling a finished run).
    pub env_steps: u64,
}

const KEYS: [&str; 10] = [
    "description",
    "report_at",
    "paper",
    "tasks",
    "seeds",
    "observation",
    "env_steps",
    "eval_every",
    "set",
    "variants",
];

impl Experiment {
    /// `experiments/NAME.toml` under `root`, or the file `name_or_path` names.
    pub fn resolve(root: &Path, name_or_path: &str) -> PathBuf {
        let path = PathBuf::from(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.components().count() > 1 {
            path
        } else {
            root.join("experiments")
                .join(format!("{name_or_path}.toml"))
        }
    }

    /// The experiment whose runs are in `exp_dir` (`RUNS/EXP`): `name` (a name or file)
    /// or, without one, the directory's name; an error where `exp_dir` is not a directory.
    pub fn of_runs(root: &Path, exp_dir: &Path, name: Option<&str>) -> Result<Self> {
        let name = match name {
            Some(name) => name.to_string(),
            None => exp_dir
                .file_name()
                .and_then(|n| n.to_str())
                .with_context(|| {
                    format!(
                        "{}: name the experiment with --experiment",
                        exp_dir.display()
                    )
                })?
                .to_string(),
        };
        let experiment = Self::load(&Self::resolve(root, &name))?;
        if !exp_dir.is_dir() {
            bail!("{}: not a directory of runs", exp_dir.display());
        }
        Ok(experiment)
    }

    /// Reads and checks an experiment file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading experiment {}", path.display()))?;
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .context("an experiment file needs a name")?
            .to_string();
        let mut experiment =
            Self::parse(&name, &text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        experiment.file = path.to_path_buf();
        Ok(experiment)
    }

    /// Parses the text of experiment `name`.
    pub fn parse(name: &str, text: &str) -> Result<Self> {
        let table: toml::Table = text.parse().context("not valid TOML")?;
        if let Some(unknown) = table.keys().find(|k| !KEYS.contains(&k.as_str())) {
            bail!(
                "unknown field `{unknown}` (expected one of {})",
                KEYS.join(", ")
            );
        }
        let strings = |t: &toml::Table, key: &str, required: bool| -> Result<Vec<String>> {
            match t.get(key) {
                None if required => bail!("field `{key}` is missing"),
                None => Ok(Vec::new()),
                Some(v) => v
                    .as_array()
                    .with_context(|| format!("field `{key}`: expected a list of strings"))?
                    .iter()
                    .map(|x| {
                        x.as_str().map(str::to_string).with_context(|| {
                            format!("field `{key}`: expected a list of strings, found {x}")
                        })
                    })
                    .collect(),
            }
        };
        let positive = |key: &str| -> Result<Option<u64>> {
            match table.get(key) {
                None => Ok(None),
                Some(v) => match v.as_integer() {
                    Some(n) if n > 0 => Ok(Some(n as u64)),
                    _ => bail!("field `{key}`: expected a positive integer, found {v}"),
                },
            }
        };
        let tasks = strings(&table, "tasks", true)?;
        if tasks.is_empty() {
            bail!("field `tasks`: the list is empty");
        }
        let seeds: Vec<u64> = table
            .get("seeds")
            .context("field `seeds` is missing")?
            .as_array()
            .context("field `seeds`: expected a list of integers")?
            .iter()
            .map(|s| match s.as_integer() {
                Some(n) if n >= 0 => Ok(n as u64),
                _ => bail!("field `seeds`: expected non-negative integers, found {s}"),
            })
            .collect::<Result<_>>()?;
        if seeds.is_empty() {
            bail!("field `seeds`: the list is empty");
        }
        let observation = match table.get("observation") {
            None => "pixels".to_string(),
            Some(v) => match v.as_str() {
                Some(o @ ("pixels" | "state")) => o.to_string(),
                _ => bail!("field `observation`: expected \"pixels\" or \"state\", found {v}"),
            },
        };
        let env_steps = positive("env_steps")?.context("field `env_steps` is missing")?;
        let variants = table
            .get("variants")
            .context("field `variants` is missing (one [[variants]] table per variant)")?
            .as_array()
            .context("field `variants`: expected [[variants]] tables")?
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let t = v
                    .as_table()
                    .with_context(|| format!("variants[{i}]: expected a table"))?;
                if let Some(unknown) = t
                    .keys()
                    .find(|k| !["name", "agent", "set", "task_set"].contains(&k.as_str()))
                {
                    bail!(
                        "variants[{i}]: unknown field `{unknown}` (expected name, agent, set, \
                         task_set)"
                    );
                }
                let task_set = match t.get("task_set") {
                    None => Vec::new(),
                    Some(v) => {
                        let per_task = v.as_table().with_context(|| {
                            format!(
                                "variants[{i}]: field `task_set`: expected a table of task = \
                                 [overrides], found {v}"
                            )
                        })?;
                        per_task
                            .iter()
                            .map(|(task, _)| {
                                if !tasks.contains(task) {
                                    bail!(
                                        "variants[{i}]: field `task_set`: `{task}` is not one \
                                         of the experiment's tasks ({})",
                                        tasks.join(", ")
                                    );
                                }
                                let sets = strings(per_task, task, true).map_err(|e| {
                                    anyhow::anyhow!("variants[{i}]: task_set: {e}")
                                })?;
                                Ok((task.clone(), sets))
                            })
                            .collect::<Result<Vec<_>>>()?
                    }
                };
                let agent = match t.get("agent") {
                    None => None,
                    Some(a) => Some(
                        a.as_str()
                            .filter(|a| !a.is_empty())
                            .with_context(|| {
                                format!("variants[{i}]: field `agent`: expected a preset name, found {a}")
                            })?
                            .to_string(),
                    ),
                };
                let name = t.get("name").and_then(|n| n.as_str()).with_context(|| {
                    format!("variants[{i}]: field `name` (a string) is missing")
                })?;
                if name.is_empty()
                    || !name
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
                {
                    bail!(
                        "variants[{i}]: name `{name}` must be letters, digits, `-`, `_` or `.` \
                         (it names a directory)"
                    );
                }
                Ok(Variant {
                    name: name.to_string(),
                    agent,
                    set: strings(t, "set", false)
                        .map_err(|e| anyhow::anyhow!("variants[{i}]: {e}"))?,
                    task_set,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        if variants.is_empty() {
            bail!("field `variants`: no variant");
        }
        for (i, v) in variants.iter().enumerate() {
            if variants[..i].iter().any(|w| w.name == v.name) {
                bail!("variants[{i}]: the name `{}` is used twice", v.name);
            }
        }
        let report_at: Vec<u64> = match table.get("report_at") {
            None => vec![env_steps],
            Some(v) => v
                .as_array()
                .context("field `report_at`: expected a list of env steps")?
                .iter()
                .map(|s| match s.as_integer() {
                    Some(n) if n > 0 && n as u64 <= env_steps => Ok(n as u64),
                    _ => bail!(
                        "field `report_at`: expected env steps in 1..={env_steps} (the budget), \
                         found {s}"
                    ),
                })
                .collect::<Result<_>>()?,
        };
        let paper = match table.get("paper") {
            None => None,
            Some(v) => Some(
                v.as_str()
                    .filter(|p| !p.is_empty() && !p.contains(['/', '.']))
                    .with_context(|| {
                        format!("field `paper`: expected a table name (experiments/paper/NAME.csv), found {v}")
                    })?
                    .to_string(),
            ),
        };
        let set = strings(&table, "set", false)?;
        let task_sets = variants
            .iter()
            .flat_map(|v| v.task_set.iter().flat_map(|(_, s)| s));
        for assignment in set
            .iter()
            .chain(variants.iter().flat_map(|v| &v.set))
            .chain(task_sets)
        {
            if !assignment.contains('=') {
                bail!("override `{assignment}`: expected key=value");
            }
        }
        Ok(Self {
            name: name.to_string(),
            file: PathBuf::from(format!("{name}.toml")),
            description: table
                .get("description")
                .and_then(|d| d.as_str())
                .unwrap_or_default()
                .to_string(),
            tasks,
            seeds,
            observation,
            env_steps,
            eval_every: positive("eval_every")?,
            set,
            variants,
            report_at,
            paper,
        })
    }

    /// Each run's variant, task and seed, variant by variant, task by task, seed by seed:
    /// the order in which sweeps start runs and reports and collections list them.
    pub fn run_keys(&self) -> impl Iterator<Item = (&Variant, &str, u64)> {
        self.variants.iter().flat_map(move |variant| {
            self.tasks.iter().flat_map(move |task| {
                self.seeds
                    .iter()
                    .map(move |&seed| (variant, task.as_str(), seed))
            })
        })
    }

    /// Every run, in the order of [`Experiment::run_keys`], under `runs_root`.
    pub fn runs(&self, runs_root: &Path) -> Vec<Run> {
        let exp_dir = runs_root.join(&self.name);
        let mut runs = Vec::new();
        for (variant, task, seed) in self.run_keys() {
            let dir = run_dir(&exp_dir, &variant.name, task, seed);
            let mut args = vec![
                "--task".to_string(),
                task.to_string(),
                "--observation".to_string(),
                self.observation.clone(),
                "--seed".to_string(),
                seed.to_string(),
                "--run-dir".to_string(),
                dir.display().to_string(),
            ];
            if let Some(agent) = &variant.agent {
                args.push("--agent".to_string());
                args.push(agent.clone());
            }
            let mut set = vec![format!("total_env_steps={}", self.env_steps)];
            if let Some(every) = self.eval_every {
                set.push(format!("eval_every={every}"));
            }
            set.extend(self.set.iter().cloned());
            set.extend(variant.set.iter().cloned());
            set.extend(
                variant
                    .task_set
                    .iter()
                    .filter(|(t, _)| t == task)
                    .flat_map(|(_, s)| s.iter().cloned()),
            );
            for s in set {
                args.push("--set".to_string());
                args.push(s);
            }
            runs.push(Run {
                variant: variant.name.clone(),
                task: task.to_string(),
                seed,
                dir,
                train_args: args,
                env_steps: self.env_steps,
            });
        }
        runs
    }
}

/// The file in a run directory that holds the `simoun train` arguments a sweep started the
/// run with, one per line.
pub const SWEEP_ARGS_FILE: &str = "sweep-args.txt";

impl Run {
    /// Records the arguments the run starts with (before `simoun train` creates it).
    pub fn record_args(&self) -> Result<()> {
        std::fs::create_dir_all(&self.dir)
            .with_context(|| format!("creating {}", self.dir.display()))?;
        let path = self.dir.join(SWEEP_ARGS_FILE);
        std::fs::write(&path, self.train_args.join("\n") + "\n")
            .with_context(|| format!("writing {}", path.display()))
    }

    /// How the experiment file's arguments for this run differ from those it was started
    /// with (`None`: the same, or a run started before they were recorded): a resumed run
    /// goes on with its own config, so an edited experiment would silently not apply.
    pub fn changed_args(&self) -> Option<String> {
        let recorded = std::fs::read_to_string(self.dir.join(SWEEP_ARGS_FILE)).ok()?;
        let was: Vec<&str> = recorded.lines().collect();
        let now: Vec<&str> = self.train_args.iter().map(String::as_str).collect();
        if was == now {
            return None;
        }
        let only = |a: &[&str], b: &[&str]| -> Vec<String> {
            a.iter()
                .filter(|x| !b.contains(x) && !x.starts_with("--"))
                .map(|x| x.to_string())
                .collect()
        };
        Some(format!(
            "started with {} where the experiment file now gives {}",
            only(&was, &now).join(" "),
            only(&now, &was).join(" ")
        ))
    }
}

/// A run's directory under its experiment's directory `exp_dir` (`RUNS/EXP`), as `sweep`
/// lays it out: `VARIANT/TASK/seed-N`.
pub fn run_dir(exp_dir: &Path, variant: &str, task: &str, seed: u64) -> PathBuf {
    exp_dir
        .join(variant)
        .join(task)
        .join(format!("seed-{seed}"))
}

/// The last env step that the `eval.csv` at `path` logs an evaluation at (`None` without
/// the file or a row).
pub fn evaluated_to(path: &Path) -> Option<u64> {
    std::fs::read_to_string(path).ok().and_then(|text| {
        text.lines()
            .skip(1)
            .filter_map(|l| l.split(',').next()?.parse::<u64>().ok())
            .max()
    })
}

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// Its evaluation at the end is logged.
    Finished,
    /// It has a checkpoint but has not finished: it resumes.
    Interrupted,
    /// Nothing to resume: it starts (afresh).
    New,
}

impl RunStatus {
    /// Of `run`, from its directory.
    pub fn of(run: &Run) -> Self {
        let has_checkpoint = ["checkpoint", "checkpoint.old"]
            .iter()
            .any(|d| run.dir.join(d).join("state.bin").exists());
        if !has_checkpoint {
            return Self::New;
        }
        if evaluated_to(&run.dir.join("eval.csv")).is_some_and(|s| s >= run.env_steps) {
            Self::Finished
        } else {
            Self::Interrupted
        }
    }

    /// How `sweep plan` prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Finished => "finished",
            Self::Interrupted => "resume",
            Self::New => "start",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
description = "two variants"
tasks = ["cartpole-swingup", "walker-walk"]
seeds = [1, 2]
observation = "state"
env_steps = 2000
eval_every = 1000
set = ["agent.hidden_dim=16"]

[[variants]]
name = "sac"

[[variants]]
name = "low-lr"
set = ["agent.critic_lr=1e-4"]
"#;

    #[test]
    fn runs_cover_every_variant_task_and_seed() {
        let e = Experiment::parse("small", SMALL).unwrap();
        let runs = e.runs(Path::new("runs"));
        assert_eq!(runs.len(), 2 * 2 * 2);
        let last = runs.last().unwrap();
        assert_eq!(
            last.dir,
            Path::new("runs/small/low-lr/walker-walk/seed-2"),
            "variant / task / seed"
        );
        let joined = last.train_args.join(" ");
        assert!(
            joined.contains("--set total_env_steps=2000 --set eval_every=1000 --set agent.hidden_dim=16 --set agent.critic_lr=1e-4"),
            "budget, experiment-wide then variant overrides, in order: {joined}"
        );
        assert!(joined.contains("--observation state --seed 2"));
    }

    #[test]
    fn a_task_set_reaches_its_task_only_after_the_variant_set() {
        let text = SMALL.replace(
            "set = [\"agent.critic_lr=1e-4\"]",
            "set = [\"agent.critic_lr=1e-4\"]\ntask_set = { \"walker-walk\" = [\"action_repeat=4\"] }",
        );
        let e = Experiment::parse("small", &text).unwrap();
        for run in e.runs(Path::new("runs")) {
            let joined = run.train_args.join(" ");
            let protocol = joined.contains("--set agent.critic_lr=1e-4 --set action_repeat=4");
            assert_eq!(
                protocol,
                run.variant == "low-lr" && run.task == "walker-walk",
                "{joined}"
            );
            assert_eq!(joined.contains("action_repeat"), protocol, "{joined}");
        }
        let unknown = text.replace("\"walker-walk\" = [", "\"cheetah-run\" = [");
        let err = Experiment::parse("small", &unknown)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("task_set") && err.contains("cheetah-run"),
            "{err}"
        );
    }

    #[test]
    fn bad_fields_are_named() {
        let cases = [
            (SMALL.replace("seeds = [1, 2]", "seeds = []"), "`seeds`"),
            (
                SMALL.replace("env_steps = 2000", "env_steps = 0"),
                "`env_steps`",
            ),
            (
                SMALL.replace("observation = \"state\"", "observation = \"rgb\""),
                "`observation`",
            ),
            (
                SMALL.replace("name = \"sac\"", "name = \"a/b\""),
                "variants[0]",
            ),
            (
                SMALL.replace("name = \"sac\"", "name = \"low-lr\""),
                "used twice",
            ),
            (
                SMALL.replace("eval_every = 1000", "eval_evry = 1000"),
                "`eval_evry`",
            ),
            (
                SMALL.replace("\"agent.critic_lr=1e-4\"", "\"agent.critic_lr\""),
                "key=value",
            ),
            (
                SMALL.replace(
                    "tasks = [\"cartpole-swingup\", \"walker-walk\"]",
                    "tasks = 3",
                ),
                "`tasks`",
            ),
        ];
        for (text, expected) in cases {
            let err = Experiment::parse("small", &text).unwrap_err().to_string();
            assert!(err.contains(expected), "{expected}: {err}");
        }
    }

    #[test]
    fn the_shipped_experiments_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let e = Experiment::load(&path).unwrap();
                assert!(
                    !e.description.is_empty(),
                    "{}: a description",
                    path.display()
                );
                n += 1;
            }
        }
        assert!(n >= 2, "experiments/ holds the shipped experiments");
    }
}
