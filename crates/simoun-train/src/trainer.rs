//! The training loop: act, store, update (Eq. 2), evaluate, log, checkpoint.

use crate::checkpoint::{self, CHECKPOINT_VERSION, TrainState};
use crate::config::{NonFinitePolicy, ObservationMode, TrainConfig};
use crate::episode_means::EpisodeMeans;
use crate::eval_setting::EvalSetting;
use crate::evaluation::{evaluation_seed, obs_tensor, run_episodes, training_seed};
use crate::logs::{
    CsvLog, EVAL_HEADER, EVAL_LATE_MEASURES, EVAL_MEASURES, KeepRows, TRAIN_DIAGNOSTIC_TAGS,
    TRAIN_HEADER, TRAIN_STAT_TAGS, cell,
};
use crate::progress::Progress;
use crate::rng::{SPLITMIX_STEP, TrainRng, splitmix64_mix};
use crate::tensorboard::EventLog;
use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use simoun_envs::dmc::{DmcConfig, DmcEnv, DmcObservation};
use simoun_envs::gym::{AtariEnv, AtariRole, DrawerConfig, DrawerEnv, DrivingEnv};
use simoun_envs::video::{default_standin_dir, ensure_standin_set};
use simoun_envs::wrappers::{
    ActionRepeat, FrameStack, OpticalFlowPlanes, VideoBackground, Weather, clip_paths,
};
use simoun_envs::{DistractionMode, Env, Observation, Step};
use simoun_nn::MotionInput;
use simoun_replay::{Batch, ReplayBuffer, ReplayConfig};
use simoun_sac::{Agent, BatchTensors};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The device generator's seed for training episode `episode` (SplitMix64 of both).
fn device_seed(run_seed: u64, episode: u64) -> u64 {
    splitmix64_mix(run_seed ^ episode.wrapping_mul(SPLITMIX_STEP))
}

/// The replay of either observation kind.
enum Replay {
    Pixels(ReplayBuffer<u8>),
    State(ReplayBuffer<f32>),
}

/// The compute device of a backend name, with autodiff.
pub fn device(backend: &str) -> Result<Device> {
    Ok(match backend {
        "flex" => Device::flex(),
        // Deprecated upstream in favour of flex, kept because users depend on it working.
        #[allow(deprecated)]
        "ndarray" => Device::ndarray(),
        #[cfg(feature = "wgpu")]
        "wgpu" => Device::wgpu(burn::tensor::DeviceKind::DefaultDevice),
        #[cfg(feature = "cuda")]
        "cuda" => Device::cuda(0),
        other => bail!(
            "unknown backend `{other}` (this build has: {}; GPU backends need `--features wgpu` or `--features cuda`, see docs/performance.md)",
            available_backends().join(", ")
        ),
    }
    .autodiff())
}

/// The backends this build can run, the default (fastest CPU one, no download) first.
pub fn available_backends() -> Vec<&'static str> {
    let mut v = vec!["flex", "ndarray"];
    if cfg!(feature = "wgpu") {
        v.push("wgpu");
    }
    if cfg!(feature = "cuda") {
        v.push("cuda");
    }
    v
}

/// The environment a config describes: the task, action repeat and, for pixels, a stack
/// of `k` frames, in its training setting (`distraction.mode`, or `drawer.texture`).
pub fn make_env(config: &TrainConfig) -> Result<Box<dyn Env>> {
    build_env(config, config.training_setting(), AtariRole::Training)
}

/// The evaluation environment of `config` in `setting`: a DMControl-GB mode of a DMControl
/// task, or a table texture of a DrawerWorld task (Atari's: whole games, raw scores).
pub fn make_env_in(config: &TrainConfig, setting: impl Into<EvalSetting>) -> Result<Box<dyn Env>> {
    build_env(config, setting.into(), AtariRole::Evaluation)
}

