//! `simoun analyze RUN_DIR --information-bias`: the paper's Fig. 5, Kowal et al.'s
//! information-bias analysis (`simoun_analysis::information_bias`) of a run's encoder:
//! what share of each path's feature units encodes the static factor (appearance), the
//! dynamic factor (motion), both, or neither.
//!
//! The pairs come from the run's own DMControl task, rendered at its frame size:
//!
//! - states: episodes of the trained agent acting (its sampled actions) in the training
//!   colours, every window of `k` consecutive agent steps a stack;
//! - a **dynamic pair** renders one window in two different colour settings of
//!   DMControl-GB's colour set (Kowal et al.: one clip in two styles): the motion is
//!   shared, the appearance differs;
//! - a **static pair** renders one window in one colour setting, and the same frames in
//!   a shuffled order (Kowal et al.'s default, `app_shuffle`): the appearance is shared,
//!   the motion differs.
//!
//! The units are each path's 50 features (after the head's LayerNorm and tanh) and the
//! fused state; a single-path encoder has one feature. Kowal et al. pool each conv
//! channel of a layer instead; the features are what the actor and critic read.

use crate::embedding_analysis::CheckpointAgents;
use anyhow::{Context, Result, bail};
use burn::module::Module;
use burn::tensor::Tensor;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use simoun_analysis::{FactorPairs, InformationBias};
use simoun_envs::dmc::{Appearance, DmcConfig, DmcEnv, SceneColors};
use simoun_envs::{Env, Observation};
use simoun_sac::Agent;
use std::path::Path;

/// What the analysis is run with.
#[derive(Debug, Clone, Copy)]
pub struct BiasOptions {
    /// Pairs of each kind (dynamic and static).
    pub pairs: usize,
    /// Episodes of the trained agent whose states the pairs are drawn from.
    pub episodes: usize,
    /// DMControl-GB's hard colour set instead of the easy one.
    pub hard_colors: bool,
    /// The per-unit classification's threshold.
    pub threshold: f64,
    /// Seed of the episodes, the windows, the colours and the shuffles.
    pub seed: u64,
}

/// One row: an encoder's path and its split.
#[derive(Debug, Clone)]
pub struct BiasRow {
    /// Which encoder: `initialisation` or `env step N`.
    pub encoder: String,
    /// Which features: `motion`, `appearance`, `fused` or `single path`.
    pub path: &'static str,
    /// The analysis of its units.
    pub bias: InformationBias,
}

/// The analysis of `run_dir`'s last checkpoint (a DMControl pixel run): its env step and
/// the rows, initialisation first.
pub fn analyze_information_bias(
    run_dir: &Path,
    options: BiasOptions,
) -> Result<(u64, Vec<BiasRow>)> {
    if options.pairs < 2 || options.episodes == 0 {
        bail!("the information bias needs at least 2 pairs of each kind and one episode");
    }
    let agents = CheckpointAgents::load(run_dir)?;
    let config = &agents.config;
    let k = match &config.agent.encoder {
        Some(e) if e.motion_input == simoun_nn::MotionInput::OpticalFlow => bail!(
            "{}: the information bias renders RGB stacks, and this run's motion path reads \
             optical flow (agent.encoder.motion_input = \"optical-flow\")",
            run_dir.display()
        ),
        Some(e) if config.observation == crate::ObservationMode::Pixels => e.frames,
        _ => bail!(
            "{}: the information bias reads pixel encoders",
            run_dir.display()
        ),
    };
    if k < 2 {
        bail!("a static pair shuffles the stack's frames in time; this run has k = {k}");
    }
    if config.is_driving() || config.is_drawer() || config.is_atari() {
        bail!(
            "{}: the pairs are rendered in DMControl-GB's colour settings, so the run must be \
             on a DMControl task (this one is {})",
            run_dir.display(),
            config.task
        );
    }
    let mut dmc = DmcConfig::pixels(&config.task);
    dmc.render_size = config.render_size;
    dmc.frame_size = config.frame_size;
    dmc.quality = config.render_quality;
    // A colour mode, so that the env can be recoloured; each render sets its own colours.
    dmc.colors = SceneColors::Random {
        hard: options.hard_colors,
        seed: options.seed,
    };
    let mut env = DmcEnv::new(&dmc)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(options.seed);
    let episodes = record_states(&mut env, &agents.trained, config, k, options, &mut rng)?;
    let [h, w] = config.frame_dims();
    let pairs = PairStacks::render(&mut env, &episodes, [k, h, w], options, &mut rng)?;
    let mut rows = Vec::new();
    for (name, agent) in [
        ("initialisation".to_string(), &agents.initial),
        (format!("env step {}", agents.env_step), &agents.trained),
    ] {
        let features = |stacks: &[u8]| encode(agent, stacks, [k, h, w]);
        let sets = [
            features(&pairs.dynamic[0])?,
            features(&pairs.dynamic[1])?,
            features(&pairs.static_pairs[0])?,
            features(&pairs.static_pairs[1])?,
        ];
        for (p, path) in sets[0].iter().enumerate() {
            let pair = |a: usize, b: usize| FactorPairs {
                first: &sets[a][p].1,
                second: &sets[b][p].1,
            };
            let bias = simoun_analysis::information_bias(
                pair(0, 1),
                pair(2, 3),
                path.2,
                options.threshold,
            )?;
            rows.push(BiasRow {
                encoder: name.clone(),
                path: path.0,
                bias,
            });
        }
    }
    Ok((agents.env_step, rows))
}

