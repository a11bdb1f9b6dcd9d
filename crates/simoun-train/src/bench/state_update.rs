//! The cost of the RL core alone: one state-vector SAC update (twin critics and actor of
//! three linear layers, hidden 1024, batch 128) and one action at batch 1, per CPU backend,
//! next to the PyTorch reference (`bench/python/sac_state_update.py`) run in the same call.

use super::{median, ratio_over_rounds, reference_json};
use crate::config::TrainConfig;
use crate::trainer::{dims, make_env};
use anyhow::{Context, Result};
use burn::tensor::Device;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use simoun_replay::{ReplayBuffer, ReplayConfig};
use simoun_sac::{Agent, AgentConfig};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Untimed update pairs (and actions) before the timed ones.
const WARM_UP: usize = 3;

/// Transitions in the sampled replay (the reference keeps as many).
const CAPACITY: usize = 10_000;

/// What `bench update --observation state` measures.
#[derive(Debug, Clone)]
pub struct StateUpdateBenchArgs {
    /// The task whose state and action sizes are used.
    pub task: String,
    /// Batch size.
    pub batch: usize,
    /// Hidden units of every MLP.
    pub hidden: usize,
    /// Timed update pairs (one critic-only update and one with actor, alpha and targets).
    pub repeats: usize,
    /// Whole measurements run in turn: median over rounds and each ratio's range.
    pub rounds: usize,
    /// Time only the variants on this backend.
    pub backend: Option<String>,
    /// Do not run the PyTorch reference.
    pub skip_reference: bool,
    /// The venv's Python, for the PyTorch reference.
    pub python: PathBuf,
    /// The repository root (where `bench/python` lives).
    pub root: PathBuf,
}

/// The medians of one measurement (ms): an update (half a pair) and an action.
#[derive(Debug, Clone, Copy)]
struct Timing {
    update: f64,
    act: f64,
}

