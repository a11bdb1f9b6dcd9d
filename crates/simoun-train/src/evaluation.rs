//! Evaluation: episodes with the policy's mean action on seeds of their own, and the
//! read-only evaluation of a run's checkpoint behind `simoun eval`.

use crate::checkpoint::{self, TrainState};
use crate::eval_video::EvalVideo;
use crate::rng::{SPLITMIX_STEP, splitmix64_mix};
use crate::trainer::Trainer;
use anyhow::{Context, Result, bail};
use burn::tensor::Tensor;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use simoun_envs::{Env, Observation};
use simoun_sac::Agent;
use std::path::Path;

/// Set in every evaluation episode's seed and clear in every training episode's, so the
/// two streams never share an episode.
const EVALUATION_BIT: u64 = 1 << 63;

/// The env seed of training episode `episode` of a run seeded `run_seed`.
pub fn training_seed(run_seed: u64, episode: u64) -> u64 {
    run_seed.wrapping_mul(1_000_003).wrapping_add(episode) & !EVALUATION_BIT
}

/// The env seed of the `i`-th episode of the evaluation at `env_step`: the run seed and
/// the step are hashed together (SplitMix64), so the evaluations of two run seeds, or of
/// two steps, share no start state (their 64-bit bases would have to fall within one
/// evaluation's episodes of each other).
pub fn evaluation_seed(run_seed: u64, env_step: u64, i: usize) -> u64 {
    let base = splitmix64_mix(splitmix64_mix(run_seed) ^ env_step.wrapping_mul(SPLITMIX_STEP));
    base.wrapping_add(i as u64) | EVALUATION_BIT
}

/// Returns of an evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOutcome {
    /// Each episode's return, in order.
    pub returns: Vec<f64>,
    /// Each episode's measures besides the return (the driving task's), in order.
    pub measures: Vec<Vec<(&'static str, f64)>>,
    /// The evaluated weights' fingerprint ([`Agent::weights_fingerprint`]).
    pub weights: u64,
}

impl EvalOutcome {
    /// Mean return.
    pub fn mean(&self) -> f64 {
        self.returns.iter().sum::<f64>() / self.returns.len().max(1) as f64
    }

    /// The mean over episodes of the measure `name`, if the episodes have it.
    pub fn mean_measure(&self, name: &str) -> Option<f64> {
        let values: Vec<f64> = self
            .measures
            .iter()
            .filter_map(|m| m.iter().find(|(n, _)| *n == name).map(|(_, v)| *v))
            .collect();
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    }

    /// Population standard deviation of the returns.
    pub fn std(&self) -> f64 {
        let mean = self.mean();
        let n = self.returns.len().max(1) as f64;
        (self.returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt()
    }
}

/// The agent's input tensor for one observation.
pub fn obs_tensor(agent: &Agent, obs: &Observation) -> Tensor<5> {
    match obs {
        Observation::Pixels(p) => {
            agent.obs_tensor_pixels(&p.data, [1, p.frames, p.channels, p.height, p.width])
        }
        Observation::State(s) => agent.obs_tensor_state(s),
    }
}

/// Runs one episode per seed with the mean action (a uniformly random one with
/// probability `epsilon`, drawn from the episode's seed); the first episode's frames go to
/// `video` as a GIF when given.
pub fn run_episodes(
    env: &mut dyn Env,
    agent: &Agent,
    seeds: impl IntoIterator<Item = u64>,
    epsilon: f64,
    video: Option<&Path>,
) -> Result<EvalOutcome> {
    let mut returns = Vec::new();
    let mut measures = Vec::new();
    let spec = env.spec().action.clone();
    for (i, seed) in seeds.into_iter().enumerate() {
        let mut explore = StdRng::seed_from_u64(seed ^ 0x00e9_5110_9e3d_u64);
        let mut obs = env.reset(Some(seed))?;
        let mut frames = (i == 0 && video.is_some()).then(EvalVideo::default);
        let mut ret = 0.0;
        loop {
            if let (Some(f), Some(p)) = (frames.as_mut(), obs.pixels()) {
                f.push(p);
            }
            let action = if epsilon > 0.0 && explore.random::<f64>() < epsilon {
                spec.random(&mut explore)
            } else {
                agent.act(obs_tensor(agent, &obs), true)
            };
            let step = env.step(&action)?;
            ret += step.reward;
            obs = step.observation;
            if step.terminated || step.truncated {
                break;
            }
        }
        if let (Some(mut f), Some(path)) = (frames, video) {
            if let Some(p) = obs.pixels() {
                f.push(p);
            }
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            f.write_gif(path)?;
        }
        returns.push(ret);
        measures.push(env.episode_measures());
    }
    Ok(EvalOutcome {
        returns,
        measures,
        weights: agent.weights_fingerprint(),
    })
}

/// Evaluates the weights of `run_dir`'s last checkpoint (or, with `at`, of its checkpoint
/// at that env step: the last one, or one kept by `keep_checkpoint_weights`) for
/// `episodes` episodes, reading a `state.bin` only: the replay is not loaded and nothing
/// in the run directory is written, so it can run beside the training process. Returns
/// the outcome and the checkpoint's env step.
pub fn evaluate_checkpoint(
    run_dir: &Path,
    episodes: usize,
    at: Option<u64>,
) -> Result<(EvalOutcome, u64)> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let state = match at {
        Some(step) => state_at(run_dir, step)?,
        None => last_state(run_dir)?,
    };
    // The training setting's evaluation env (Atari's: whole games, raw scores).
    let config = &state.config;
    let mut env = crate::trainer::make_env_in(config, config.training_setting())?;
    let device = crate::trainer::device(&config.backend)?;
    let mut agent = Trainer::new_agent(config, env.as_ref(), &device)?;
    agent.restore(&state.agent)?;
    let seeds = (0..episodes).map(|i| evaluation_seed(config.seed, state.env_step, i));
    Ok((
        run_episodes(env.as_mut(), &agent, seeds, config.eval_epsilon, None)?,
        state.env_step,
    ))
}

