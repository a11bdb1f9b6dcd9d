//! Parity of the Rust DMControl tasks with dm_control itself.
//!
//! For each of the six tasks: impose dm_control's initial physics state on the Rust env,
//! drive both with the same 500 random actions, and require equal rewards (|diff| < 1e-6),
//! equal discounts and episode ends, and renders of the same state within a mean absolute
//! pixel difference of 2. Then compare the initial-state distributions over 200 seeds.

use rand::{Rng, SeedableRng, rngs::StdRng};
use serde::Deserialize;
use simoun_envs::dmc::{DmcConfig, DmcEnv, TASKS};
use simoun_envs::{Env, ObservationKind};
use simoun_tests::{run_python, scratch_dir};

const STEPS: usize = 500;
const FRAME_EVERY: usize = 100;
const SEEDS: usize = 200;

#[derive(Deserialize)]
struct Rollout {
    state: Vec<f64>,
    geom_pos: Vec<f64>,
    step_limit: f64,
    n_sub_steps: usize,
    rewards: Vec<f64>,
    discounts: Vec<f64>,
    last: Vec<bool>,
    frame_steps: Vec<usize>,
    qpos: Vec<Vec<f64>>,
}

/// Reads a reference JSON file; serde_json's `float_roundtrip` feature makes the
/// parsed floats bit-identical to what Python wrote (the default parser can be 1 ulp off,
/// which chaotic tasks such as walker amplify within a few hundred steps).
fn read_json<T: for<'de> Deserialize<'de>>(path: &std::path::Path) -> T {
    serde_json::from_slice(&std::fs::read(path).expect("read reference output"))
        .expect("parse reference output")
}

fn rollout_parity(task: &str) {
    let dir = scratch_dir(&format!("rollout-{task}"));
    let mut env = DmcEnv::new(&DmcConfig::pixels(task)).expect("make env");
    let dim = env.spec().action.dim;
    let mut rng = StdRng::seed_from_u64(7);
    let actions: Vec<f32> = (0..STEPS * dim)
        .map(|_| rng.random_range(-1.0..=1.0))
        .collect();
    let bytes: Vec<u8> = actions.iter().flat_map(|a| a.to_le_bytes()).collect();
    std::fs::write(dir.join("actions.f32"), bytes).unwrap();
    run_python(
        "dmc_reference.py",
        &[
            "rollout",
            task,
            "3",
            dir.join("actions.f32").to_str().unwrap(),
            &FRAME_EVERY.to_string(),
            dir.to_str().unwrap(),
        ],
    );
    let reference: Rollout = read_json(&dir.join("rollout.json"));
    let frames = std::fs::read(dir.join("frames.u8")).unwrap();

    assert_eq!(
        env.n_sub_steps(),
        reference.n_sub_steps,
        "{task}: physics steps per control step"
    );
    assert_eq!(
        env.spec().max_episode_steps,
        reference.step_limit.ceil() as usize,
        "{task}: episode length"
    );

    env.reset(Some(3)).unwrap();
    let physics = env.physics_mut();
    for (dst, src) in physics
        .model_mut()
        .geom_pos_mut()
        .iter_mut()
        .flatten()
        .zip(&reference.geom_pos)
    {
        *dst = *src;
    }
    physics.set_state(&reference.state).unwrap();

    let frame_len = 100 * 100 * 3;
    let check_frame = |env: &mut DmcEnv, k: usize, step: usize| {
        let ours = env.render_full().unwrap();
        let theirs = &frames[k * frame_len..(k + 1) * frame_len];
        let mae = ours
            .iter()
            .zip(theirs)
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
            .sum::<f64>()
            / frame_len as f64;
        assert!(
            mae < 2.0,
            "{task}: frame at step {step} differs, mean abs diff {mae:.3}"
        );
        let spread = ours.iter().map(|&v| v as i32).max().unwrap()
            - ours.iter().map(|&v| v as i32).min().unwrap();
        assert!(
            spread > 50,
            "{task}: frame at step {step} is nearly uniform"
        );
    };
    check_frame(&mut env, 0, 0);
    let mut k = 1;
    for i in 0..STEPS {
        let step = env.step(&actions[i * dim..(i + 1) * dim]).unwrap();
        let dq = env
            .physics()
            .qpos()
            .iter()
            .zip(&reference.qpos[i])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(dq < 1e-6, "{task}: qpos differs by {dq:e} after step {i}");
        let diff = (step.reward - reference.rewards[i]).abs();
        assert!(
            diff < 1e-6,
            "{task}: reward at step {i}: ours {} dm_control {}",
            step.reward,
            reference.rewards[i]
        );
        assert_eq!(
            step.discount, reference.discounts[i],
            "{task}: discount at step {i}"
        );
        assert_eq!(
            step.done(),
            reference.last[i],
            "{task}: episode end at step {i}"
        );
        if k < reference.frame_steps.len() && reference.frame_steps[k] == i + 1 {
            check_frame(&mut env, k, i + 1);
            k += 1;
        }
    }
    assert_eq!(
        k,
        reference.frame_steps.len(),
        "{task}: all frames compared"
    );
    let _ = std::fs::remove_dir_all(dir);
}

