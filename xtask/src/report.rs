//! `cargo xtask report EXP_DIR`: an experiment's runs as a Markdown report with PNG
//! figures: tables in the paper's format (mean +- std over seeds at each reporting point,
//! the paper's published numbers beside ours), learning curves per task (the mean over
//! seeds with a shaded std per variant), and every run with its state, config hash and
//! code versions. A run short of a reporting point is shown as such, never dropped.

use crate::aggregates;
use crate::diagnostics::{self, TrainLog};
use crate::experiment::{Experiment, run_dir};
use crate::fonts;
use crate::plot::{Curve, EvalPoint, EvalRow, draw_on, modes, read_eval_rows, write_png};
use crate::run_cost::{RunCost, hours_minutes, median};
use crate::statistics::ScoreMatrix;
use anyhow::{Context, Result, bail};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of `cargo xtask report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The experiment's run directory, `RUNS/EXP` as `sweep` lays it out
    /// (`VARIANT/TASK/seed-N/`).
    exp_dir: PathBuf,
    /// The experiment (name or file) [default: the directory's name].
    #[arg(long)]
    experiment: Option<String>,
    /// Where report.md and the figures go [default: EXP_DIR].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// A TrueType font for the figures' text [default: DejaVu Sans from the system].
    #[arg(long, value_name = "FILE")]
    font: Option<PathBuf>,
}

/// The measures of a driving evaluation (Table 2's rows), as `eval.csv` columns.
const MEASURES: [(&str, &str); 5] = [
    ("mean_return", "episode reward"),
    ("distance_m", "distance, m"),
    ("crash_intensity", "crash intensity"),
    ("steer_pct", "average steer, %"),
    ("brake_pct", "average brake, %"),
];

/// The `eval.csv` column a task's table row reports: DrawerWorld's success rate (Table
/// A5's metric), the return elsewhere.
fn headline_column(task: &str) -> &'static str {
    if task.starts_with("drawer-") {
        "success_pct"
    } else {
        "mean_return"
    }
}

/// One run as the report sees it.
struct RunRecord {
    variant: String,
    task: String,
    seed: u64,
    dir: PathBuf,
    evals: Vec<EvalRow>,
    config_hash: Option<String>,
    eval_every: Option<u64>,
    versions: Vec<String>,
    reached: Option<u64>,
    cost: RunCost,
    /// `train.csv`'s diagnostics (empty without the file).
    train_log: TrainLog,
}

impl RunRecord {
    fn read(variant: &str, task: &str, seed: u64, dir: PathBuf) -> Result<Self> {
        let eval = dir.join("eval.csv");
        let evals = if eval.exists() {
            read_eval_rows(&eval)?
        } else {
            Vec::new()
        };
        let config = std::fs::read(dir.join("config.toml")).ok();
        let config_hash = config
            .as_ref()
            .map(|bytes| format!("{:016x}", fnv1a(bytes)));
        let eval_every = config
            .and_then(|bytes| String::from_utf8(bytes).ok())
            .and_then(|text| text.parse::<toml::Table>().ok())
            .and_then(|t| t.get("eval_every").and_then(|v| v.as_integer()))
            .map(|n| n as u64);
        // `env_step,code_version` rows, one per start or resume (runs of older builds
        // have none).
        let versions = std::fs::read_to_string(dir.join("versions.csv"))
            .map(|t| {
                t.lines()
                    .skip(1)
                    .filter_map(|l| l.split_once(','))
                    .map(|(step, v)| format!("{v} (from {step})"))
                    .collect()
            })
            .unwrap_or_default();
        let train = std::fs::read_to_string(dir.join("train.csv")).ok();
        let trained = train
            .as_ref()
            .and_then(|t| t.lines().skip(1).filter_map(first_number).max());
        let reached = evals.iter().map(|e| e.step).max().max(trained);
        let cost = RunCost::read(&dir, train.as_deref())?;
        let train_log = train.as_deref().map(TrainLog::parse).unwrap_or_default();
        Ok(Self {
            variant: variant.into(),
            task: task.into(),
            seed,
            dir,
            evals,
            config_hash,
            eval_every,
            versions,
            reached,
            cost,
            train_log,
        })
    }

    /// The point an evaluation at `step` stands for: the multiple of the evaluation
    /// interval at or below it (the step itself when the interval is not known).
    fn point_of(&self, step: u64) -> u64 {
        match self.eval_every {
            Some(every) if every > 0 => step / every * every,
            _ => step,
        }
    }

    /// The evaluation that stands for env step `point`: the first at or after it within
    /// one evaluation interval (a run resumed from a SIGTERM checkpoint, which cuts an
    /// episode, evaluates at shifted steps: 20936 for 20000), with its step and the value
    /// of `column`, in evaluation mode `mode`.
    fn at(&self, point: u64, column: &str, mode: &str) -> Option<(u64, f64)> {
        let window = self.eval_every.unwrap_or(1).max(1);
        self.evals
            .iter()
            .filter(|e| e.mode == mode)
            .find(|e| e.step >= point && e.step < point + window)
            .and_then(|e| e.values.get(column).map(|v| (e.step, *v)))
    }

    fn finished(&self, budget: u64) -> bool {
        self.evals.iter().any(|e| e.step >= budget)
    }

    fn state(&self, budget: u64) -> String {
        match self.reached {
            None => "not started".into(),
            Some(s) if self.finished(budget) => format!("finished ({s})"),
            Some(s) => format!("at env step {s} of {budget}"),
        }
    }
}

fn first_number(line: &str) -> Option<u64> {
    line.split(',').next()?.parse().ok()
}

/// FNV-1a, 64 bits: a short stable name for a config file's bytes.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// One row of a report table: what it shows and where its paper value is.
struct TableRow {
    /// The row's first cell.
    label: String,
    /// The task whose runs fill it.
    task: String,
    /// The eval.csv column shown.
    column: String,
    /// The evaluation mode of the rows read.
    mode: String,
    /// The row key in the paper's table (`experiments/paper/NAME.csv`).
    paper_row: String,
}

/// A published number: mean and (where given) std.
type Published = (f64, Option<f64>);

/// `experiments/paper/NAME.csv`: `point,row,method,mean,std` (`#` lines are comments).
fn read_paper(path: &Path) -> Result<BTreeMap<(u64, String, String), Published>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let mut table = BTreeMap::new();
    let rows = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1);
    for (i, line) in rows {
        let bad = || {
            format!(
                "{} line {}: expected point,row,method,mean,std",
                path.display(),
                i + 1
            )
        };
        let cells: Vec<&str> = line.split(',').collect();
        let [point, row, method, mean, std] = cells[..] else {
            bail!(bad());
        };
        let std = match std {
            "" => None,
            s => Some(s.parse().with_context(bad)?),
        };
        table.insert(
            (point.parse().with_context(bad)?, row.into(), method.into()),
            (mean.parse().with_context(bad)?, std),
        );
    }
    Ok(table)
}

