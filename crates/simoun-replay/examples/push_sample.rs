//! Fill a frame-deduplicating replay with one episode and sample a batch of stacks
//! (the "depend on simoun-replay only" use):
//! `cargo run --release -p simoun-replay --example push_sample`.

use rand::SeedableRng;
use rand::rngs::StdRng;
use simoun_replay::{ReplayBuffer, ReplayConfig};

fn main() -> Result<(), simoun_replay::ReplayError> {
    let frame_len = 3 * 84 * 84;
    let mut replay = ReplayBuffer::<u8>::new(ReplayConfig {
        capacity: 1_000,
        frame_len,
        stack: 3,
        action_dim: 1,
    })?;
    let frame = |t: usize| vec![(t % 251) as u8; frame_len];
    replay.start_episode(&frame(0))?;
    for t in 1..=200 {
        let terminal = t == 200;
        replay.push(&[0.5], 1.0, terminal, &frame(t))?;
    }
    let batch = replay.sample(32, &mut StdRng::seed_from_u64(0))?;
    println!(
        "{} transitions stored as {} frames; a batch of {} stacks of {} frames, {} bytes each",
        replay.len(),
        replay.total_frames(),
        batch.size,
        batch.stack,
        batch.frame_len
    );
    Ok(())
}
