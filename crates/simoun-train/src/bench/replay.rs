//! Replay memory and sampling cost: bytes per stored transition (measured on a filled
//! buffer, extrapolated to the paper's 500,000) and the time to sample a batch, next to
//! the time of one full Simoun update at the same batch size, in one run.

use super::median;
use crate::trainer::pixel_tensors;
use anyhow::Result;
use rand::SeedableRng;
use rand::rngs::StdRng;
use simoun_replay::{ReplayBuffer, ReplayConfig};
use simoun_sac::{Agent, AgentConfig};
use std::time::Instant;

/// What `bench replay` measures.
#[derive(Debug, Clone)]
pub struct ReplayBenchArgs {
    /// Transitions actually stored and measured.
    pub transitions: usize,
    /// Batch size.
    pub batch: usize,
    /// Timed repetitions.
    pub repeats: usize,
    /// Skip the update timing (it takes seconds per repetition on a CPU).
    pub skip_update: bool,
}

/// Fills a DMControl-shaped buffer (84x84 RGB, k = 3, 125-step episodes) and prints the
/// figures.
pub fn bench_replay(args: &ReplayBenchArgs) -> Result<()> {
    let frame_len = 3 * 84 * 84;
    let config = ReplayConfig {
        capacity: args.transitions,
        frame_len,
        stack: 3,
        action_dim: 6,
    };
    let mut buffer = ReplayBuffer::<u8>::new(config)?;
    let mut frame = vec![0u8; frame_len];
    let mut pushed = 0;
    while pushed < args.transitions {
        buffer.start_episode(&frame)?;
        for t in 0..125 {
            if pushed == args.transitions {
                break;
            }
            frame[t % frame_len] = frame[t % frame_len].wrapping_add(1);
            buffer.push(&[0.1; 6], 1.0, false, &frame)?;
            pushed += 1;
        }
    }
    let per = buffer.heap_bytes() as f64 / args.transitions as f64;
    let bound = 1.05 * frame_len as f64;
    let mut rng = StdRng::seed_from_u64(0);
    buffer.sample(args.batch, &mut rng)?;
    let sample_ms = median(
        (0..args.repeats.max(1))
            .map(|_| {
                let t = Instant::now();
                let b = buffer.sample(args.batch, &mut rng).expect("sample");
                std::hint::black_box(&b);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "bench replay: 84x84x3 frames, k = 3, {} transitions stored | {cores} cores | median of {}",
        args.transitions, args.repeats
    );
    println!(
        "  bytes per transition        {per:>12.0}  (frame {frame_len}; bound 1.05 x frame = {bound:.0}; ratio {:.4})",
        per / frame_len as f64
    );
    println!(
        "  500,000 transitions         {:>12.2} GB (bound {:.2} GB)",
        per * 500_000.0 / 1e9,
        bound * 500_000.0 / 1e9
    );
    println!(
        "  sample batch {:<4}           {sample_ms:>12.2} ms",
        args.batch
    );
    if !args.skip_update {
        let device = burn::tensor::Device::flex().autodiff();
        let mut agent = Agent::new(AgentConfig::simoun_dmc(3, 84), 0, 6, &device, 0)?;
        let batch = buffer.sample(args.batch, &mut rng)?;
        let mut times = Vec::new();
        for i in 0..=args.repeats.max(1) {
            let t = Instant::now();
            let tensors = pixel_tensors(&mut agent, &batch, 84, 84);
            agent.update(&tensors, i as u64)?;
            if i > 0 {
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        let update_ms = median(times);
        println!("  one Simoun update (flex)    {update_ms:>12.1} ms");
        println!(
            "  sampling / update           {:>12.4}",
            sample_ms / update_ms
        );
    }
    Ok(())
}