fn time_backend(
    args: &StateUpdateBenchArgs,
    backend: &str,
    dims: (usize, usize),
) -> Result<Timing> {
    let device: Device = crate::trainer::device(backend)?;
    let (obs_dim, action_dim) = dims;
    let mut replay = ReplayBuffer::<f32>::new(ReplayConfig {
        capacity: CAPACITY,
        frame_len: obs_dim,
        stack: 1,
        action_dim,
    })?;
    let mut rng = StdRng::seed_from_u64(0);
    let state = |rng: &mut StdRng| -> Vec<f32> {
        (0..obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect()
    };
    let first = state(&mut rng);
    replay.start_episode(&first)?;
    for _ in 0..CAPACITY {
        let action: Vec<f32> = (0..action_dim)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let next = state(&mut rng);
        replay.push(&action, rng.random_range(0.0..1.0), false, &next)?;
    }
    let mut config = AgentConfig::state_sac();
    config.hidden_dim = args.hidden;
    let mut agent = Agent::new(config, obs_dim, action_dim, &device, 0)?;
    let pair = |agent: &mut Agent, rng: &mut StdRng, step: u64| -> Result<()> {
        for s in [step, step + 1] {
            let batch = agent.state_batch(&replay.sample(args.batch, rng)?);
            agent.update(&batch, s)?;
        }
        Ok(())
    };
    let mut times = Vec::new();
    for i in 0..WARM_UP + args.repeats {
        let t = Instant::now();
        pair(&mut agent, &mut rng, 2 * i as u64)?;
        if i >= WARM_UP {
            times.push(t.elapsed().as_secs_f64() * 1e3 / 2.0);
        }
    }
    let update = median(times);
    let obs = state(&mut rng);
    let mut acts = Vec::new();
    for i in 0..20 * (WARM_UP + args.repeats) {
        let t = Instant::now();
        let action = agent.act(agent.obs_tensor_state(&obs), false);
        std::hint::black_box(action);
        if i >= 20 * WARM_UP {
            acts.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(Timing {
        update,
        act: median(acts),
    })
}

/// The reference's medians, or why it could not run.
fn pytorch(args: &StateUpdateBenchArgs, dims: (usize, usize)) -> Result<(Timing, String), String> {
    let script = args.root.join("bench/python/sac_state_update.py");
    let mut command = Command::new(&args.python);
    command
        .arg(&script)
        .args(["--obs-dim", &dims.0.to_string()])
        .args(["--action-dim", &dims.1.to_string()])
        .args(["--hidden", &args.hidden.to_string()])
        .args(["--batch", &args.batch.to_string()])
        .args(["--repeats", &args.repeats.to_string()])
        .args(["--capacity", &CAPACITY.to_string()])
        .env_remove("GLIBC_TUNABLES");
    let v = reference_json(&mut command, &args.python, &script)?;
    let line = v.to_string();
    let ms = |k: &str| {
        v.get(k)
            .and_then(|x| x.as_f64())
            .ok_or(format!("no `{k}` in `{line}`"))
    };
    Ok((
        Timing {
            update: ms("update")?,
            act: ms("act_b1")?,
        },
        format!("PyTorch {}, {} threads", v["torch"], v["threads"]),
    ))
}

/// Runs every backend and the reference `rounds` times and prints the table.
pub fn bench_state_update(args: &StateUpdateBenchArgs) -> Result<()> {
    let config = TrainConfig::dmc_state(&args.task)?;
    let env = make_env(&config).context("the task's env (for its sizes)")?;
    let dims = dims(env.as_ref());
    drop(env);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rounds = args.rounds.max(1);
    println!(
        "bench update --observation state: {} (state {}, action {}), hidden {}, batch {} | {cores} cores | an update is half the median of {} pairs (critic-only, then critic + actor + alpha + targets) after {WARM_UP}; act: batch 1, median of {}{}",
        args.task,
        dims.0,
        dims.1,
        args.hidden,
        args.batch,
        args.repeats,
        20 * args.repeats,
        if rounds > 1 {
            format!(" | {rounds} rounds: median over rounds (ratio range)")
        } else {
            String::new()
        }
    );
    let mut backends = vec!["flex", "ndarray"];
    if let Some(b) = &args.backend {
        backends.retain(|x| x == b);
    }
    let mut ours: Vec<Vec<Timing>> = vec![Vec::new(); backends.len()];
    let mut reference: Vec<Timing> = Vec::new();
    let mut about = String::new();
    let mut missing = None;
    for _ in 0..rounds {
        if !args.skip_reference {
            match pytorch(args, dims) {
                Ok((t, a)) => {
                    reference.push(t);
                    about = a;
                }
                Err(why) => missing = Some(why),
            }
        }
        for (i, b) in backends.iter().enumerate() {
            ours[i].push(time_backend(args, b, dims)?);
        }
    }
    println!(
        "  {:<8} {:<22} {:>9} {:>20}",
        "part", "backend", "ms", "/ PyTorch"
    );
    for (part, pick) in [
        ("update", (|t: &Timing| t.update) as fn(&Timing) -> f64),
        ("act b1", |t: &Timing| t.act),
    ] {
        for (i, b) in backends.iter().enumerate() {
            let ms = median(ours[i].iter().map(pick).collect());
            let label = if i == 0 && *b == "flex" {
                "flex (default)".to_string()
            } else {
                b.to_string()
            };
            let r = if reference.len() == rounds {
                let pairs: Vec<(f64, Option<f64>)> = ours[i]
                    .iter()
                    .zip(&reference)
                    .map(|(o, r)| (pick(o), Some(pick(r))))
                    .collect();
                ratio_over_rounds(&pairs)
            } else {
                "-".into()
            };
            println!("  {part:<8} {label:<22} {ms:>9.3} {r:>20}");
        }
        if reference.len() == rounds {
            let ms = median(reference.iter().map(pick).collect());
            println!("  {part:<8} {:<22} {ms:>9.3}", "PyTorch (reference)");
        }
    }
    match missing {
        Some(why) => println!("  PyTorch reference not measured: {why}"),
        None if !args.skip_reference => println!("  {about}"),
        None => println!("  PyTorch reference skipped (--skip-reference true)"),
    }
    Ok(())
}
