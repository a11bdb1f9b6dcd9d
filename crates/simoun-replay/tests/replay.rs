//! The replay buffer returns exactly what was stored, never stacks across an episode
//! boundary, stays within its memory bound, and survives a save/load round trip.

use rand::{Rng, SeedableRng, rngs::StdRng};
use simoun_replay::{ReplayBuffer, ReplayConfig, ReplayError};

/// A frame that says which episode and step it is: [episode, step, step * 10].
fn frame(episode: usize, step: usize) -> Vec<f32> {
    vec![episode as f32, step as f32, step as f32 * 10.0]
}

/// Fills a buffer with episodes of random lengths (some terminal, some truncated) and
/// returns, per sequence number, (episode, step) of each stored frame.
fn fill(buffer: &mut ReplayBuffer<f32>, episodes: usize, rng: &mut StdRng) -> Vec<(usize, usize)> {
    let mut log = Vec::new();
    for e in 0..episodes {
        let len = rng.random_range(1..12);
        buffer.start_episode(&frame(e, 0)).unwrap();
        log.push((e, 0));
        for t in 1..=len {
            let terminal = t == len && e % 3 == 0;
            let action = [e as f32, t as f32 - 1.0];
            buffer
                .push(&action, (e * 100 + t) as f32, terminal, &frame(e, t))
                .unwrap();
            log.push((e, t));
        }
    }
    log
}

fn check_stack(stack: &[f32], k: usize, episode: usize, last_step: usize) {
    for i in 0..k {
        let f = &stack[i * 3..(i + 1) * 3];
        let want_step = (last_step + i + 1).saturating_sub(k);
        assert_eq!(
            f[0], episode as f32,
            "stack frame {i} from another episode: {stack:?}"
        );
        assert_eq!(
            f[1], want_step as f32,
            "stack frame {i} of episode {episode}: {stack:?}"
        );
        assert_eq!(f[2], want_step as f32 * 10.0);
    }
}

#[test]
fn returns_exactly_what_was_stored_and_never_crosses_an_episode_boundary() {
    for k in [1, 2, 3, 4] {
        let config = ReplayConfig {
            capacity: 10_000,
            frame_len: 3,
            stack: k,
            action_dim: 2,
        };
        let mut buffer = ReplayBuffer::new(config).unwrap();
        let mut rng = StdRng::seed_from_u64(k as u64);
        let log = fill(&mut buffer, 300, &mut rng);
        let mut checked = 0;
        for (seq, &(e, t)) in log.iter().enumerate() {
            let Some(b) = buffer.get(seq as u64) else {
                // Only the last frame of an episode starts no transition.
                assert!(
                    seq + 1 == log.len() || log[seq + 1].0 != e,
                    "missing transition {seq}"
                );
                continue;
            };
            check_stack(&b.obs, k, e, t);
            check_stack(&b.next_obs, k, e, t + 1);
            assert_eq!(b.action, vec![e as f32, t as f32]);
            assert_eq!(b.reward, vec![(e * 100 + t + 1) as f32]);
            checked += 1;
        }
        assert_eq!(checked, buffer.len());
        let batch = buffer.sample(256, &mut rng).unwrap();
        for i in 0..batch.size {
            let obs = &batch.obs[i * k * 3..(i + 1) * k * 3];
            let last = &obs[(k - 1) * 3..];
            check_stack(obs, k, last[0] as usize, last[1] as usize);
            let next = &batch.next_obs[i * k * 3..(i + 1) * k * 3];
            check_stack(next, k, last[0] as usize, last[1] as usize + 1);
        }
    }
}

#[test]
fn terminal_steps_have_not_done_zero_and_close_the_episode() {
    let config = ReplayConfig {
        capacity: 100,
        frame_len: 3,
        stack: 3,
        action_dim: 1,
    };
    let mut buffer = ReplayBuffer::new(config).unwrap();
    assert!(matches!(
        buffer.push(&[0.0], 0.0, false, &frame(0, 1)),
        Err(ReplayError::NoEpisode)
    ));
    buffer.start_episode(&frame(0, 0)).unwrap();
    buffer.push(&[0.5], 1.0, false, &frame(0, 1)).unwrap();
    buffer.push(&[0.5], 1.0, true, &frame(0, 2)).unwrap();
    assert_eq!(buffer.get(0).unwrap().not_done, vec![1.0]);
    assert_eq!(buffer.get(1).unwrap().not_done, vec![0.0]);
    assert!(
        buffer.get(2).is_none(),
        "a terminal frame starts no transition"
    );
    assert!(matches!(
        buffer.push(&[0.0], 0.0, false, &frame(0, 3)),
        Err(ReplayError::NoEpisode)
    ));
    let err = buffer.start_episode(&[1.0]).unwrap_err().to_string();
    assert!(err.contains("frame has 1 values, expected 3"), "{err}");
}