/// Mean and population std (numpy's default, as CURL's and DrQ's tables).
fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

fn format_value(mean: f64, std: Option<f64>) -> String {
    let digits = if mean.abs() < 100.0 { 1 } else { 0 };
    match std {
        Some(s) => format!("{mean:.digits$} ± {s:.digits$}"),
        None => format!("{mean:.digits$}"),
    }
}

/// One cell of our results: every seed's value at `point`, or why some are missing; the
/// steps actually evaluated are named where they are not `point`.
fn our_cell(runs: &[&RunRecord], point: u64, column: &str, mode: &str) -> String {
    let found: Vec<(u64, f64)> = runs
        .iter()
        .filter_map(|r| r.at(point, column, mode))
        .collect();
    let seeds = runs.len();
    if found.is_empty() {
        let reached = runs.iter().filter_map(|r| r.reached).max();
        return match reached {
            None => "not started".into(),
            Some(s) => format!("not reached (at {s})"),
        };
    }
    let values: Vec<f64> = found.iter().map(|(_, v)| *v).collect();
    let (mean, std) = mean_std(&values);
    // One value has no spread over seeds to show.
    let mut cell = format_value(mean, (values.len() > 1).then_some(std));
    match found.len() {
        n if n == seeds && n == 1 => cell.push_str(" (1 seed)"),
        n if n == seeds => {}
        n => cell.push_str(&format!(" ({n} of {seeds} seeds)")),
    }
    let mut shifted: Vec<u64> = found
        .iter()
        .map(|(s, _)| *s)
        .filter(|s| *s != point)
        .collect();
    shifted.dedup();
    if !shifted.is_empty() {
        let steps: Vec<String> = shifted.iter().map(u64::to_string).collect();
        cell.push_str(&format!(" (evaluated at {})", steps.join(", ")));
    }
    cell
}

