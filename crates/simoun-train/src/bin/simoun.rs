//! `simoun`: the command line behind `cargo xtask train|eval|bench`.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use signal_hook::consts::{SIGINT, SIGTERM};
use simoun_kernels::structure_attention::AttentionPath;
use simoun_nn::InteractionKind;
use simoun_train::bench::{
    AttentionBenchArgs, EnvBenchArgs, ReplayBenchArgs, StateUpdateBenchArgs, UpdateBenchArgs,
    bench_attention, bench_env, bench_replay, bench_state_update, bench_update,
};
use simoun_train::checkpoint;
use simoun_train::evaluation::evaluate_checkpoint;
use simoun_train::trainer::available_backends;
use simoun_train::{Algorithm, SprTrainer, TrainConfig, Trainer};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Simoun (ICCV 2023) on DMControl, driving and DrawerWorld: train, evaluate, benchmark.
#[derive(Parser, Debug)]
#[command(name = "simoun", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train Simoun (pixels, the default) or plain SAC (state) with the paper's settings
    /// (docs/commands.md lists every config key), or continue a run with --resume.
    Train(TrainArgs),
    /// Evaluate a run's last checkpoint (or an earlier kept one) with the mean action.
    Eval(EvalArgs),
    /// The embedding analysis of Table A7: what `|f^m_t|` and the appearance change share
    /// over replay states, at initialisation and at the last checkpoint.
    Analyze(AnalyzeArgs),
    /// Benchmarks, each measured side by side with its reference (docs/performance.md).
    Bench {
        #[command(subcommand)]
        part: BenchPart,
    },
    /// Configs: the Table A2 presets of configs/tasks/, the agents of configs/agents/, and
    /// their keys.
    Config {
        #[command(subcommand)]
        action: ConfigAction,
    },
}