#[test]
fn the_ring_keeps_the_newest_capacity_transitions() {
    let config = ReplayConfig {
        capacity: 200,
        frame_len: 3,
        stack: 3,
        action_dim: 2,
    };
    let mut buffer = ReplayBuffer::new(config).unwrap();
    let mut rng = StdRng::seed_from_u64(9);
    let log = fill(&mut buffer, 400, &mut rng);
    // Episodes here average 6 steps, so the episode-ending frames (which start no
    // transition) take more than the ring's 1% reserve: fewer than 200 fit, never more.
    assert!(
        buffer.len() <= 200 && buffer.len() >= 160,
        "len {}",
        buffer.len()
    );
    let newest_episode = log.last().unwrap().0;
    let batch = buffer.sample(512, &mut rng).unwrap();
    for i in 0..batch.size {
        let obs = &batch.obs[i * 9..(i + 1) * 9];
        let last = &obs[6..];
        check_stack(obs, 3, last[0] as usize, last[1] as usize);
        assert!(
            newest_episode - (last[0] as usize) < 60,
            "sampled an evicted episode"
        );
    }
}

#[test]
fn bytes_per_transition_stay_within_105_percent_of_a_frame_plus_64() {
    let frame_len = 3 * 84 * 84;
    let n = 10_000;
    let config = ReplayConfig {
        capacity: n,
        frame_len,
        stack: 3,
        action_dim: 6,
    };
    let mut buffer = ReplayBuffer::<u8>::new(config).unwrap();
    let f = vec![7u8; frame_len];
    // Episodes of 125 agent steps, as cartpole at action repeat 8.
    let mut pushed = 0;
    while pushed < n {
        buffer.start_episode(&f).unwrap();
        for _ in 0..125 {
            if pushed == n {
                break;
            }
            buffer.push(&[0.0; 6], 1.0, false, &f).unwrap();
            pushed += 1;
        }
    }
    assert_eq!(buffer.len(), n, "all transitions are kept");
    let per = buffer.heap_bytes() as f64 / n as f64;
    let bound = 1.05 * frame_len as f64 + 64.0;
    assert!(per <= bound, "{per:.0} bytes per transition > {bound:.0}");
}