/// The state of the run's last checkpoint, read while the trainer may swap in a new one.
fn last_state(run_dir: &Path) -> Result<TrainState> {
    let mut last_error = None;
    for _ in 0..3 {
        let dir = checkpoint::locate(run_dir)
            .with_context(|| format!("{} holds no checkpoint", run_dir.display()))?;
        match checkpoint::load_state(&dir) {
            Ok(s) => return Ok(s),
            Err(checkpoint::CheckpointError::Io { path, source })
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                last_error = Some(format!("{}: {source}", path.display()));
            }
            Err(e) => return Err(e.into()),
        }
    }
    bail!(
        "the checkpoint kept moving while it was read ({})",
        last_error.unwrap_or_default()
    )
}

/// The state of the run's checkpoint at `env_step`: a kept one, or the last one.
fn state_at(run_dir: &Path, env_step: u64) -> Result<TrainState> {
    let kept = checkpoint::kept_weights_path(run_dir, env_step);
    if kept.exists() {
        let state = checkpoint::load_state_file(&kept)?;
        if state.env_step != env_step {
            bail!(
                "{}: holds the checkpoint of env step {}, not {env_step}",
                kept.display(),
                state.env_step
            );
        }
        return Ok(state);
    }
    let last = last_state(run_dir).ok();
    if let Some(state) = last.as_ref().filter(|s| s.env_step == env_step) {
        return Ok(state.clone());
    }
    let mut steps: Vec<u64> = checkpoint::kept_weights(run_dir)
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    steps.extend(last.map(|s| s.env_step));
    steps.sort_unstable();
    steps.dedup();
    let listed = if steps.is_empty() {
        "none".to_string()
    } else {
        steps
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    };
    bail!(
        "{} holds no checkpoint at env step {env_step}; it has: {listed} (runs with \
         keep_checkpoint_weights = true keep every checkpoint, others only the last)",
        run_dir.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn evaluation_never_replays_a_training_episode() {
        for run_seed in [0, 1, 2, 7, 42, 1_000_003, u64::MAX] {
            let training: HashSet<u64> = (0..2_000).map(|e| training_seed(run_seed, e)).collect();
            for env_step in (0..2_000_000).step_by(10_000) {
                for i in 0..30 {
                    let s = evaluation_seed(run_seed, env_step, i);
                    assert!(!training.contains(&s), "seed {run_seed}: {s} in both");
                }
            }
        }
        // The pair that overlapped before: seed 1's eval at step 2, episode 0 and its
        // training episode 0 (1,000,003).
        assert_ne!(evaluation_seed(1, 2, 0), training_seed(1, 0));
    }

    /// The five seeds of an experiment evaluate on 20 start states each at a step, none
    /// shared (with `run_seed + step + i` seed s's episode i was seed s+1's episode i-1).
    #[test]
    fn evaluation_seeds_of_run_seeds_are_pairwise_disjoint() {
        for env_step in [0, 10_000, 20_000, 500_000] {
            let sets: Vec<HashSet<u64>> = (1..=5)
                .map(|run_seed| {
                    (0..20)
                        .map(|i| evaluation_seed(run_seed, env_step, i))
                        .collect()
                })
                .collect();
            for (a, sa) in sets.iter().enumerate() {
                assert_eq!(sa.len(), 20, "seed {}: repeated start states", a + 1);
                for (b, sb) in sets.iter().enumerate().skip(a + 1) {
                    assert!(
                        sa.is_disjoint(sb),
                        "run seeds {} and {} share evaluation episodes at step {env_step}",
                        a + 1,
                        b + 1
                    );
                }
            }
        }
        // Nor do two evaluations of one run: a later one is not a shifted earlier one.
        let at = |step| {
            (0..20)
                .map(|i| evaluation_seed(1, step, i))
                .collect::<HashSet<_>>()
        };
        assert!(at(10_000).is_disjoint(&at(10_001)));
    }
}