/// A spread of values as `median [min, max] (n runs)`, each shown by `show`; `–` for none.
fn spread(mut values: Vec<f64>, show: impl Fn(f64) -> String) -> String {
    let Some(mid) = median(&mut values) else {
        return "–".into();
    };
    // `median` sorted them.
    let (lo, hi) = (values[0], values[values.len() - 1]);
    let runs = if values.len() == 1 { "run" } else { "runs" };
    format!(
        "{} [{}, {}] ({} {runs})",
        show(mid),
        show(lo),
        show(hi),
        values.len()
    )
}

/// A training rate as the report shows it.
fn updates_per_s(rate: f64) -> String {
    format!("{rate:.2}")
}

/// The cost section: per variant, the wall time of its finished runs and the training
/// rate of every run that has one.
fn cost_section(md: &mut String, runs: &[RunRecord], variants: &[&str], budget: u64) -> Result<()> {
    writeln!(md, "## Cost\n")?;
    writeln!(
        md,
        "On the machine that ran them. Wall time: each start's first to last TensorBoard \
         event (evaluations included, the time between a stop and its resume not), summed \
         over the run's starts (a collected run's `cost.toml`), for the runs that \
         finished; a process paused (SIGSTOP) counts its pause. updates/s: each run's \
         median over its episodes with updates (`train.csv`), which whatever else the \
         machine ran lowers.\n"
    )?;
    writeln!(
        md,
        "| variant | wall time per finished run, median [min, max] | updates/s, median of the runs' medians [min, max] |"
    )?;
    writeln!(md, "|---|---|---|")?;
    for v in variants {
        let mine = || runs.iter().filter(move |r| r.variant == *v);
        let walls = mine()
            .filter(|r| r.finished(budget))
            .filter_map(|r| r.cost.wall_s)
            .collect();
        let rates = mine().filter_map(|r| r.cost.updates_per_s).collect();
        writeln!(
            md,
            "| {v} | {} | {} |",
            spread(walls, hours_minutes),
            spread(rates, updates_per_s)
        )?;
    }
    writeln!(md)?;
    Ok(())
}

/// `variant`'s seeds x tasks of headline scores at `point` in `mode`, or why it has none
/// (the aggregates need every run).
fn score_matrix<'a>(
    experiment: &Experiment,
    select: &impl Fn(&str, &str) -> Vec<&'a RunRecord>,
    variant: &str,
    point: u64,
    mode: &str,
) -> Result<ScoreMatrix, String> {
    let mut rows = vec![Vec::new(); experiment.seeds.len()];
    for task in &experiment.tasks {
        let runs = select(variant, task);
        for (row, seed) in rows.iter_mut().zip(&experiment.seeds) {
            let value = runs
                .iter()
                .find(|r| r.seed == *seed)
                .and_then(|r| r.at(point, headline_column(task), mode))
                .map(|(_, v)| v)
                .ok_or_else(|| format!("{task} seed {seed} short of {point}"))?;
            row.push(value);
        }
    }
    ScoreMatrix::from_rows(&rows).ok_or_else(|| "no runs".to_string())
}