#[derive(Subcommand, Debug)]
enum ConfigAction {
    /// Print the resolved config of a task (its preset with --observation and --set
    /// applied) as the TOML a run writes to its config.toml.
    Show {
        /// Task name.
        #[arg(long, default_value = "cartpole-swingup")]
        task: String,
        /// Pixels (Simoun) or state vectors (plain SAC).
        #[arg(long, value_enum)]
        observation: Option<Observation>,
        /// An agent preset merged over the task's (configs/agents/NAME.toml).
        #[arg(long, value_name = "NAME")]
        agent: Option<String>,
        /// Override a config key, `key=value`; repeatable.
        #[arg(long, value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

/// What the agent observes.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum Observation {
    /// Rendered frames through the dual-path encoder.
    Pixels,
    /// State vectors with plain SAC.
    State,
}

#[derive(Args, Debug)]
struct TrainArgs {
    /// Continue the run in this directory from its last checkpoint (no other option but
    /// --stop-at and --backend applies).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["task", "observation", "seed", "config", "agent", "run_dir", "set"])]
    resume: Option<PathBuf>,
    /// With --resume: continue from the checkpoint before the last (checkpoint.old), when
    /// the last one is damaged.
    #[arg(long, requires = "resume")]
    earlier_checkpoint: bool,
    /// Task name (cartpole-swingup, reacher-easy, cheetah-run, walker-walk, finger-spin,
    /// ball-in-cup-catch, driving, drawer-open, drawer-close).
    #[arg(long)]
    task: Option<String>,
    /// Pixels (Simoun) or state vectors (plain SAC); not with --config, whose file says.
    #[arg(long, value_enum, conflicts_with = "config")]
    observation: Option<Observation>,
    /// Seed of everything random in the run.
    #[arg(long)]
    seed: Option<u64>,
    /// A TOML config file (a run's config.toml, for example) instead of a task preset.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// An agent preset merged over the config before --set: simoun (the default),
    /// sac-pixel, curl, drq, svea, flare, deepmdp, and spr on Atari (configs/agents/NAME.toml).
    #[arg(long, value_name = "NAME")]
    agent: Option<String>,
    /// Where the run writes its logs and checkpoints [default: runs/TASK-OBS-seedN].
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    /// Override a config key, `key=value` with a TOML value; repeatable.
    #[arg(long, value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Stop (with a checkpoint) at this env step; resume later with --resume.
    #[arg(long, value_name = "ENV_STEP")]
    stop_at: Option<u64>,
    /// Compute backend: flex (default), ndarray, or a GPU backend this build has. With
    /// --resume, the run continues on it (its config.toml then names it).
    #[arg(long)]
    backend: Option<String>,
}

#[derive(Args, Debug)]
struct EvalArgs {
    /// The run directory (read only: its checkpoint's weights are evaluated, nothing in
    /// it is written, and training may go on meanwhile).
    run_dir: PathBuf,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    episodes: u64,
    /// Evaluate the checkpoint at this env step instead of the last one (a run keeps its
    /// earlier checkpoints with `keep_checkpoint_weights = true`).
    #[arg(long, value_name = "ENV_STEP")]
    checkpoint: Option<u64>,
    /// Also write the result as CSV (`env_step,mean_return,std_return,episodes` and one
    /// row) to this file, which must be outside the run directory.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct AnalyzeArgs {
    /// The run directory (read only).
    run_dir: PathBuf,
    /// States sampled from the run's replay.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(10..))]
    states: u64,
    /// Neighbours of the KSG estimator.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    k: u64,
    /// Seed of the states' sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write Fig. 7's pictures of the structure masks X^m and X^a (Eq. 5) beside
    /// their frames, trained and at initialisation, as PNGs in this folder.
    #[arg(long, value_name = "DIR")]
    masks: Option<PathBuf>,
    /// Replay states pictured with --masks.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u64).range(1..=64))]
    mask_states: u64,
    /// Instead of the embedding analysis, measure Eq. 4's map X: its rows' entropy
    /// against ln N and their largest weight against 1/N, at initialisation and trained,
    /// under the printed outer softmax and the renormalised reading, over --states states.
    #[arg(long)]
    structure_weights: bool,
    /// Instead of the embedding analysis, Fig. 5's information bias (Kowal et al.): the
    /// share of each path's units that encodes the static factor, the dynamic factor,
    /// both or neither, from pairs rendered in the run's task (docs/results.md).
    #[arg(long)]
    information_bias: bool,
    /// Pairs of each kind (dynamic, static) for --information-bias.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(2..))]
    bias_pairs: u64,
    /// Episodes of the trained agent whose states --information-bias draws pairs from.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    bias_episodes: u64,
    /// DMControl-GB's hard colour set for --information-bias's pairs (else the easy one).
    #[arg(long)]
    bias_hard_colors: bool,
}

#[derive(Subcommand, Debug)]
enum BenchPart {
    /// Pixel env steps/s, ours vs dm_control (same task, repeat, frame size, quality).
    Env {
        /// Task name (a DMControl task, driving, drawer-open or drawer-close).
        #[arg(long, default_value = "cartpole-swingup")]
        task: String,
        /// Inner steps per agent step [default: the task's].
        #[arg(long)]
        action_repeat: Option<usize>,
        /// Agent steps per measurement.
        #[arg(long, default_value_t = 200)]
        steps: usize,
        /// Repetitions (the median is printed).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
    /// Replay bytes per transition, batch sampling time, and one update for scale.
    Replay {
        /// Transitions stored.
        #[arg(long, default_value_t = 50_000)]
        transitions: usize,
        /// Batch size.
        #[arg(long, default_value_t = 128)]
        batch: usize,
        /// Repetitions.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Skip the update timed for scale.
        #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
        skip_update: bool,
    },
    /// One encoder step and one full Simoun update per CPU backend, next to PyTorch; with
    /// `--observation state`, one state-vector SAC update and one action instead.
    Update(UpdateArgs),
    /// The memory one tracked structure attention (Eq. 4-5) retains for its backward and
    /// its peak, per path (the host op or the GPU backends' fused kernels, the one-map op,
    /// burn's composition).
    Attention {
        /// Backend (flex, ndarray, or wgpu / cuda in a GPU build).
        #[arg(long, default_value = "flex")]
        backend: String,
        /// Batch size.
        #[arg(long, default_value_t = 32)]
        batch: usize,
        /// Positions per map (1225: DMControl's 35x35).
        #[arg(long, default_value_t = 1225)]
        positions: usize,
        /// Key frames.
        #[arg(long, default_value_t = 2)]
        key_frames: usize,
        /// Query/key and value channels.
        #[arg(long, default_value_t = 32)]
        channels: usize,
        /// Measure one path in this process (what the bench runs for each path).
        #[arg(long, hide = true)]
        only: Option<String>,
        /// Measure one whole Simoun update at this frame size (84: the paper's) with each
        /// attention path, instead of the attention alone.
        #[arg(long)]
        update_size: Option<usize>,
    },
}

/// The interactive modules the PyTorch reference also has.
#[derive(ValueEnum, Clone, Copy, Debug)]
enum BenchInteraction {
    /// The paper's module, Eq. 4-6, at full resolution.
    Structural,
    /// The earlier reconstruction.
    #[value(name = "gated-r1")]
    GatedR1,
}

/// `bench update --attention`: `agent.encoder.interaction_attention`'s values.
#[derive(ValueEnum, Clone, Copy, Debug)]
enum BenchAttention {
    /// The backend's own op: the host op on the CPU, the fused kernels on a GPU.
    Auto,
    /// burn's ops with our backward, which keeps one map.
    #[value(name = "one-map")]
    OneMap,
    /// burn's composition.
    Composed,
}

#[derive(Args, Debug)]
struct UpdateArgs {
    /// Pixels (the full Simoun update) or state (plain SAC on state vectors: one update and
    /// one action at batch 1).
    #[arg(long, value_enum, default_value_t = Observation::Pixels)]
    observation: Observation,
    /// With `--observation state`: the task whose state and action sizes are used.
    #[arg(long, default_value = "walker-walk")]
    task: String,
    /// With `--observation state`: hidden units of the actor's and critics' MLPs.
    #[arg(long, default_value_t = 1024)]
    hidden: usize,
    /// Batch sizes of the full update, comma-separated (state: the first).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "128,64",
        value_name = "LIST"
    )]
    batch: Vec<usize>,
    /// Batch of the plain encoder step.
    #[arg(long, default_value_t = 128)]
    encoder_batch: usize,
    /// Frame height and width.
    #[arg(long, default_value_t = 84)]
    size: usize,
    /// Timed repetitions after the warm-ups (the median is printed) [default: 3 for
    /// pixels, 20 update pairs for state].
    #[arg(long)]
    repeats: Option<usize>,
    /// Whole measurements run in turn (median over rounds, each ratio's range).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    rounds: u64,
    /// Also ndarray with burn's own conv (about 20 s per encoder step).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    slow_references: bool,
    /// Only the default backend.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    only_default: bool,
    /// Only the variants on this backend.
    #[arg(long)]
    backend: Option<String>,
    /// Where the PyTorch reference runs: cpu, or cuda next to a GPU backend.
    #[arg(long, default_value = "cpu")]
    reference_device: String,
    /// Do not run the PyTorch reference.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    skip_reference: bool,
    /// The Python that runs the PyTorch reference [default: the project's .venv/bin/python]
    /// (on a GPU machine without the venv, any Python with PyTorch).
    #[arg(long)]
    reference_python: Option<PathBuf>,
    /// The interactive module on both sides.
    #[arg(long, value_enum, default_value_t = BenchInteraction::Structural)]
    interaction: BenchInteraction,
    /// Our side's structure attention (`agent.encoder.interaction_attention`): auto (the
    /// host op or the fused GPU kernels), one-map or composed.
    #[arg(long, value_enum, default_value_t = BenchAttention::Auto)]
    attention: BenchAttention,
}

