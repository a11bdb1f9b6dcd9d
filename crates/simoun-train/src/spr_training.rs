//! The SPR run (`algorithm = "spr"`, `--agent spr`): Atari-100k with SPR's own loop,
//! beside the SAC [`crate::Trainer`]. Per agent step: act on the last 4 grey frames, store
//! the step, and from `min_steps_learn` on do `updates_per_step` updates. A lost life ends
//! the sequence for learning and blanks the stack (the game goes on); evaluations play
//! whole games with raw scores. `eval.csv`, `train.csv` (with SPR's losses), atomic
//! checkpoints, SIGTERM and `--resume` behave as in a SAC run.

use crate::checkpoint::{self, CheckpointError};
use crate::config::{NonFinitePolicy, TrainConfig};
use crate::evaluation::{evaluation_seed, training_seed};
use crate::logs::{
    CsvLog, EVAL_HEADER, EVAL_LATE_MEASURES, EVAL_MEASURES, KeepRows, SPR_TRAIN_HEADER,
};
use crate::progress::Progress;
use crate::spr_checkpoint::{self, SprTrainState};
use crate::trainer::{check_run_config, device, resumed_checkpoint, switch_backend};
use anyhow::{Context, Result, bail};
use rand::SeedableRng;
use rand::rngs::StdRng;
use simoun_envs::gym::{AtariEnv, AtariRole};
use simoun_envs::{Env, Observation};
use simoun_spr::{FrameHistory, SequenceReplay, SprAgent, SprConfig, SprError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The grey frame of an Atari observation: the first channel of its RGB frame (the env
/// repeats the grey screen to three channels).
fn grey(obs: &Observation) -> Result<&[u8]> {
    let p = obs.pixels().context("the Atari env gave no frame")?;
    Ok(&p.latest()[..p.height * p.width])
}

/// The mean of each column of `rows`, as text cells.
fn column_means(rows: &[[f64; 3]]) -> [String; 3] {
    let n = rows.len() as f64;
    std::array::from_fn(|c| {
        if rows.is_empty() {
            String::new()
        } else {
            format!("{:.6}", rows.iter().map(|r| r[c]).sum::<f64>() / n)
        }
    })
}

/// An SPR run in progress.
pub struct SprTrainer {
    config: TrainConfig,
    spr: SprConfig,
    run_dir: PathBuf,
    env: AtariEnv,
    eval_env: AtariEnv,
    agent: SprAgent,
    replay: SequenceReplay,
    env_step: u64,
    episode: u64,
    next_eval: u64,
    train_log: CsvLog,
    eval_log: CsvLog,
    stop_at: Option<u64>,
    interrupt: Option<Arc<AtomicBool>>,
    progress: Option<Progress>,
}

impl SprTrainer {
    /// Starts a new SPR run of `config` in `run_dir` (which must not hold a checkpoint).
    pub fn new(config: TrainConfig, run_dir: &Path) -> Result<Self> {
        config.validate()?;
        crate::thread_pool::configure(config.deterministic)?;
        if checkpoint::locate(run_dir).is_some() {
            bail!(
                "{} already holds a run: resume it with --resume {0}, or choose another --run-dir",
                run_dir.display()
            );
        }
        std::fs::create_dir_all(run_dir)
            .with_context(|| format!("creating {}", run_dir.display()))?;
        std::fs::write(run_dir.join("config.toml"), config.to_toml())?;
        crate::code_version::record(run_dir, 0)
            .with_context(|| format!("writing {}", run_dir.join("versions.csv").display()))?;
        let (env, eval_env, agent) = Self::envs_and_agent(&config)?;
        let spr = config.spr_config();
        let s = config.atari.screen_size;
        let replay = SequenceReplay::new(
            config.replay_capacity,
            s * s,
            spr.frames,
            spr.jumps,
            spr.n_step,
            spr.gamma,
            spr.priority_alpha,
        )?;
        Ok(Self {
            train_log: CsvLog::open(&run_dir.join("train.csv"), SPR_TRAIN_HEADER, None)?,
            eval_log: CsvLog::open(&run_dir.join("eval.csv"), EVAL_HEADER, None)?,
            run_dir: run_dir.to_path_buf(),
            spr,
            config,
            env,
            eval_env,
            agent,
            replay,
            env_step: 0,
            episode: 0,
            next_eval: 0,
            stop_at: None,
            interrupt: None,
            progress: None,
        })
    }

    /// Continues the SPR run in `run_dir` from its last checkpoint (`earlier`: the one
    /// before, `checkpoint.old`), on `backend` when it names another one.
    pub fn resume_on(run_dir: &Path, earlier: bool, backend: Option<&str>) -> Result<Self> {
        let dir = resumed_checkpoint(run_dir, earlier)?;
        let state = spr_checkpoint::load_state(&dir)?;
        let mut config = state.config.clone();
        check_run_config(run_dir, &config)?;
        switch_backend(run_dir, &mut config, backend)?;
        crate::thread_pool::configure(config.deterministic)?;
        let (env, eval_env, mut agent) = Self::envs_and_agent(&config)?;
        agent.restore(&state.agent)?;
        let replay = spr_checkpoint::load_replay(&dir)?;
        crate::code_version::record(run_dir, state.env_step)
            .with_context(|| format!("writing {}", run_dir.join("versions.csv").display()))?;
        Ok(Self {
            // As in a SAC run: rows logged after the checkpoint go.
            train_log: CsvLog::open(
                &run_dir.join("train.csv"),
                SPR_TRAIN_HEADER,
                Some(KeepRows {
                    below_step: state.env_step + 1,
                    count: state.episode,
                }),
            )?,
            eval_log: CsvLog::open(
                &run_dir.join("eval.csv"),
                EVAL_HEADER,
                Some(KeepRows {
                    below_step: state.next_eval,
                    count: state.next_eval / config.eval_every,
                }),
            )?,
            run_dir: run_dir.to_path_buf(),
            spr: config.spr_config(),
            config,
            env,
            eval_env,
            agent,
            replay,
            env_step: state.env_step,
            episode: state.episode,
            next_eval: state.next_eval,
            stop_at: None,
            interrupt: None,
            progress: None,
        })
    }

    /// The training and evaluation games and a fresh agent (the same weights for a seed).
    fn envs_and_agent(config: &TrainConfig) -> Result<(AtariEnv, AtariEnv, SprAgent)> {
        let env = AtariEnv::new(&config.task, &config.atari, AtariRole::Training)?;
        let eval_env = AtariEnv::new(&config.task, &config.atari, AtariRole::Evaluation)?;
        let device = device(&config.backend)?;
        device.seed(config.seed);
        let actions = env.spec().action.dim;
        let agent = SprAgent::new(
            config.spr_config(),
            actions,
            config.atari.screen_size,
            &device,
            config.seed,
        )?;
        Ok((env, eval_env, agent))
    }

    /// Stops the run after this many env steps (a checkpoint is written there).
    pub fn stop_at(&mut self, env_step: u64) {
        self.stop_at = Some(env_step);
    }

    /// Stops the run, with a checkpoint, after the env step during which `flag` is set.
    pub fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = Some(flag);
    }

    /// Whether a stop was asked for.
    pub fn was_interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// The run directory.
    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }

    /// Env steps done.
    pub fn env_step(&self) -> u64 {
        self.env_step
    }

    /// The agent (for inspection).
    pub fn agent(&self) -> &SprAgent {
        &self.agent
    }

    /// Runs to `total_env_steps` (or the `stop_at` step): evaluations at the first game
    /// start at or after each multiple of `eval_every` and at the end, checkpoints at game
    /// ends that cross a multiple of `checkpoint_every`, at a stop and at the end.
    pub fn run(&mut self) -> Result<()> {
        let total = self.config.total_env_steps;
        let end = self.stop_at.map_or(total, |s| s.min(total));
        eprintln!(
            "train: {} (SPR) seed {} | backend {} | {} -> {} env steps | run dir {}",
            self.config.task,
            self.config.seed,
            self.config.backend,
            self.env_step,
            end,
            self.run_dir.display()
        );
        self.progress = Some(Progress::new(self.env_step, end));
        let s = self.config.atari.screen_size;
        let action_spec = self.env.spec().action.clone();
        let mut history = FrameHistory::new(self.spr.frames, s * s);
        while self.env_step < end && !self.was_interrupted() {
            if self.env_step >= self.next_eval {
                self.evaluate_and_log()?;
                self.next_eval += self.config.eval_every;
            }
            let obs = self
                .env
                .reset(Some(training_seed(self.config.seed, self.episode)))?;
            history.clear();
            history.push(grey(&obs)?);
            let (mut ret, mut len, mut skipped) = (0.0f64, 0u64, 0u64);
            let mut losses: Vec<[f64; 3]> = Vec::new();
            let started = Instant::now();
            loop {
                let action = self.agent.act(history.stack(), self.env_step, false);
                let step = self.env.step(&action_spec.one_hot(action))?;
                let done = step.terminated || step.truncated;
                // A lost life (discount 0 in a game that goes on) ends the sequence too.
                let ended = done || step.discount == 0.0;
                self.replay
                    .push(history.latest(), action, step.reward as f32, ended)?;
                self.env_step += 1;
                ret += step.reward;
                len += 1;
                let learning = self.env_step >= self.spr.min_steps_learn;
                if learning {
                    for _ in 0..self.spr.updates_per_step {
                        match self.agent.update(&mut self.replay, self.env_step) {
                            Ok(l) => {
                                losses.push([f64::from(l.rl), f64::from(l.spr), l.mean_priority])
                            }
                            Err(e @ SprError::Input { what: "update", .. })
                                if self.config.on_nonfinite == NonFinitePolicy::SkipUpdate =>
                            {
                                if skipped == 0 {
                                    self.say(&format!("  skipping updates: {e}"));
                                }
                                skipped += 1;
                            }
                            Err(e) => bail!(
                                "{e}, at env step {}. The run stops without writing a \
                                 checkpoint; the last one is in {}",
                                self.env_step,
                                self.run_dir.join("checkpoint").display()
                            ),
                        }
                    }
                }
                if ended && !done {
                    history.clear();
                }
                history.push(grey(&step.observation)?);
                if let Some(p) = self.progress.as_mut() {
                    p.step(self.env_step, self.episode, learning);
                }
                if done || self.env_step >= end || self.was_interrupted() {
                    if !done {
                        // Stopped inside a game: the resumed run starts a new one.
                        self.replay.end_last();
                    }
                    break;
                }
            }
            let seconds = started.elapsed().as_secs_f64();
            let mut row = vec![
                self.env_step.to_string(),
                self.episode.to_string(),
                format!("{ret:.4}"),
                len.to_string(),
            ];
            row.extend(column_means(&losses));
            row.push(format!("{:.3}", losses.len() as f64 / seconds));
            row.push(skipped.to_string());
            self.train_log.row(&row)?;
            self.say(&format!(
                "  game {} | env step {} | return {ret:.1}",
                self.episode, self.env_step
            ));
            if let Some(p) = self.progress.as_mut() {
                p.episode_done(ret);
            }
            self.episode += 1;
            let every = self.config.checkpoint_every;
            if self.env_step / every > (self.env_step - len) / every || self.env_step >= end {
                self.checkpoint()?;
            }
        }
        if self.was_interrupted() {
            self.checkpoint()?;
        }
        if self.env_step >= total && self.next_eval <= self.env_step {
            self.evaluate_and_log()?;
            self.next_eval += self.config.eval_every;
            self.checkpoint()?;
        }
        if let Some(p) = self.progress.take() {
            p.finish();
        }
        Ok(())
    }

    fn say(&self, line: &str) {
        match &self.progress {
            Some(p) => p.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// Writes the checkpoint now.
    pub fn checkpoint(&mut self) -> Result<()> {
        let state = SprTrainState {
            config: self.config.clone(),
            env_step: self.env_step,
            episode: self.episode,
            next_eval: self.next_eval,
            agent: self.agent.snapshot()?,
        };
        spr_checkpoint::save(&self.run_dir, &state, &self.replay)
            .map_err(|e: CheckpointError| anyhow::anyhow!(e))
            .with_context(|| {
                format!(
                    "writing the checkpoint at env step {} failed, and the run stops",
                    self.env_step
                )
            })?;
        self.say(&format!("  checkpoint at env step {}", self.env_step));
        Ok(())
    }

    /// Plays `eval_episodes` whole games with raw scores, epsilon-greedy on the mean
    /// weights, each game's draws from its own seed, and writes the `eval.csv` row.
    fn evaluate_and_log(&mut self) -> Result<()> {
        let s = self.config.atari.screen_size;
        let spec = self.eval_env.spec().action.clone();
        let mut returns = Vec::with_capacity(self.config.eval_episodes);
        for i in 0..self.config.eval_episodes {
            let seed = evaluation_seed(self.config.seed, self.env_step, i);
            let mut explore = StdRng::seed_from_u64(seed ^ 0x00e9_5110_9e3d_u64);
            let mut history = FrameHistory::new(self.spr.frames, s * s);
            history.push(grey(&self.eval_env.reset(Some(seed))?)?);
            let mut ret = 0.0f64;
            loop {
                let action = self.agent.act_evaluation(history.stack(), &mut explore);
                let step = self.eval_env.step(&spec.one_hot(action))?;
                ret += step.reward;
                if step.terminated || step.truncated {
                    break;
                }
                history.push(grey(&step.observation)?);
            }
            returns.push(ret);
        }
        let n = returns.len() as f64;
        let mean = returns.iter().sum::<f64>() / n;
        let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
        let mut row = vec![
            self.env_step.to_string(),
            format!("{mean:.4}"),
            format!("{std:.4}"),
            returns.len().to_string(),
        ];
        row.extend(EVAL_MEASURES.iter().map(|_| String::new()));
        row.push(self.config.training_setting().name().to_string());
        row.extend(EVAL_LATE_MEASURES.iter().map(|_| String::new()));
        self.eval_log.row(&row)?;
        self.say(&format!(
            "  eval at env step {}: {mean:.1} +- {std:.1} over {} games",
            self.env_step,
            returns.len()
        ));
        Ok(())
    }
}