fn build_env(config: &TrainConfig, setting: EvalSetting, role: AtariRole) -> Result<Box<dyn Env>> {
    let mode = match setting {
        EvalSetting::Distraction(mode) => mode,
        EvalSetting::Texture(_) => DistractionMode::Train,
    };
    let base: Box<dyn Env> = if config.is_driving() {
        Box::new(DrivingEnv::new(config.driving.clone())?)
    } else if config.is_atari() {
        Box::new(AtariEnv::new(&config.task, &config.atari, role)?)
    } else if config.is_drawer() {
        let drawer = match setting {
            // The training texture keeps a user's image; another texture replaces it.
            EvalSetting::Texture(t) if t != config.drawer.texture => DrawerConfig {
                texture: t,
                texture_image: None,
                ..config.drawer.clone()
            },
            _ => config.drawer.clone(),
        };
        Box::new(DrawerEnv::new(&config.task, &drawer)?)
    } else {
        let mut dmc = DmcConfig::pixels(&config.task);
        dmc.render_size = config.render_size;
        dmc.frame_size = config.frame_size;
        dmc.quality = config.render_quality;
        dmc.colors = mode.scene_colors(config.seed);
        if config.observation == ObservationMode::State {
            dmc.observation = DmcObservation::State;
        }
        Box::new(DmcEnv::new(&dmc)?)
    };
    let base: Box<dyn Env> = if config.variable_weather {
        Box::new(Weather::new(base, config.weather.clone())?)
    } else {
        base
    };
    let env = ActionRepeat::new(base, config.action_repeat)?;
    // Outside the action repeat: the clip advances one frame per agent step.
    let env: Box<dyn Env> = match mode.clips() {
        Some((folder, count)) => {
            let clips = clip_paths(&videos_root(config)?.join(folder), count)?;
            Box::new(VideoBackground::new(env, clips, config.seed)?)
        }
        None => Box::new(env),
    };
    Ok(match (&config.observation, &config.agent.encoder) {
        (ObservationMode::Pixels, Some(e)) if e.motion_input == MotionInput::OpticalFlow => {
            // Below the stack: each frame's flow is computed once, when the frame is made.
            let flow = OpticalFlowPlanes::new(env, config.optical_flow)?;
            Box::new(FrameStack::new(flow, e.frames)?)
        }
        (ObservationMode::Pixels, Some(e)) => Box::new(FrameStack::new(env, e.frames)?),
        _ => env,
    })
}

/// The folder of the video modes' clips: `distraction.videos`, or the stand-in set
/// (written on first use).
fn videos_root(config: &TrainConfig) -> Result<PathBuf> {
    if let Some(dir) = &config.distraction.videos {
        return Ok(dir.clone());
    }
    let dir = default_standin_dir().context(
        "distraction.videos is unset and this build has no workspace for the stand-in set: \
         set it to DMControl-GB's data folder",
    )?;
    if ensure_standin_set(&dir)? {
        eprintln!(
            "wrote the stand-in background clips to {} (made from scikit-image's photographs, \
             not DMControl-GB's videos: set distraction.videos to use those)",
            dir.display()
        );
    }
    Ok(dir)
}

/// The evaluation envs of `config`, one per evaluation setting.
fn eval_envs(config: &TrainConfig) -> Result<Vec<(EvalSetting, Box<dyn Env>)>> {
    config
        .evaluation_settings()
        .into_iter()
        .map(|setting| Ok((setting, make_env_in(config, setting)?)))
        .collect()
}

/// Device tensors of a sampled pixel batch of frames stored at `height x width` (larger
/// than the encoder's input for crops), augmented views included.
pub fn pixel_tensors(
    agent: &mut Agent,
    batch: &Batch<u8>,
    height: usize,
    width: usize,
) -> BatchTensors {
    agent.pixel_batch(batch, [height, width])
}

/// The state size (0 for pixels) and the action size of `env`.
pub(crate) fn dims(env: &dyn Env) -> (usize, usize) {
    let spec = env.spec();
    let state = match spec.observation {
        simoun_envs::ObservationKind::State { dim } => dim,
        simoun_envs::ObservationKind::Pixels { .. } => 0,
    };
    (state, spec.action.dim)
}

/// A training run in progress.
pub struct Trainer {
    config: TrainConfig,
    run_dir: PathBuf,
    env: Box<dyn Env>,
    /// One env per evaluation setting, in `eval.csv`'s order.
    eval_envs: Vec<(EvalSetting, Box<dyn Env>)>,
    agent: Agent,
    replay: Replay,
    rng: TrainRng,
    env_step: u64,
    episode: u64,
    next_eval: u64,
    train_log: CsvLog,
    eval_log: CsvLog,
    /// TensorBoard's copy of both logs.
    events: EventLog,
    /// Stop after this env step (for tests and split runs); `None` runs to the end.
    stop_at: Option<u64>,
    /// Set (by a signal handler) to stop at the next env step with a checkpoint.
    interrupt: Option<Arc<AtomicBool>>,
    /// The progress display of the current `run` (`None` outside it: plain lines).
    progress: Option<Progress>,
}