/// The physics state after each agent step of `options.episodes` episodes of `agent`
/// acting in the training colours, one list per episode (from the reset's state on).
fn record_states(
    env: &mut DmcEnv,
    agent: &Agent,
    config: &crate::config::TrainConfig,
    k: usize,
    options: BiasOptions,
    rng: &mut impl Rng,
) -> Result<Vec<Vec<Vec<f64>>>> {
    let [h, w] = config.frame_dims();
    let frame_len = 3 * h * w;
    let mut episodes = Vec::with_capacity(options.episodes);
    for _ in 0..options.episodes {
        env.reset(Some(rng.random()))?;
        env.set_appearance(&Appearance::DMC)?;
        let first = pixels(env.observe()?)?;
        // The stack starts as the first frame repeated, as the training's frame stack does.
        let mut stack: Vec<u8> = first.repeat(k);
        let mut states = vec![env.physics().state()];
        'episode: loop {
            let obs = agent.obs_tensor_pixels(&stack, [1, k, 3, h, w]);
            let action = agent.act(obs, false);
            for _ in 0..config.action_repeat {
                let outcome = env.act(&action)?;
                if outcome.terminated || outcome.truncated {
                    states.push(env.physics().state());
                    break 'episode;
                }
            }
            let frame = pixels(env.observe()?)?;
            stack.drain(..frame_len);
            stack.extend_from_slice(&frame);
            states.push(env.physics().state());
        }
        if states.len() < k {
            bail!(
                "an episode of {} agent steps is shorter than a stack of {k}",
                states.len()
            );
        }
        episodes.push(states);
    }
    Ok(episodes)
}

/// The bytes of a pixel observation.
fn pixels(obs: Observation) -> Result<Vec<u8>> {
    match obs {
        Observation::Pixels(p) => Ok(p.data),
        _ => bail!("a pixel env gave a state observation"),
    }
}

/// Both members of every pair, as stacks `[pairs, k, 3, h, w]` of bytes.
struct PairStacks {
    dynamic: [Vec<u8>; 2],
    static_pairs: [Vec<u8>; 2],
}