fn reset_distribution_parity(task: &str) {
    let dir = scratch_dir(&format!("resets-{task}"));
    run_python(
        "dmc_reference.py",
        &[
            "resets",
            task,
            "1000",
            &SEEDS.to_string(),
            dir.to_str().unwrap(),
        ],
    );
    let theirs: Vec<Vec<f64>> = read_json(&dir.join("resets.json"));
    let mut env = DmcEnv::new(&DmcConfig::state(task)).unwrap();
    let ours: Vec<Vec<f64>> = (0..SEEDS as u64)
        .map(|seed| {
            env.reset(Some(seed)).unwrap();
            let p = env.physics();
            let mut row = p.qpos().to_vec();
            row.extend_from_slice(p.qvel());
            row.extend(p.model().geom_pos().iter().flatten());
            row
        })
        .collect();
    assert_eq!(ours[0].len(), theirs[0].len(), "{task}: state layout");
    let n = SEEDS as f64;
    for d in 0..ours[0].len() {
        let stats = |rows: &[Vec<f64>]| {
            let mean = rows.iter().map(|r| r[d]).sum::<f64>() / n;
            let var = rows.iter().map(|r| (r[d] - mean).powi(2)).sum::<f64>() / (n - 1.0);
            (mean, var)
        };
        let (m1, v1) = stats(&ours);
        let (m2, v2) = stats(&theirs);
        if v1 < 1e-18 && v2 < 1e-18 {
            assert!(
                (m1 - m2).abs() < 1e-9,
                "{task}: constant dim {d}: {m1} vs {m2}"
            );
            continue;
        }
        let se = (v1 / n + v2 / n).sqrt();
        assert!(
            (m1 - m2).abs() < 4.5 * se + 1e-9,
            "{task}: dim {d} mean {m1:.4} vs dm_control {m2:.4} (se {se:.4})"
        );
        let ratio = (v1 / v2).sqrt();
        assert!(
            (0.7..1.43).contains(&ratio),
            "{task}: dim {d} std {:.4} vs dm_control {:.4}",
            v1.sqrt(),
            v2.sqrt()
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

macro_rules! parity_tests {
    ($($name:ident => $task:literal),* $(,)?) => {
        mod rollout { $( #[test] fn $name() { super::rollout_parity($task); } )* }
        mod resets { $( #[test] fn $name() { super::reset_distribution_parity($task); } )* }
    };
}

parity_tests! {
    cartpole_swingup => "cartpole-swingup",
    reacher_easy => "reacher-easy",
    cheetah_run => "cheetah-run",
    walker_walk => "walker-walk",
    finger_spin => "finger-spin",
    ball_in_cup_catch => "ball-in-cup-catch",
}

#[test]
fn the_six_paper_tasks_are_registered() {
    let names: Vec<_> = TASKS.iter().map(|t| t.name).collect();
    assert_eq!(
        names,
        [
            "cartpole-swingup",
            "reacher-easy",
            "cheetah-run",
            "walker-walk",
            "finger-spin",
            "ball-in-cup-catch"
        ]
    );
    let env = DmcEnv::new(&DmcConfig::pixels("walker-walk")).unwrap();
    assert_eq!(
        env.spec().observation,
        ObservationKind::Pixels {
            frames: 1,
            channels: 3,
            height: 84,
            width: 84
        }
    );
}