#[test]
fn save_and_load_round_trip_with_checks() {
    let config = ReplayConfig {
        capacity: 500,
        frame_len: 3,
        stack: 3,
        action_dim: 2,
    };
    let mut buffer = ReplayBuffer::new(config.clone()).unwrap();
    let mut rng = StdRng::seed_from_u64(1);
    fill(&mut buffer, 50, &mut rng);
    let dir = std::env::temp_dir().join(format!("simoun-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("replay.bin");
    buffer.save(&path).unwrap();
    let loaded = ReplayBuffer::<f32>::load(&path, Some(&config)).unwrap();
    assert_eq!(loaded.len(), buffer.len());
    assert_eq!(loaded.total_frames(), buffer.total_frames());
    for seq in 0..buffer.total_frames() {
        assert_eq!(loaded.get(seq), buffer.get(seq));
    }
    let other = ReplayConfig {
        stack: 2,
        ..config.clone()
    };
    let err = ReplayBuffer::<f32>::load(&path, Some(&other))
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not match"), "{err}");
    let err = ReplayBuffer::<u8>::load(&path, None)
        .unwrap_err()
        .to_string();
    assert!(err.contains("stores f32 frames, expected u8"), "{err}");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = ReplayBuffer::<f32>::load(&path, None)
        .unwrap_err()
        .to_string();
    assert!(err.contains("truncated"), "{err}");
    std::fs::write(&path, b"not a replay").unwrap();
    assert!(ReplayBuffer::<f32>::load(&path, None).is_err());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn saving_writes_only_the_used_slots_and_wrapped_rings_round_trip() {
    let dir = std::env::temp_dir().join(format!("simoun-replay-used-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("small.bin");
    let config = ReplayConfig {
        capacity: 100_000,
        frame_len: 3,
        stack: 3,
        action_dim: 2,
    };
    let mut buffer = ReplayBuffer::new(config).unwrap();
    let mut rng = StdRng::seed_from_u64(2);
    fill(&mut buffer, 2, &mut rng);
    buffer.save(&path).unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(
        size < 4096,
        "a nearly empty buffer of capacity 100,000 wrote {size} bytes"
    );

    let config = ReplayConfig {
        capacity: 200,
        frame_len: 3,
        stack: 3,
        action_dim: 2,
    };
    let mut ring = ReplayBuffer::new(config.clone()).unwrap();
    fill(&mut ring, 400, &mut rng);
    ring.save(&path).unwrap();
    let loaded = ReplayBuffer::<f32>::load(&path, Some(&config)).unwrap();
    assert_eq!(loaded.len(), ring.len());
    for seq in 0..ring.total_frames() {
        assert_eq!(loaded.get(seq), ring.get(seq), "transition {seq}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A saved buffer cut at 40 offsets, or with one bit flipped at 60 offsets (header, arrays
/// and CRCs alike), drawn from a seed: each load fails with a format error naming the
/// file, none panics, none allocates from a damaged size.
#[test]
fn damaged_files_are_reported_never_loaded() {
    let config = ReplayConfig {
        capacity: 300,
        frame_len: 3,
        stack: 3,
        action_dim: 2,
    };
    let mut buffer = ReplayBuffer::new(config.clone()).unwrap();
    let mut rng = StdRng::seed_from_u64(9);
    fill(&mut buffer, 30, &mut rng);
    let dir = std::env::temp_dir().join(format!("simoun-replay-damage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("replay.bin");
    buffer.save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut tried = 0;
    let mut check = |damaged: &[u8], what: String| {
        std::fs::write(&path, damaged).unwrap();
        let outcome = std::panic::catch_unwind(|| ReplayBuffer::<f32>::load(&path, None));
        let err = match outcome {
            Err(_) => panic!("{what}: panicked"),
            Ok(Ok(_)) => panic!("{what}: loaded"),
            Ok(Err(e)) => e.to_string(),
        };
        assert!(err.contains("replay.bin"), "{what}: {err}");
        tried += 1;
    };
    for _ in 0..40 {
        let cut = rng.random_range(0..bytes.len());
        check(&bytes[..cut], format!("cut at {cut}"));
    }
    for _ in 0..60 {
        let at = rng.random_range(0..bytes.len());
        let mut flipped = bytes.clone();
        flipped[at] ^= 1 << rng.random_range(0..8);
        check(&flipped, format!("bit flipped at {at}"));
    }
    let mut longer = bytes.clone();
    longer.push(0);
    check(&longer, "a byte appended".into());
    assert_eq!(tried, 101);
    std::fs::write(&path, &bytes).unwrap();
    assert!(ReplayBuffer::<f32>::load(&path, Some(&config)).is_ok());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_step_without_bootstrap_zeroes_not_done_and_keeps_the_episode_going() {
    let config = ReplayConfig {
        capacity: 100,
        frame_len: 3,
        stack: 3,
        action_dim: 2,
    };
    let mut buffer = ReplayBuffer::new(config).unwrap();
    buffer.start_episode(&frame(0, 0)).unwrap();
    buffer.push(&[0.0, 0.0], 1.0, false, &frame(0, 1)).unwrap();
    // A lost life: bootstrapping stops, the game goes on.
    buffer
        .push_without_bootstrap(&[0.0, 1.0], 2.0, &frame(0, 2))
        .unwrap();
    buffer.push(&[0.0, 2.0], 3.0, false, &frame(0, 3)).unwrap();
    let cut = buffer.get(1).unwrap();
    assert_eq!((cut.reward[0], cut.not_done[0]), (2.0, 0.0));
    let after = buffer.get(2).unwrap();
    assert_eq!((after.reward[0], after.not_done[0]), (3.0, 1.0));
    // The stack after the cut reaches back across it: frames 0, 1, 2.
    check_stack(&after.obs, 3, 0, 2);
    check_stack(&after.next_obs, 3, 0, 3);
}
