//! `simoun analyze RUN_DIR`: the embedding analysis of supplementary Table A7 for a run.
//! Over states sampled from the run's replay, how much the motion feature `|f^m_t|` and
//! the appearance features' frame-to-frame change `|f^a_{t-1} - f^a_{t-2}| + |f^a_t -
//! f^a_{t-1}|` share: their mutual information (KSG, `simoun-analysis`) and the Pearson
//! correlation of their elements, for the encoder at initialisation (the run's seed) and
//! at the run's last checkpoint. Reads the checkpoint and writes nothing.

use crate::checkpoint;
use crate::trainer::Trainer;
use anyhow::{Context, Result, bail};
use burn::module::Module;
use rand::SeedableRng;
use simoun_replay::ReplayBuffer;
use simoun_sac::Agent;
use std::path::Path;

/// One row of the table: an encoder and what its two quantities share.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddingRow {
    /// Which encoder: `initialisation` or `env step N`.
    pub encoder: String,
    /// KSG's estimate between the two 50-d vectors, nats.
    pub mutual_information: f64,
    /// The mean over the 50 feature units of KSG's estimate between unit `j` of each
    /// (1-d against 1-d), nats: the paper does not say which it reports.
    pub unit_mutual_information: f64,
    /// Pearson correlation over the elements.
    pub pearson: f64,
}

/// A run's last checkpoint as the analyses read it: its config and env step, and the
/// agent at initialisation and as trained.
pub(crate) struct CheckpointAgents {
    /// The checkpoint's folder.
    pub dir: std::path::PathBuf,
    /// The run's config.
    pub config: crate::config::TrainConfig,
    /// The checkpoint's env step.
    pub env_step: u64,
    /// The agent as made at the run's start (same seed, same initialisation).
    pub initial: Agent,
    /// The agent with the checkpoint's weights.
    pub trained: Agent,
}

impl CheckpointAgents {
    /// Reads `run_dir`'s last checkpoint and makes both agents from one env: the second
    /// is made as the first (same seed, same init), then takes the checkpoint's weights.
    pub(crate) fn load(run_dir: &Path) -> Result<Self> {
        let dir = checkpoint::locate(run_dir)
            .with_context(|| format!("{} holds no checkpoint", run_dir.display()))?;
        let state = checkpoint::load_state(&dir)?;
        let config = state.config.clone();
        let (env, initial, device) = Trainer::env_and_agent(&config)?;
        let mut trained = Trainer::new_agent(&config, env.as_ref(), &device)?;
        trained.restore(&state.agent)?;
        Ok(Self {
            dir,
            config,
            env_step: state.env_step,
            initial,
            trained,
        })
    }
}

/// What the replay analyses of a run read: its last checkpoint's config and env step,
/// distinct stacks sampled from its replay, and the agent at initialisation and as trained.
pub(crate) struct CheckpointSample {
    /// The run's config.
    pub config: crate::config::TrainConfig,
    /// The checkpoint's env step.
    pub env_step: u64,
    /// `states` distinct frame stacks of `[frames, 3, h, w]` bytes, one after another.
    pub stacks: Vec<u8>,
    /// Frames per stack.
    pub frames: usize,
    /// The agent as made at the run's start (same seed, same initialisation).
    pub initial: Agent,
    /// The agent with the checkpoint's weights.
    pub trained: Agent,
}

impl CheckpointSample {
    /// Reads `run_dir`'s last checkpoint (a dual-path pixel run) and draws `states`
    /// distinct stacks from its replay with `seed`.
    pub(crate) fn load(run_dir: &Path, states: usize, seed: u64) -> Result<Self> {
        let agents = CheckpointAgents::load(run_dir)?;
        let frames = match &agents.config.agent.encoder {
            Some(e) if e.architecture == simoun_nn::EncoderArchitecture::DualPath => e.frames,
            _ => bail!(
                "{}: the analyses read the motion and appearance paths, so they need a pixel \
                 run with the dual-path encoder",
                run_dir.display()
            ),
        };
        let replay = ReplayBuffer::<u8>::load(&agents.dir.join("replay.bin"), None)?;
        if replay.len() < states {
            bail!(
                "the replay holds {} transitions, fewer than the {states} states asked for",
                replay.len()
            );
        }
        // Distinct states: the replay samples with replacement, and a repeated sample is a
        // tie that KSG reads as shared information.
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let batch = replay.sample(states * 4, &mut rng)?;
        let per_stack = batch.obs.len() / batch.size;
        let mut seen = std::collections::HashSet::new();
        let stacks: Vec<u8> = batch
            .obs
            .chunks(per_stack)
            .filter(|stack| seen.insert(*stack))
            .take(states)
            .flatten()
            .copied()
            .collect();
        if stacks.len() / per_stack < states {
            bail!(
                "the replay gave {} distinct states, fewer than the {states} asked for",
                stacks.len() / per_stack
            );
        }
        Ok(Self {
            config: agents.config,
            env_step: agents.env_step,
            stacks,
            frames,
            initial: agents.initial,
            trained: agents.trained,
        })
    }
}