/// On resume: the run directory's `config.toml` must still be the checkpoint's config
/// (a run's config cannot change midway; an edit would otherwise be silently ignored). A
/// deleted one is written again from the checkpoint.
pub(crate) fn check_run_config(run_dir: &Path, config: &TrainConfig) -> Result<()> {
    let path = run_dir.join("config.toml");
    if !path.exists() {
        std::fs::write(&path, config.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
        return Ok(());
    }
    let again = "the checkpoint holds the run's config: delete the file to have it written \
                 again from the checkpoint, or start a new run (--run-dir) for another config";
    let found = TrainConfig::from_file(&path).map_err(|e| anyhow::anyhow!("{e}; {again}"))?;
    if &found != config {
        let expected = config.to_toml();
        let written = found.to_toml();
        let line = written
            .lines()
            .zip(expected.lines())
            .find(|(a, b)| a != b)
            .map(|(a, b)| format!("`{a}` where the checkpoint has `{b}`"))
            .unwrap_or_else(|| "a table differs".into());
        bail!(
            "{}: not the config of the run's checkpoint: {line}; {again}",
            path.display()
        );
    }
    Ok(())
}

/// The checkpoint directory a resume of `run_dir` reads: the last one, or with `earlier`
/// the one before it (`checkpoint.old`).
pub(crate) fn resumed_checkpoint(run_dir: &Path, earlier: bool) -> Result<PathBuf> {
    if earlier {
        checkpoint::earlier(run_dir).with_context(|| {
            format!(
                "{} holds no earlier checkpoint (checkpoint.old beside checkpoint/)",
                run_dir.display()
            )
        })
    } else {
        checkpoint::locate(run_dir)
            .with_context(|| format!("{} holds no checkpoint to resume", run_dir.display()))
    }
}

/// On resume with `--backend`: `config` takes `backend` when it names another one, is
/// checked again, and the run's config.toml is written with it.
pub(crate) fn switch_backend(
    run_dir: &Path,
    config: &mut TrainConfig,
    backend: Option<&str>,
) -> Result<()> {
    if let Some(backend) = backend.filter(|b| *b != config.backend) {
        eprintln!(
            "resume: backend {} (the checkpoint was written on {})",
            backend, config.backend
        );
        config.backend = backend.to_string();
        config.validate()?;
        let path = run_dir.join("config.toml");
        std::fs::write(&path, config.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

impl Trainer {
    /// Starts a new run in `run_dir` (which must not hold a checkpoint).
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
        // Event files of an earlier attempt that died before its first checkpoint.
        for entry in std::fs::read_dir(run_dir)?.flatten() {
            if entry
                .file_name()
                .to_string_lossy()
                .starts_with("events.out.tfevents.")
            {
                std::fs::remove_file(entry.path())?;
            }
        }
        std::fs::write(run_dir.join("config.toml"), config.to_toml())?;
        crate::code_version::record(run_dir, 0)
            .with_context(|| format!("writing {}", run_dir.join("versions.csv").display()))?;
        let (env, agent, _) = Self::env_and_agent(&config)?;
        let replay = Self::make_replay(&config, env.as_ref())?;
        Ok(Self {
            eval_envs: eval_envs(&config)?,
            env,
            agent,
            replay,
            rng: TrainRng::new(config.seed),
            env_step: 0,
            episode: 0,
            next_eval: 0,
            train_log: CsvLog::open(&run_dir.join("train.csv"), TRAIN_HEADER, None)?,
            events: EventLog::create(run_dir, None)?,
            eval_log: CsvLog::open(&run_dir.join("eval.csv"), EVAL_HEADER, None)?,
            run_dir: run_dir.to_path_buf(),
            config,
            stop_at: None,
            interrupt: None,
            progress: None,
        })
    }

    /// Continues the run in `run_dir` from its last checkpoint: weights, optimizer
    /// moments, replay, counters and the trainer's generator are the checkpoint's; log
    /// rows written after it are dropped.
    pub fn resume(run_dir: &Path) -> Result<Self> {
        Self::resume_from(run_dir, false)
    }

    /// [`Self::resume`] from the last checkpoint, or with `earlier` from the one before it
    /// (`checkpoint.old`). When the last one cannot be read and an earlier one exists, the
    /// error says so instead of choosing for the user.
    pub fn resume_from(run_dir: &Path, earlier: bool) -> Result<Self> {
        Self::resume_on(run_dir, earlier, None)
    }

    /// [`Self::resume_from`] on another compute backend when `backend` names one (a run
    /// checkpointed on a CPU continued on a GPU, or back): the checkpoint's weights,
    /// moments, replay and counters are backend-independent data. The run's config.toml
    /// then names the new backend, which the next checkpoint holds too.
    pub fn resume_on(run_dir: &Path, earlier: bool, backend: Option<&str>) -> Result<Self> {
        let dir = resumed_checkpoint(run_dir, earlier)?;
        let state = match checkpoint::load_state(&dir) {
            Ok(state) => state,
            Err(e) => {
                if !earlier
                    && let Some(old) = checkpoint::earlier(run_dir)
                    && let Ok(s) = checkpoint::load_state(&old)
                {
                    bail!(
                        "{e}\nAn earlier checkpoint (env step {}) is in {}: resume from it with \
                         --resume {} --earlier-checkpoint (what came after it is lost)",
                        s.env_step,
                        old.display(),
                        run_dir.display()
                    );
                }
                return Err(e.into());
            }
        };
        let mut config = state.config.clone();
        check_run_config(run_dir, &config)?;
        switch_backend(run_dir, &mut config, backend)?;
        checkpoint::reconcile_kept_weights(
            run_dir,
            &dir,
            state.env_step,
            config.keep_checkpoint_weights,
        )?;
        crate::thread_pool::configure(config.deterministic)?;
        // (The device's generator cannot be saved: `run` re-seeds it at every episode.)
        let (env, mut agent, _) = Self::env_and_agent(&config)?;
        agent.restore(&state.agent)?;
        let expected = Self::replay_config(&config, env.as_ref());
        let replay = match config.observation {
            ObservationMode::Pixels => Replay::Pixels(ReplayBuffer::load(
                &dir.join("replay.bin"),
                Some(&expected),
            )?),
            ObservationMode::State => Replay::State(ReplayBuffer::load(
                &dir.join("replay.bin"),
                Some(&expected),
            )?),
        };
        crate::code_version::record(run_dir, state.env_step)
            .with_context(|| format!("writing {}", run_dir.join("versions.csv").display()))?;
        Ok(Self {
            eval_envs: eval_envs(&config)?,
            env,
            agent,
            replay,
            rng: state.rng,
            env_step: state.env_step,
            episode: state.episode,
            next_eval: state.next_eval,
            // Rows logged after the checkpoint go: episodes that ended after its step, and
            // evaluations from its pending one on (an evaluation runs after the checkpoint
            // of the episode that reached its step, so it can share the step).
            train_log: CsvLog::open(
                &run_dir.join("train.csv"),
                TRAIN_HEADER,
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
                    count: state.next_eval / config.eval_every
                        * config.evaluation_settings().len() as u64,
                }),
            )?,
            // TensorBoard drops the killed process's events from the same step on.
            events: EventLog::create(run_dir, Some(state.env_step + 1))?,
            run_dir: run_dir.to_path_buf(),
            config,
            stop_at: None,
            interrupt: None,
            progress: None,
        })
    }

    /// The training env and a fresh agent sized for it, on the config's device.
    pub(crate) fn env_and_agent(config: &TrainConfig) -> Result<(Box<dyn Env>, Agent, Device)> {
        let env = make_env(config)?;
        let device = device(&config.backend)?;
        let agent = Self::new_agent(config, env.as_ref(), &device)?;
        Ok((env, agent, device))
    }

    /// A fresh agent of `config` sized for `env` on `device`, initialised from the run
    /// seed (the same weights each time).
    pub(crate) fn new_agent(config: &TrainConfig, env: &dyn Env, device: &Device) -> Result<Agent> {
        let (state_dim, action_dim) = dims(env);
        let new = if env.spec().action.is_discrete() {
            Agent::new_discrete
        } else {
            Agent::new
        };
        Ok(new(
            config.agent.clone(),
            state_dim,
            action_dim,
            device,
            config.seed,
        )?)
    }

    fn replay_config(config: &TrainConfig, env: &dyn Env) -> ReplayConfig {
        let spec = env.spec();
        let (frame_len, stack) = match spec.observation {
            simoun_envs::ObservationKind::Pixels {
                frames,
                channels,
                height,
                width,
            } => (channels * height * width, frames),
            simoun_envs::ObservationKind::State { dim } => (dim, 1),
        };
        ReplayConfig {
            capacity: config.replay_capacity,
            frame_len,
            stack,
            action_dim: spec.action.dim,
        }
    }

    fn make_replay(config: &TrainConfig, env: &dyn Env) -> Result<Replay> {
        let rc = Self::replay_config(config, env);
        Ok(match config.observation {
            ObservationMode::Pixels => Replay::Pixels(ReplayBuffer::new(rc)?),
            ObservationMode::State => Replay::State(ReplayBuffer::new(rc)?),
        })
    }

    /// Stops the run after this many env steps (a checkpoint is written there).
    pub fn stop_at(&mut self, env_step: u64) {
        self.stop_at = Some(env_step);
    }

    /// Stops the run, with a checkpoint, after the env step during which `flag` becomes
    /// true (the binary sets it on SIGTERM and SIGINT).
    pub fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = Some(flag);
    }

    /// Whether a stop was asked for (so the last `run` ended on it rather than at its end
    /// step).
    pub fn was_interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// The run directory.
    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }

    /// Environment steps done.
    pub fn env_step(&self) -> u64 {
        self.env_step
    }

    /// The agent (for inspection).
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// Training episodes finished.
    pub fn episode(&self) -> u64 {
        self.episode
    }

    /// The trainer's generator (its state is part of a checkpoint).
    pub fn rng(&self) -> &TrainRng {
        &self.rng
    }

    /// Frames ever stored in the replay.
    pub fn replay_frames(&self) -> u64 {
        match &self.replay {
            Replay::Pixels(r) => r.total_frames(),
            Replay::State(r) => r.total_frames(),
        }
    }

    fn store_first(&mut self, obs: &Observation) -> Result<()> {
        match (&mut self.replay, obs) {
            (Replay::Pixels(r), Observation::Pixels(p)) => r.start_episode(p.latest())?,
            (Replay::State(r), Observation::State(s)) => r.start_episode(s)?,
            _ => bail!("observation kind does not match the replay"),
        }
        Ok(())
    }

    /// Stores one step of `step`'s kind: bootstrapping stops at a terminal state (the
    /// episode closes) and where the env gave a zero discount without ending it (a lost
    /// life in Atari training).
    fn store(&mut self, action: &[f32], reward: f32, step: &Step) -> Result<()> {
        let cut = !step.terminated && step.discount == 0.0;
        match (&mut self.replay, &step.observation) {
            (Replay::Pixels(r), Observation::Pixels(p)) if cut => {
                r.push_without_bootstrap(action, reward, p.latest())?
            }
            (Replay::Pixels(r), Observation::Pixels(p)) => {
                r.push(action, reward, step.terminated, p.latest())?
            }
            (Replay::State(r), Observation::State(s)) if cut => {
                r.push_without_bootstrap(action, reward, s)?
            }
            (Replay::State(r), Observation::State(s)) => {
                r.push(action, reward, step.terminated, s)?
            }
            _ => bail!("observation kind does not match the replay"),
        }
        Ok(())
    }

    fn sample(&mut self) -> Result<BatchTensors> {
        let b = self.config.batch_size;
        Ok(match &self.replay {
            Replay::Pixels(r) => {
                let batch = r.sample(b, &mut self.rng)?;
                let [height, width] = self.config.frame_dims();
                pixel_tensors(&mut self.agent, &batch, height, width)
            }
            Replay::State(r) => {
                let batch = r.sample(b, &mut self.rng)?;
                self.agent.state_batch(&batch)
            }
        })
    }

    /// Transitions stored so far: agent steps, each `action_repeat` env steps.
    fn transitions(&self) -> u64 {
        self.env_step / self.config.action_repeat as u64
    }

    /// Runs until `total_env_steps` (or the `stop_at` step), checkpointing at episode ends
    /// that cross a multiple of `checkpoint_every`, and at the end. Evaluations run at
    /// the first episode start at or after each multiple of `eval_every`, and at the end.
    pub fn run(&mut self) -> Result<()> {
        let total = self.config.total_env_steps;
        let end = self.stop_at.map_or(total, |s| s.min(total));
        let repeat = self.config.action_repeat as u64;
        let action_spec = self.env.spec().action.clone();
        eprintln!(
            "train: {} ({:?}) seed {} | backend {} | {} -> {} env steps | run dir {}",
            self.config.task,
            self.config.observation,
            self.config.seed,
            self.config.backend,
            self.env_step,
            end,
            self.run_dir.display()
        );
        self.progress = Some(Progress::new(self.env_step, end));
        while self.env_step < end && !self.was_interrupted() {
            if self.env_step >= self.next_eval {
                self.evaluate_and_log()?;
                self.next_eval += self.config.eval_every;
            }
            // The device's generator (policy noise) restarts at every episode from the run's
            // seed and the episode, so a run resumed from a checkpoint (written at an
            // episode end) draws what the uninterrupted run draws.
            self.agent
                .device()
                .seed(device_seed(self.config.seed, self.episode));
            let mut obs = self
                .env
                .reset(Some(training_seed(self.config.seed, self.episode)))?;
            self.store_first(&obs)?;
            let (mut ret, mut len) = (0.0f64, 0u64);
            let episode_started = Instant::now();
            let updates_at_start = self.agent.updates();
            let mut means = EpisodeMeans::default();
            let mut skipped = 0u64;
            loop {
                let random_phase = self.transitions() < self.config.init_transitions;
                let action: Vec<f32> = if random_phase {
                    action_spec.random(&mut self.rng)
                } else {
                    self.agent.act(obs_tensor(&self.agent, &obs), false)
                };
                let step = self.env.step(&action)?;
                self.store(&action, step.reward as f32, &step)?;
                self.env_step += repeat;
                ret += step.reward;
                len += 1;
                // Updates start once `init_transitions` transitions are stored (CURL's
                // and DrQ's `step >= init_steps`, in agent steps).
                let updated = self.transitions() >= self.config.init_transitions;
                if updated {
                    let batch = self.sample()?;
                    match self.agent.update(&batch, self.env_step) {
                        Ok(stats) => means.add(&stats),
                        Err(e) if self.config.on_nonfinite == NonFinitePolicy::SkipUpdate => {
                            if skipped == 0 {
                                self.say(&format!("  skipping updates: {e}"));
                            }
                            skipped += 1;
                        }
                        Err(e) => bail!(
                            "{e}, at env step {}. The run stops without writing a checkpoint: {}. \
                             Lower a learning rate, or set on_nonfinite = \"skip-update\"",
                            self.env_step,
                            self.last_checkpoint_note()
                        ),
                    }
                }
                obs = step.observation;
                if let Some(p) = self.progress.as_mut() {
                    p.step(self.env_step, self.episode, updated);
                }
                // The run ends at `end` env steps exactly, even inside an episode (a
                // resumed run then starts a new one).
                if step.terminated
                    || step.truncated
                    || self.env_step >= end
                    || self.was_interrupted()
                {
                    break;
                }
            }
            let updates = self.agent.updates() - updates_at_start;
            means.set_logged(self.agent.take_logged_means());
            let mut row = vec![
                self.env_step.to_string(),
                self.episode.to_string(),
                format!("{ret:.4}"),
                len.to_string(),
            ];
            // The episode's means over its updates (empty before learning starts).
            let seconds = episode_started.elapsed().as_secs_f64();
            let updates_per_s = updates as f64 / seconds;
            row.extend(means.means().map(cell));
            row.push(format!("{updates_per_s:.3}"));
            row.push(skipped.to_string());
            row.extend(means.diagnostics().map(cell));
            self.train_log.row(&row)?;
            let mut scalars = vec![("train/episode_return", ret as f32)];
            scalars.extend(
                TRAIN_STAT_TAGS
                    .iter()
                    .zip(means.means())
                    .filter_map(|(&tag, v)| v.map(|v| (tag, v))),
            );
            scalars.extend(
                TRAIN_DIAGNOSTIC_TAGS
                    .iter()
                    .zip(means.diagnostics())
                    .filter_map(|(&tag, v)| v.map(|v| (tag, v))),
            );
            scalars.push(("train/updates_per_s", updates_per_s as f32));
            scalars.push(("train/skipped_updates", skipped as f32));
            scalars.push((
                "train/env_steps_per_s",
                (len * repeat) as f64 as f32 / seconds as f32,
            ));
            self.events.scalars(self.env_step, &scalars)?;
            self.say(&format!(
                "  episode {} | env step {} | return {ret:.1}",
                self.episode, self.env_step
            ));
            if let Some(p) = self.progress.as_mut() {
                p.episode_done(ret);
            }
            self.episode += 1;
            let crossed = self.env_step / self.config.checkpoint_every
                > (self.env_step - len * repeat) / self.config.checkpoint_every;
            if crossed || self.env_step >= end {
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

    /// Prints a progress message (through the bar when there is one).
    fn say(&self, line: &str) {
        match &self.progress {
            Some(p) => p.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// Where the last checkpoint stands, for messages.
    fn last_checkpoint_note(&self) -> String {
        match checkpoint::locate(&self.run_dir).and_then(|d| checkpoint::load_state(&d).ok()) {
            Some(s) => format!(
                "the last checkpoint (env step {}) holds the weights before the failure; \
                 resume it with --resume {}",
                s.env_step,
                self.run_dir.display()
            ),
            None => "no checkpoint was written before it".to_string(),
        }
    }

    /// Writes the checkpoint now, unless a parameter is NaN or infinite (then the previous
    /// checkpoint stays and the run stops).
    pub fn checkpoint(&mut self) -> Result<()> {
        if let Some(module) = self.agent.nonfinite_module() {
            bail!(
                "not writing a checkpoint at env step {}: the {module}'s parameters hold NaN or \
                 infinity; {}",
                self.env_step,
                self.last_checkpoint_note()
            );
        }
        let state = TrainState {
            version: CHECKPOINT_VERSION,
            config: self.config.clone(),
            env_step: self.env_step,
            episode: self.episode,
            next_eval: self.next_eval,
            rng: self.rng.clone(),
            agent: self.agent.snapshot()?,
        };
        let replay = &self.replay;
        checkpoint::save(&self.run_dir, &state, |path| match replay {
            Replay::Pixels(r) => r.save(path),
            Replay::State(r) => r.save(path),
        })
        .with_context(|| {
            format!(
                "writing the checkpoint at env step {} failed, and the run stops; {}",
                self.env_step,
                self.last_checkpoint_note()
            )
        })?;
        self.say(&format!("  checkpoint at env step {}", self.env_step));
        Ok(())
    }

    fn evaluate_and_log(&mut self) -> Result<()> {
        for m in 0..self.eval_envs.len() {
            let mode = self.eval_envs[m].0;
            // The first mode's first episode is the one recorded.
            let video = (self.config.eval_video && m == 0).then(|| {
                self.run_dir
                    .join("videos")
                    .join(format!("eval-{:07}.gif", self.env_step))
            });
            let seeds = (0..self.config.eval_episodes)
                .map(|i| evaluation_seed(self.config.seed, self.env_step, i));
            let env = self.eval_envs[m].1.as_mut();
            let outcome = run_episodes(
                env,
                &self.agent,
                seeds,
                self.config.eval_epsilon,
                video.as_deref(),
            )?;
            let (mean, std, n) = (outcome.mean(), outcome.std(), outcome.returns.len());
            let mut row = vec![
                self.env_step.to_string(),
                format!("{mean:.4}"),
                format!("{std:.4}"),
                n.to_string(),
            ];
            let measure = |name: &str| {
                outcome
                    .mean_measure(name)
                    .map(|v| format!("{v:.4}"))
                    .unwrap_or_default()
            };
            row.extend(EVAL_MEASURES.iter().map(|name| measure(name)));
            row.push(mode.name().to_string());
            row.extend(EVAL_LATE_MEASURES.iter().map(|name| measure(name)));
            self.eval_log.row(&row)?;
            let tag = |what: &str| match m {
                0 => format!("eval/{what}"),
                _ => format!("eval/{mode}/{what}"),
            };
            let success = outcome.mean_measure("success_pct");
            let mut scalars = vec![
                (tag("mean_return"), mean as f32),
                (tag("std_return"), std as f32),
            ];
            if let Some(pct) = success {
                scalars.push((tag("success_pct"), pct as f32));
            }
            let scalars: Vec<(&str, f32)> = scalars.iter().map(|(t, v)| (t.as_str(), *v)).collect();
            self.events.scalars(self.env_step, &scalars)?;
            let label = match self.eval_envs.len() {
                1 => String::new(),
                _ => format!(" ({mode})"),
            };
            let success = success
                .map(|pct| format!(", success {pct:.0}%"))
                .unwrap_or_default();
            self.say(&format!(
                "  eval at env step {}{label}: {mean:.1} +- {std:.1} over {n} episodes{success}",
                self.env_step
            ));
        }
        Ok(())
    }
}