fn main() -> Result<()> {
    simoun_train::allocator::keep_freed_memory();
    match Cli::parse().command {
        Command::Train(args) => train(args),
        Command::Eval(args) => eval(args),
        Command::Analyze(args) => analyze(args),
        Command::Bench { part } => bench(part),
        Command::Config {
            action:
                ConfigAction::Show {
                    task,
                    observation,
                    agent,
                    set,
                },
        } => {
            let mut config = preset_config(&task, observation)?;
            if let Some(agent) = &agent {
                config = config.with_agent(agent)?;
            }
            let config = config.with_overrides(&set)?;
            config.validate()?;
            print!("{}", config.to_toml());
            Ok(())
        }
    }
}

/// The task's preset for pixels, or its state-vector variant.
fn preset_config(task: &str, observation: Option<Observation>) -> Result<TrainConfig> {
    Ok(match observation {
        None | Some(Observation::Pixels) => TrainConfig::for_task(task)?,
        Some(Observation::State) => TrainConfig::dmc_state(task)?,
    })
}

/// A run of either algorithm, as `simoun train` drives it.
enum Run {
    Sac(Box<Trainer>),
    Spr(Box<SprTrainer>),
}

impl Run {
    fn stop_at(&mut self, step: u64) {
        match self {
            Run::Sac(t) => t.stop_at(step),
            Run::Spr(t) => t.stop_at(step),
        }
    }

    fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        match self {
            Run::Sac(t) => t.stop_when(flag),
            Run::Spr(t) => t.stop_when(flag),
        }
    }

    fn run(&mut self) -> Result<()> {
        match self {
            Run::Sac(t) => t.run(),
            Run::Spr(t) => t.run(),
        }
    }

    fn was_interrupted(&self) -> bool {
        match self {
            Run::Sac(t) => t.was_interrupted(),
            Run::Spr(t) => t.was_interrupted(),
        }
    }

    fn env_step(&self) -> u64 {
        match self {
            Run::Sac(t) => t.env_step(),
            Run::Spr(t) => t.env_step(),
        }
    }

    fn run_dir(&self) -> &Path {
        match self {
            Run::Sac(t) => t.run_dir(),
            Run::Spr(t) => t.run_dir(),
        }
    }
}

fn train(args: TrainArgs) -> Result<()> {
    let mut trainer = if let Some(dir) = &args.resume {
        let backend = args.backend.as_deref();
        let spr = checkpoint::locate(dir).is_some_and(|d| checkpoint::is_spr(&d));
        if spr {
            Run::Spr(Box::new(SprTrainer::resume_on(
                dir,
                args.earlier_checkpoint,
                backend,
            )?))
        } else {
            Run::Sac(Box::new(Trainer::resume_on(
                dir,
                args.earlier_checkpoint,
                backend,
            )?))
        }
    } else {
        let task = args.task.as_deref().unwrap_or("cartpole-swingup");
        let mut config = match &args.config {
            Some(file) => TrainConfig::from_file(file)?,
            None => preset_config(task, args.observation)?,
        };
        if args.config.is_some() && args.task.is_some() {
            config.task = task.to_string();
        }
        if let Some(seed) = args.seed {
            config.seed = seed;
        }
        if let Some(backend) = args.backend {
            config.backend = backend;
        }
        if let Some(agent) = &args.agent {
            config = config.with_agent(agent)?;
        }
        let config = config.with_overrides(&args.set)?;
        config.validate()?;
        let kind = match (config.algorithm, config.observation) {
            (Algorithm::Spr, _) => "spr",
            (Algorithm::Sac, simoun_train::ObservationMode::Pixels) => "pixels",
            (Algorithm::Sac, simoun_train::ObservationMode::State) => "state",
        };
        let run_dir = args.run_dir.unwrap_or_else(|| {
            PathBuf::from(format!("runs/{}-{kind}-seed{}", config.task, config.seed))
        });
        match config.algorithm {
            Algorithm::Spr => Run::Spr(Box::new(SprTrainer::new(config, &run_dir)?)),
            Algorithm::Sac => Run::Sac(Box::new(Trainer::new(config, &run_dir)?)),
        }
    };
    if let Some(step) = args.stop_at {
        trainer.stop_at(step);
    }
    // SIGTERM (Slurm preemption, `kill`) and SIGINT (Ctrl-C): finish the env step, write a
    // checkpoint, exit 0. A second SIGINT exits at once (code 130), losing only what
    // came after the last checkpoint.
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [SIGTERM, SIGINT] {
        signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&stop))
            .context("installing the signal handlers")?;
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handlers")?;
    }
    trainer.stop_when(stop);
    trainer.run()?;
    if trainer.was_interrupted() {
        eprintln!(
            "stopped by a signal at env step {} with a checkpoint; continue with: simoun train --resume {}",
            trainer.env_step(),
            trainer.run_dir().display()
        );
    }
    Ok(())
}