impl PairStacks {
    /// Draws the windows, colours and shuffles, and renders every stack. Renders are
    /// grouped by colour setting, so that the scene is recoloured once per setting.
    fn render(
        env: &mut DmcEnv,
        episodes: &[Vec<Vec<f64>>],
        [k, h, w]: [usize; 3],
        options: BiasOptions,
        rng: &mut impl Rng,
    ) -> Result<Self> {
        let windows: Vec<(usize, usize)> = episodes
            .iter()
            .enumerate()
            .flat_map(|(e, s)| (0..=s.len() - k).map(move |start| (e, start)))
            .collect();
        let colors = Appearance::color_set(options.hard_colors);
        let n = options.pairs;
        // (colour, window, which output, its slot) for every stack to render.
        let mut jobs: Vec<(usize, (usize, usize), usize, usize)> = Vec::with_capacity(3 * n);
        let mut shuffles = Vec::with_capacity(n);
        for p in 0..n {
            let window = windows[rng.random_range(0..windows.len())];
            let first = rng.random_range(0..colors.len());
            let second = (first + rng.random_range(1..colors.len())) % colors.len();
            jobs.push((first, window, 0, p));
            jobs.push((second, window, 1, p));
        }
        for p in 0..n {
            let window = windows[rng.random_range(0..windows.len())];
            jobs.push((rng.random_range(0..colors.len()), window, 2, p));
            // A random order of the frames other than the identity.
            let mut order: Vec<usize> = (0..k).collect();
            while order.iter().enumerate().all(|(i, &o)| i == o) {
                order.shuffle(rng);
            }
            shuffles.push(order);
        }
        jobs.sort_by_key(|j| j.0);
        let frame_len = 3 * h * w;
        let stack_len = k * frame_len;
        let mut out: [Vec<u8>; 3] = std::array::from_fn(|_| vec![0u8; n * stack_len]);
        let mut current = None;
        for (color, (episode, start), which, slot) in jobs {
            if current != Some(color) {
                env.set_appearance(&colors[color])?;
                current = Some(color);
            }
            for (i, state) in episodes[episode][start..start + k].iter().enumerate() {
                env.physics_mut().set_state(state)?;
                let frame = pixels(env.observe()?)?;
                out[which][slot * stack_len + i * frame_len..][..frame_len].copy_from_slice(&frame);
            }
        }
        let [first, second, shown] = out;
        let mut shuffled = vec![0u8; n * stack_len];
        for (p, order) in shuffles.iter().enumerate() {
            for (i, &from) in order.iter().enumerate() {
                shuffled[p * stack_len + i * frame_len..][..frame_len]
                    .copy_from_slice(&shown[p * stack_len + from * frame_len..][..frame_len]);
            }
        }
        Ok(Self {
            dynamic: [first, second],
            static_pairs: [shown, shuffled],
        })
    }
}

/// Each path's features of `stacks` (`[n, k, 3, h, w]` bytes), in chunks: `(path, the
/// features row-major [n, units], units)`.
fn encode(
    agent: &Agent,
    stacks: &[u8],
    [k, h, w]: [usize; 3],
) -> Result<Vec<(&'static str, Vec<f64>, usize)>> {
    let encoder = agent
        .encoder()
        .context("a pixel agent has an encoder")?
        .clone()
        .no_grad();
    let dual = encoder.dual_path().is_some();
    let per_stack = k * 3 * h * w;
    let n = stacks.len() / per_stack;
    let paths: &[&'static str] = if dual {
        &["motion", "appearance", "fused"]
    } else {
        &["single path"]
    };
    let mut out: Vec<(&'static str, Vec<f64>, usize)> =
        paths.iter().map(|p| (*p, Vec::new(), 0)).collect();
    let host = |slot: &mut (&'static str, Vec<f64>, usize), t: Tensor<2>| -> Result<()> {
        let [_, units] = t.dims();
        slot.2 = units;
        let values = t
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .map_err(|e| anyhow::anyhow!("reading the {} features: {e:?}", slot.0))?;
        slot.1.extend(values.iter().map(|&v| f64::from(v)));
        Ok(())
    };
    for start in (0..n).step_by(64) {
        let b = 64.min(n - start);
        let obs = agent.obs_tensor_pixels(
            &stacks[start * per_stack..(start + b) * per_stack],
            [b, k, 3, h, w],
        );
        let features = encoder.forward(obs);
        if dual {
            host(&mut out[0], features.motion)?;
            host(&mut out[1], features.appearance)?;
            host(&mut out[2], features.state)?;
        } else {
            host(&mut out[0], features.state)?;
        }
    }
    Ok(out)
}