/// The analysis of `run_dir`'s last checkpoint over `states` distinct replay states drawn
/// with `seed`, KSG with `k` neighbours. Returns the checkpoint's env step and the rows
/// (initialisation first).
pub fn analyze_run(
    run_dir: &Path,
    states: usize,
    k: usize,
    seed: u64,
) -> Result<(u64, Vec<EmbeddingRow>)> {
    let sample = CheckpointSample::load(run_dir, states, seed)?;
    let frames = sample.frames;
    if frames < 3 {
        bail!("the appearance change of Table A7 spans three frames; this run has k = {frames}");
    }
    let [h, w] = sample.config.frame_dims();
    let rows = [
        ("initialisation".to_string(), &sample.initial),
        (format!("env step {}", sample.env_step), &sample.trained),
    ]
    .into_iter()
    .map(|(name, agent)| {
        let (motion, change) = features(agent, &sample.stacks, states, [frames, h, w])?;
        let flat = |v: &[Vec<f64>]| v.iter().flatten().copied().collect::<Vec<f64>>();
        let dims = motion[0].len();
        let unit = |v: &[Vec<f64>], j: usize| v.iter().map(|s| vec![s[j]]).collect::<Samples>();
        let mut unit_sum = 0.0;
        for j in 0..dims {
            unit_sum +=
                simoun_analysis::ksg_mutual_information(&unit(&motion, j), &unit(&change, j), k)?;
        }
        Ok(EmbeddingRow {
            encoder: name,
            unit_mutual_information: unit_sum / dims as f64,
            mutual_information: simoun_analysis::ksg_mutual_information(&motion, &change, k)?,
            pearson: simoun_analysis::pearson(&flat(&motion), &flat(&change))?,
        })
    })
    .collect::<Result<Vec<_>>>()?;
    Ok((sample.env_step, rows))
}

/// The agent's dual-path encoder, detached from autodiff, for the analyses' forward passes.
pub(crate) fn inference_encoder(agent: &Agent) -> Result<simoun_nn::DualPathEncoder> {
    if agent
        .config()
        .encoder
        .as_ref()
        .is_some_and(|e| e.motion_input == simoun_nn::MotionInput::OpticalFlow)
    {
        bail!(
            "the analyses read RGB stacks, and this run's motion path reads optical flow \
             (agent.encoder.motion_input = \"optical-flow\")"
        );
    }
    Ok(agent
        .encoder()
        .and_then(|e| e.dual_path())
        .context("a dual-path encoder")?
        .clone()
        .no_grad())
}

/// One vector per state.
type Samples = Vec<Vec<f64>>;

/// `|f^m_t|` and `|f^a_{t-1} - f^a_{t-2}| + |f^a_t - f^a_{t-1}|` of each stack in `obs`
/// (`n` stacks of `[k, 3, h, w]` bytes), in chunks.
fn features(
    agent: &Agent,
    obs: &[u8],
    n: usize,
    [k, h, w]: [usize; 3],
) -> Result<(Samples, Samples)> {
    let encoder = inference_encoder(agent)?;
    let per_stack = k * 3 * h * w;
    let (mut motion, mut change) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let host = |t: burn::tensor::Tensor<2>| -> Samples {
        let [rows, cols] = t.dims();
        let v = t
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        (0..rows)
            .map(|r| {
                v[r * cols..(r + 1) * cols]
                    .iter()
                    .map(|&x| f64::from(x))
                    .collect()
            })
            .collect()
    };
    for start in (0..n).step_by(64) {
        let b = 64.min(n - start);
        let bytes = &obs[start * per_stack..(start + b) * per_stack];
        let stacks = agent.obs_tensor_pixels(bytes, [b, k, 3, h, w]);
        let (out, f) = encoder.forward_with_frame_features(stacks);
        let (t2, t1, t0) = (&f[k - 3], &f[k - 2], &f[k - 1]);
        let a = (t1.clone() - t2.clone()).abs() + (t0.clone() - t1.clone()).abs();
        motion.extend(host(out.motion.abs()));
        change.extend(host(a));
    }
    Ok((motion, change))
}