fn analyze(args: AnalyzeArgs) -> Result<()> {
    simoun_train::thread_pool::configure(false)?;
    if let Some(dir) = &args.masks {
        let files = simoun_train::structure_masks::write_mask_figures(
            &args.run_dir,
            dir,
            args.mask_states as usize,
            args.seed,
        )?;
        println!(
            "structure masks (Fig. 7) of {}: {} pictures in {} (rows: trained, initialisation; \
             panels: frames t-2, t-1, t, |X^m|, |X^a|, each over frame t)",
            args.run_dir.display(),
            files.len(),
            dir.display()
        );
    }
    if args.structure_weights {
        return print_structure_weights(&args);
    }
    if args.information_bias {
        return print_information_bias(&args);
    }
    let (step, rows) = simoun_train::embedding_analysis::analyze_run(
        &args.run_dir,
        args.states as usize,
        args.k as usize,
        args.seed,
    )?;
    println!(
        "embedding analysis of {} (Table A7), checkpoint at env step {step}: {} replay states; \
         KSG mutual information (estimator 1, k = {}, max-norm, nats) between |f^m_t| and \
         |f^a_{{t-1}} - f^a_{{t-2}}| + |f^a_t - f^a_{{t-1}}| as vectors and unit by unit (the \
         mean over units), and their Pearson correlation over elements",
        args.run_dir.display(),
        args.states,
        args.k
    );
    println!(
        "  {:<20} {:>12} {:>14} {:>10}",
        "encoder", "MI (vectors)", "MI (per unit)", "Pearson"
    );
    for r in rows {
        println!(
            "  {:<20} {:>12.4} {:>14.4} {:>10.4}",
            r.encoder, r.mutual_information, r.unit_mutual_information, r.pearson
        );
    }
    Ok(())
}

fn print_information_bias(args: &AnalyzeArgs) -> Result<()> {
    use simoun_train::information_bias::{BiasOptions, analyze_information_bias};
    let options = BiasOptions {
        pairs: args.bias_pairs as usize,
        episodes: args.bias_episodes as usize,
        hard_colors: args.bias_hard_colors,
        threshold: simoun_analysis::JOINT_THRESHOLD,
        seed: args.seed,
    };
    let (step, rows) = analyze_information_bias(&args.run_dir, options)?;
    println!(
        "information bias (Fig. 5, Kowal et al. 2022) of {}, checkpoint at env step {step}: \
         {} dynamic pairs (a window of {} episodes of the trained agent in two {} colour \
         settings) and {} static pairs (one setting, the frames shuffled in time); layer shares of the units \
         [dynamic, static, residual] from softmax([s_dyn, s_static, 1]), and units above {} on \
         the dynamic factor only, the static only, both (joint), neither",
        args.run_dir.display(),
        options.pairs,
        options.episodes,
        if options.hard_colors { "hard" } else { "easy" },
        options.pairs,
        options.threshold
    );
    println!(
        "  {:<16} {:<12} {:>5} {:>8} {:>8} {:>8} {:>7} {:>7} | {:>7} {:>7} {:>6} {:>8}",
        "encoder",
        "features",
        "units",
        "dynamic",
        "static",
        "resid.",
        "s_dyn",
        "s_sta",
        "dynamic",
        "static",
        "joint",
        "neither"
    );
    for r in rows {
        let b = &r.bias;
        let n: usize = b.units.iter().sum();
        let pct = |u: usize| format!("{:.1}%", 100.0 * u as f64 / n as f64);
        println!(
            "  {:<16} {:<12} {:>5} {:>8} {:>8} {:>8} {:>7.3} {:>7.3} | {:>7} {:>7} {:>6} {:>8}",
            r.encoder,
            r.path,
            n,
            pct(b.units[0]),
            pct(b.units[1]),
            pct(b.units[2]),
            b.scores[0],
            b.scores[1],
            b.classes.dynamic,
            b.classes.static_only,
            b.classes.joint,
            b.classes.neither
        );
    }
    Ok(())
}