/// The paper's method for a variant: its agent preset, or Simoun's when it has none.
fn method(experiment: &Experiment, variant: &str) -> String {
    experiment
        .variants
        .iter()
        .find(|v| v.name == variant)
        .and_then(|v| v.agent.clone())
        .unwrap_or_else(|| "simoun".into())
}

/// A variant's mean curve over its seeds, with the std as its band. Each evaluation counts
/// at the point it stands for, as in the tables (a resumed run's 50744 at 50000), so that
/// seeds evaluated at shifted steps average together.
fn curve(runs: &[&RunRecord], variant: &str, mode: &str, color: usize) -> Curve {
    let mut by_step: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for run in runs {
        for e in run.evals.iter().filter(|e| e.mode == mode) {
            if let Some(v) = e.values.get("mean_return") {
                by_step.entry(run.point_of(e.step)).or_default().push(*v);
            }
        }
    }
    let seeds = runs.len();
    let points = by_step
        .into_iter()
        .map(|(step, values)| {
            let (mean, std) = mean_std(&values);
            EvalPoint { step, mean, std }
        })
        .collect();
    let with = runs.iter().filter(|r| !r.evals.is_empty()).count();
    let name = if with == seeds {
        format!(
            "{variant} ({seeds} seed{})",
            if seeds == 1 { "" } else { "s" }
        )
    } else {
        format!("{variant} ({with} of {seeds} seeds)")
    };
    Curve {
        name: Some(name),
        points,
        color: Some(color),
    }
}

/// Each run's own curve at the steps it evaluated, in its variant's colour, the variant
/// named once in the legend.
fn run_curves(runs: &[&RunRecord], variant: &str, mode: &str, color: usize) -> Vec<Curve> {
    let mut named = false;
    runs.iter()
        .filter_map(|run| {
            let points: Vec<EvalPoint> = run
                .evals
                .iter()
                .filter(|e| e.mode == mode)
                .filter_map(|e| {
                    e.values.get("mean_return").map(|&mean| EvalPoint {
                        step: e.step,
                        mean,
                        std: 0.0,
                    })
                })
                .collect();
            if points.is_empty() {
                return None;
            }
            let name = (!named).then(|| format!("{variant} (a line per seed)"));
            named = true;
            Some(Curve {
                name,
                points,
                color: Some(color),
            })
        })
        .collect()
}

/// Draws `curves` into a PNG at `path`.
fn draw_png(curves: &[Curve], title: &str, x_max: u64, path: &Path) -> Result<()> {
    write_png(path, (900, 540), |root| {
        draw_on(root, curves, title, Some(x_max))
    })
}