fn print_structure_weights(args: &AnalyzeArgs) -> Result<()> {
    let (step, rows) = simoun_train::structure_weights::analyze_structure_weights(
        &args.run_dir,
        args.states as usize,
        args.seed,
    )?;
    let (n, k) = rows.first().map_or((0, 0), |r| (r.positions, r.key_frames));
    println!(
        "Eq. 4's map X of {}, checkpoint at env step {step}: {} replay states, N = {n} \
         positions per row; entropy over ln N = {:.3} (1 = uniform), largest weight times N \
         (1 = uniform; the printed outer softmax keeps it below e^K = {:.2} for K = {k} key \
         frames)",
        args.run_dir.display(),
        args.states,
        (n as f64).ln(),
        (k as f64).exp()
    );
    println!(
        "  {:<16} {:<8} {:>14} {:>16} {:>14} {:>16}",
        "encoder", "outer", "entropy/lnN", "lowest state", "max weight*N", "largest*N"
    );
    for r in rows {
        println!(
            "  {:<16} {:<8} {:>14.4} {:>16.4} {:>14.3} {:>16.3}",
            r.encoder,
            format!("{:?}", r.outer).to_lowercase(),
            r.entropy_ratio,
            r.lowest_entropy_ratio,
            r.max_weight_ratio,
            r.largest_weight_ratio
        );
    }
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    simoun_train::thread_pool::configure(false)?;
    if let Some(out) = &args.out {
        let run = std::fs::canonicalize(&args.run_dir)
            .with_context(|| format!("{}", args.run_dir.display()))?;
        let parent = out
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if std::fs::canonicalize(parent).is_ok_and(|p| p.starts_with(&run)) {
            bail!(
                "--out {}: inside the run directory, which eval never writes",
                out.display()
            );
        }
    }
    let (outcome, env_step) =
        evaluate_checkpoint(&args.run_dir, args.episodes as usize, args.checkpoint)?;
    let (mean, std, n) = (outcome.mean(), outcome.std(), outcome.returns.len());
    println!(
        "eval {} at env step {env_step}: return {mean:.1} +- {std:.1} over {n} episodes (mean action); weights fingerprint {:016x}",
        args.run_dir.display(),
        outcome.weights
    );
    if let Some(out) = &args.out {
        std::fs::write(
            out,
            format!(
                "env_step,mean_return,std_return,episodes\n{env_step},{mean:.4},{std:.4},{n}\n"
            ),
        )
        .with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

fn bench(part: BenchPart) -> Result<()> {
    // The pool training runs with, so the bench times what training runs.
    simoun_train::thread_pool::configure(false)?;
    let root = repo_root()?;
    let python = root.join(".venv/bin/python");
    match part {
        BenchPart::Env {
            task,
            action_repeat,
            steps,
            repeats,
        } => bench_env(&EnvBenchArgs {
            task,
            action_repeat,
            steps,
            repeats,
            python,
            root,
        }),
        BenchPart::Replay {
            transitions,
            batch,
            repeats,
            skip_update,
        } => bench_replay(&ReplayBenchArgs {
            transitions,
            batch,
            repeats,
            skip_update,
        }),
        BenchPart::Attention {
            backend,
            batch,
            positions,
            key_frames,
            channels,
            only,
            update_size,
        } => {
            if !available_backends().contains(&backend.as_str()) {
                bail!(
                    "--backend: `{backend}` is not a backend of this build ({})",
                    available_backends().join(", ")
                );
            }
            bench_attention(&AttentionBenchArgs {
                backend,
                batch,
                positions,
                key_frames,
                channels,
                only,
                update_size,
            })
        }
        BenchPart::Update(a) => {
            if let Some(b) = &a.backend
                && !available_backends().contains(&b.as_str())
            {
                bail!(
                    "--backend: `{b}` is not a backend of this build ({})",
                    available_backends().join(", ")
                );
            }
            if a.observation == Observation::State {
                return bench_state_update(&StateUpdateBenchArgs {
                    task: a.task,
                    batch: a.batch[0],
                    hidden: a.hidden,
                    repeats: a.repeats.unwrap_or(20),
                    rounds: a.rounds as usize,
                    backend: a.backend,
                    skip_reference: a.skip_reference,
                    python,
                    root,
                });
            }
            bench_update(&UpdateBenchArgs {
                batches: a.batch,
                encoder_batch: a.encoder_batch,
                size: a.size,
                repeats: a.repeats.unwrap_or(3),
                rounds: a.rounds as usize,
                slow_references: a.slow_references,
                only_default: a.only_default,
                backend: a.backend,
                reference_device: a.reference_device,
                skip_reference: a.skip_reference,
                interaction: match a.interaction {
                    BenchInteraction::Structural => InteractionKind::Structural,
                    BenchInteraction::GatedR1 => InteractionKind::GatedR1,
                },
                attention: match a.attention {
                    BenchAttention::Auto => AttentionPath::Auto,
                    BenchAttention::OneMap => AttentionPath::OneMap,
                    BenchAttention::Composed => AttentionPath::Composed,
                },
                python: a.reference_python.unwrap_or(python),
                root,
            })
        }
    }
}

/// The checkout the binary was built in, or, where that is absent (a binary carried to
/// another machine), the current directory if it is a checkout: the bench's Python scripts
/// are read from there.
fn repo_root() -> Result<PathBuf> {
    let built_in = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .and_then(|p| p.parent())
        .context("cannot locate the repository root")?
        .to_path_buf();
    if !built_in.join("bench/python").is_dir()
        && let Ok(here) = std::env::current_dir()
        && here.join("bench/python").is_dir()
    {
        return Ok(here);
    }
    Ok(built_in)
}