/// Runs `cargo xtask report`.
pub fn run(root: &Path, args: &ReportArgs) -> Result<()> {
    let experiment = Experiment::of_runs(root, &args.exp_dir, args.experiment.as_deref())?;
    let out = args.out.clone().unwrap_or_else(|| args.exp_dir.clone());
    std::fs::create_dir_all(&out).with_context(|| format!("{}", out.display()))?;
    fonts::register(args.font.as_deref())?;
    let mut runs = Vec::new();
    for (v, task, seed) in experiment.run_keys() {
        let dir = run_dir(&args.exp_dir, &v.name, task, seed);
        runs.push(RunRecord::read(&v.name, task, seed, dir)?);
    }
    let paper = match &experiment.paper {
        Some(p) => Some(read_paper(
            &root.join("experiments/paper").join(format!("{p}.csv")),
        )?),
        None => None,
    };
    let select = |variant: &str, task: &str| -> Vec<&RunRecord> {
        runs.iter()
            .filter(|r| r.variant == variant && r.task == task)
            .collect()
    };
    let variants: Vec<&str> = experiment
        .variants
        .iter()
        .map(|v| v.name.as_str())
        .collect();
    // Evaluation modes (DMControl-GB settings) of the runs, the training setting first;
    // with more than one, each task has a row per mode.
    let mut eval_modes = modes(runs.iter().flat_map(|r| &r.evals));
    if eval_modes.is_empty() {
        eval_modes.push("train".into());
    }
    let multi_mode = eval_modes.len() > 1;

    let mut md = String::new();
    writeln!(md, "# Report: {}\n", experiment.name)?;
    if !experiment.description.is_empty() {
        writeln!(md, "{}\n", experiment.description)?;
    }
    writeln!(
        md,
        "Made by `cargo xtask report {}` from `{}`: {} variants x {} tasks x {} seeds, {} env \
         steps each. Cells are the mean ± std (population) over seeds of each run's \
         evaluation return (mean action) at that env step; a run short of it says where it \
         stands.\n",
        args.exp_dir.display(),
        experiment
            .file
            .strip_prefix(root)
            .unwrap_or(&experiment.file)
            .display(),
        variants.len(),
        experiment.tasks.len(),
        experiment.seeds.len(),
        experiment.env_steps
    )?;
    // Table 2's shape: measure rows for one task, when the paper's rows are measures.
    let measure_rows = paper.as_ref().is_some_and(|p| {
        p.keys()
            .all(|(_, row, _)| MEASURES.iter().any(|(m, _)| m == row))
    });
    let rows: Vec<TableRow> = if measure_rows {
        let task = &experiment.tasks[0];
        MEASURES
            .iter()
            .map(|(column, label)| TableRow {
                label: label.to_string(),
                task: task.clone(),
                column: column.to_string(),
                mode: eval_modes[0].clone(),
                paper_row: column.to_string(),
            })
            .collect()
    } else {
        experiment
            .tasks
            .iter()
            .flat_map(|t| {
                eval_modes.iter().map(move |m| {
                    let (label, paper_row) = if multi_mode {
                        (format!("{t} ({m})"), format!("{t} {m}"))
                    } else {
                        (t.clone(), t.clone())
                    };
                    TableRow {
                        label,
                        task: t.clone(),
                        column: headline_column(t).into(),
                        mode: m.clone(),
                        paper_row,
                    }
                })
            })
            .collect()
    };
    for &point in &experiment.report_at {
        writeln!(md, "## At {point} env steps\n")?;
        let mut header = String::from("|  |");
        let mut rule = String::from("|---|");
        for v in &variants {
            header.push_str(&format!(" {v} |"));
            rule.push_str("---|");
            if paper.is_some() {
                header.push_str(&format!(" paper ({}) |", method(&experiment, v)));
                rule.push_str("---|");
            }
        }
        writeln!(md, "{header}\n{rule}")?;
        for row in &rows {
            let mut line = format!("| {} |", row.label);
            for v in &variants {
                line.push_str(&format!(
                    " {} |",
                    our_cell(&select(v, &row.task), point, &row.column, &row.mode)
                ));
                if let Some(p) = &paper {
                    let cell = p
                        .get(&(point, row.paper_row.clone(), method(&experiment, v)))
                        .map(|(m, s)| format_value(*m, *s))
                        .unwrap_or_else(|| "–".into());
                    line.push_str(&format!(" {cell} |"));
                }
            }
            writeln!(md, "{line}")?;
        }
        writeln!(md)?;
        if !measure_rows {
            let scores = variants
                .iter()
                .map(|v| {
                    let matrix = score_matrix(&experiment, &select, v, point, &eval_modes[0]);
                    (v.to_string(), matrix)
                })
                .collect();
            let png = format!("profile-{point}.png");
            aggregates::section(&mut md, point, &scores, &out, &png)?;
        }
    }
    if let Some(p) = &experiment.paper {
        writeln!(
            md,
            "Paper columns: `experiments/paper/{p}.csv` (its header says where the numbers \
             come from); – where the paper has no such entry.\n"
        )?;
    }
    cost_section(&mut md, &runs, &variants, experiment.env_steps)?;
    let logs: Vec<(&str, &TrainLog)> = runs
        .iter()
        .map(|r| (r.variant.as_str(), &r.train_log))
        .collect();
    let window = experiment.eval_every.unwrap_or(experiment.env_steps);
    diagnostics::section(&mut md, &logs, &variants, &experiment.report_at, window)?;
    writeln!(md, "## Learning curves\n")?;
    for task in &experiment.tasks {
        for mode in &eval_modes {
            let (name, title) = if multi_mode {
                (format!("{task}-{mode}"), format!("{task}, {mode}"))
            } else {
                (task.clone(), task.clone())
            };
            let curves: Vec<Curve> = variants
                .iter()
                .enumerate()
                .map(|(i, v)| curve(&select(v, task), v, mode, i))
                .filter(|c| !c.points.is_empty())
                .collect();
            if curves.is_empty() {
                writeln!(md, "{title}: no evaluation yet.\n")?;
                continue;
            }
            let png = format!("{name}.png");
            draw_png(
                &curves,
                &format!("{}: {title} (mean ± std over seeds)", experiment.name),
                experiment.env_steps,
                &out.join(&png),
            )?;
            let each: Vec<Curve> = variants
                .iter()
                .enumerate()
                .flat_map(|(i, v)| run_curves(&select(v, task), v, mode, i))
                .collect();
            let runs_png = format!("{name}-runs.png");
            draw_png(
                &each,
                &format!("{}: {title} (each run)", experiment.name),
                experiment.env_steps,
                &out.join(&runs_png),
            )?;
            writeln!(
                md,
                "![{title}]({png})\n\n![{title}, each run]({runs_png})\n"
            )?;
        }
    }
    writeln!(md, "## Runs\n")?;
    writeln!(
        md,
        "| variant | task | seed | state | wall time | updates/s | config hash | code versions | directory |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
    for r in &runs {
        let versions = if r.versions.is_empty() {
            "not recorded".to_string()
        } else {
            r.versions.join("; ")
        };
        writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | `{}` |",
            r.variant,
            r.task,
            r.seed,
            r.state(experiment.env_steps),
            r.cost.wall_s.map(hours_minutes).as_deref().unwrap_or("–"),
            r.cost
                .updates_per_s
                .map(updates_per_s)
                .as_deref()
                .unwrap_or("–"),
            r.config_hash.as_deref().unwrap_or("–"),
            versions,
            r.dir.display()
        )?;
    }
    let path = out.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("{}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_cost::event_record;

    fn write(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }

    #[test]
    fn drawer_rows_report_the_success_rate() {
        assert_eq!(headline_column("drawer-open"), "success_pct");
        assert_eq!(headline_column("drawer-close"), "success_pct");
        assert_eq!(headline_column("atari-breakout"), "mean_return");
        assert_eq!(headline_column("cartpole-swingup"), "mean_return");
    }

    /// Two seeds of a variant give mean ± population std; a variant with one of its two
    /// seeds short of the point says so; one never started says so; the paper's number
    /// stands beside its method; the figure is a PNG; every run is listed.
    #[test]
    fn report_tabulates_seeds_and_shows_missing_runs() {
        let root = std::env::temp_dir().join(format!("simoun-report-{}", std::process::id()));
        let runs = root.join("runs/demo");
        write(
            &root.join("experiments/demo.toml"),
            "tasks = [\"cartpole-swingup\"]\nseeds = [1, 2]\nenv_steps = 2000\n\
             report_at = [1000, 2000]\npaper = \"demo\"\n\
             [[variants]]\nname = \"simoun\"\n\
             [[variants]]\nname = \"drq\"\nagent = \"drq\"\n\
             [[variants]]\nname = \"curl\"\nagent = \"curl\"\n",
        );
        write(
            &root.join("experiments/paper/demo.csv"),
            "# made up\npoint,row,method,mean,std\n2000,cartpole-swingup,simoun,851,14\n",
        );
        let eval = |rows: &[(u64, f64)]| {
            let mut t = String::from("env_step,mean_return,std_return,episodes\n");
            for (s, r) in rows {
                t.push_str(&format!("{s},{r},1.0,10\n"));
            }
            t
        };
        let run = |v: &str, seed: u64| {
            runs.join(v)
                .join("cartpole-swingup")
                .join(format!("seed-{seed}"))
        };
        write(
            &run("simoun", 1).join("eval.csv"),
            &eval(&[(0, 10.0), (1000, 100.0), (2000, 300.0)]),
        );
        write(
            &run("simoun", 2).join("eval.csv"),
            &eval(&[(0, 20.0), (1000, 200.0), (2000, 500.0)]),
        );
        write(&run("simoun", 1).join("config.toml"), "seed = 1\n");
        write(
            &run("simoun", 1).join("versions.csv"),
            "env_step,code_version\n0,abc\n1000,def\n",
        );
        write(
            &run("drq", 1).join("eval.csv"),
            &eval(&[(0, 5.0), (1000, 50.0), (2000, 70.0)]),
        );
        write(
            &run("drq", 2).join("eval.csv"),
            &eval(&[(0, 7.0), (1000, 60.0)]),
        );
        // curl seed 2 resumed from a SIGTERM checkpoint: its evaluation 936 steps late.
        write(
            &run("curl", 2).join("eval.csv"),
            &eval(&[(0, 1.0), (1936, 40.0)]),
        );
        write(&run("curl", 2).join("config.toml"), "eval_every = 1000\n");
        // Costs: simoun's two finished seeds ran 1 h and 3 h (seed 2 over two starts),
        // drq seed 2 (unfinished) has a rate but its wall time is not a finished run's.
        let events = |dir: PathBuf, name: &str, times: &[f64]| {
            let bytes: Vec<u8> = times.iter().flat_map(|&t| event_record(t, 0)).collect();
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join(format!("events.out.tfevents.{name}")), bytes).unwrap();
        };
        events(run("simoun", 1), "1.h.1", &[0.0, 1800.0, 3600.0]);
        events(run("simoun", 2), "1.h.1", &[0.0, 3600.0]);
        events(run("simoun", 2), "9.h.2", &[90_000.0, 97_200.0]);
        events(run("drq", 2), "1.h.1", &[0.0, 60.0]);
        let train = |rates: &str| format!("env_step,episode,updates_per_s\n{rates}");
        write(
            &run("simoun", 1).join("train.csv"),
            &train("1000,0,0.000\n2000,1,0.500\n"),
        );
        write(
            &run("simoun", 2).join("train.csv"),
            &train("1000,0,0.700\n2000,1,0.900\n"),
        );
        write(&run("drq", 2).join("train.csv"), &train("1000,0,3.000\n"));
        let args = ReportArgs {
            exp_dir: runs.clone(),
            experiment: None,
            out: Some(root.join("out")),
            font: None,
        };
        run_report(&root, &args);
        let md = std::fs::read_to_string(root.join("out/report.md")).unwrap();
        // simoun at 2000: 400 ± 100 over two seeds, paper 851 ± 14 beside it.
        // At 1000, curl's seed 2 stands in with its evaluation at 1936, named; at 2000 it
        // has none within the interval.
        let row_1000 = "| cartpole-swingup | 150 ± 50 | – | 55.0 ± 5.0 | – \
                        | 40.0 (1 of 2 seeds) (evaluated at 1936) | – |";
        assert!(md.contains(row_1000), "{md}");
        let row_2000 = "| cartpole-swingup | 400 ± 100 | 851 ± 14 | 70.0 (1 of 2 seeds) \
                        | – | not reached (at 1936) | – |";
        assert!(md.contains(row_2000), "{md}");
        assert!(
            md.contains("| curl | cartpole-swingup | 2 | at env step 1936 of 2000 |"),
            "{md}"
        );
        assert!(md.contains("abc (from 0); def (from 1000)"), "{md}");
        assert!(
            md.contains("| simoun | 2 h 00 min [1 h 00 min, 3 h 00 min] (2 runs) | 0.65 [0.50, 0.80] (2 runs) |"),
            "{md}"
        );
        assert!(
            md.contains("| drq | – | 3.00 [3.00, 3.00] (1 run) |"),
            "{md}"
        );
        assert!(md.contains("| curl | – | – |"), "{md}");
        assert!(
            md.contains("| simoun | cartpole-swingup | 2 | finished (2000) | 3 h 00 min | 0.80 |"),
            "{md}"
        );
        assert!(
            md.contains("| drq | cartpole-swingup | 2 | at env step 1000 of 2000 |"),
            "{md}"
        );
        assert!(
            md.contains("| curl | cartpole-swingup | 1 | not started |"),
            "{md}"
        );
        assert!(md.contains(&format!("{:016x}", fnv1a(b"seed = 1\n"))));
        for figure in ["cartpole-swingup.png", "cartpole-swingup-runs.png"] {
            let png = std::fs::read(root.join("out").join(figure)).unwrap();
            assert_eq!(&png[1..4], b"PNG", "{figure}");
            assert!(md.contains(&format!("]({figure})")), "{md}");
        }
        // The aggregates: at 1000 simoun and drq have every run; simoun's two seeds both
        // beat drq's, so P(simoun > drq) is 1 in every resample; curl is named short.
        assert!(md.contains("### Aggregates at 1000 env steps"), "{md}");
        assert!(md.contains("| simoun | 2 x 1 | 150.0 ["), "{md}");
        assert!(
            md.contains("| simoun | drq | 1.000 [1.000, 1.000] |"),
            "{md}"
        );
        assert!(
            md.contains("| curl | cartpole-swingup seed 1 short of 1000 | – | – |"),
            "{md}"
        );
        let profile = std::fs::read(root.join("out/profile-1000.png")).unwrap();
        assert_eq!(&profile[1..4], b"PNG");
        assert!(
            !root.join("out/profile-2000.png").exists(),
            "one variant has no pair"
        );
        std::fs::remove_dir_all(&root).ok();
    }

    fn run_report(root: &Path, args: &ReportArgs) {
        run(root, args).unwrap();
    }

    fn record(seed: u64, steps: &[(u64, f64)]) -> RunRecord {
        RunRecord {
            variant: "simoun".into(),
            task: "cartpole-swingup".into(),
            seed,
            dir: PathBuf::new(),
            evals: steps
                .iter()
                .map(|&(step, r)| EvalRow {
                    step,
                    mode: "train".into(),
                    values: [("mean_return".to_string(), r)].into(),
                })
                .collect(),
            config_hash: None,
            eval_every: Some(1000),
            versions: Vec::new(),
            reached: steps.last().map(|s| s.0),
            cost: RunCost::default(),
            train_log: TrainLog::default(),
        }
    }

    /// A seed evaluated at a shifted step (1936 after a resume) averages with the others at
    /// the point it stands for (1000), so the mean curve has one point per interval; the
    /// runs' own curves keep their steps, their variant named once.
    #[test]
    fn shifted_evaluations_average_at_their_point() {
        let a = record(1, &[(0, 10.0), (1000, 100.0), (2000, 300.0)]);
        let b = record(2, &[(0, 20.0), (1936, 200.0), (2000, 500.0)]);
        let mean = curve(&[&a, &b], "simoun", "train", 3);
        let steps: Vec<u64> = mean.points.iter().map(|p| p.step).collect();
        assert_eq!(steps, [0, 1000, 2000]);
        assert_eq!((mean.points[1].mean, mean.points[1].std), (150.0, 50.0));
        assert_eq!(mean.name.as_deref(), Some("simoun (2 seeds)"));
        assert_eq!(mean.color, Some(3));
        let each = run_curves(&[&a, &b], "simoun", "train", 3);
        assert_eq!(each.len(), 2);
        assert_eq!(each[1].points[1].step, 1936);
        assert_eq!(each[0].name.as_deref(), Some("simoun (a line per seed)"));
        assert_eq!(each[1].name, None);
        assert!(each.iter().all(|c| c.color == Some(3)));
    }

    #[test]
    fn population_std_as_numpy() {
        assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 1.0));
    }
}
