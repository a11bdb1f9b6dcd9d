//! Properties of the DMControl environments on their own: seeding, episode length,
//! wrappers, frame sizes and the errors a user sees.

use simoun_envs::dmc::{DmcConfig, DmcEnv, RenderQuality};
use simoun_envs::wrappers::{ActionRepeat, FrameStack};
use simoun_envs::{Env, EnvError, ObservationKind};

fn fast_pixels(task: &str, frame_size: usize) -> DmcConfig {
    DmcConfig {
        quality: RenderQuality::Fast,
        frame_size,
        ..DmcConfig::pixels(task)
    }
}

fn rollout(env: &mut impl Env, seed: u64, steps: usize) -> (Vec<u8>, Vec<f64>) {
    let dim = env.spec().action.dim;
    let first = env.reset(Some(seed)).unwrap();
    let mut frames = first.pixels().unwrap().data.clone();
    let mut rewards = Vec::new();
    for t in 0..steps {
        let a: Vec<f32> = (0..dim)
            .map(|i| ((t * 7 + i * 3) as f32 * 0.37).sin())
            .collect();
        let s = env.step(&a).unwrap();
        frames.extend_from_slice(&s.observation.pixels().unwrap().data);
        rewards.push(s.reward);
    }
    (frames, rewards)
}

#[test]
fn same_seed_same_episode_and_different_seed_different_episode() {
    let mut env = DmcEnv::new(&fast_pixels("reacher-easy", 84)).unwrap();
    let a = rollout(&mut env, 11, 20);
    let b = rollout(&mut env, 11, 20);
    let c = rollout(&mut env, 12, 20);
    assert_eq!(a, b, "same seed must replay the same episode");
    assert_ne!(a.0, c.0, "another seed must place the target elsewhere");
}

#[test]
fn frames_change_when_the_body_moves_and_have_the_asked_size() {
    for size in [64, 84] {
        let mut env = DmcEnv::new(&fast_pixels("cheetah-run", size)).unwrap();
        assert_eq!(
            env.spec().observation,
            ObservationKind::Pixels {
                frames: 1,
                channels: 3,
                height: size,
                width: size
            }
        );
        let (frames, _) = rollout(&mut env, 0, 10);
        let n = 3 * size * size;
        assert_eq!(frames.len(), 11 * n);
        assert_ne!(
            &frames[..n],
            &frames[10 * n..],
            "cheetah moved, the frame must change"
        );
    }
}

#[test]
fn episodes_truncate_at_1000_control_steps_and_action_repeat_divides_them() {
    let mut env = DmcEnv::new(&DmcConfig::state("cartpole-swingup")).unwrap();
    assert_eq!(env.spec().max_episode_steps, 1000);
    let mut repeated = ActionRepeat::new(env, 8).unwrap();
    assert_eq!(repeated.spec().max_episode_steps, 125);
    repeated.reset(Some(0)).unwrap();
    for t in 1..=125 {
        let s = repeated.step(&[0.3]).unwrap();
        assert!(!s.terminated);
        assert_eq!(
            s.truncated,
            t == 125,
            "truncation exactly at agent step 125 (got step {t})"
        );
        assert!(
            s.reward >= 0.0 && s.reward <= 8.0,
            "summed reward of 8 steps in [0, 8]"
        );
    }
    assert!(matches!(
        repeated.step(&[0.0]),
        Err(EnvError::NeedsReset { .. })
    ));
    env = DmcEnv::new(&DmcConfig::state("walker-walk")).unwrap();
    assert_eq!(env.spec().max_episode_steps, 1000);
}

#[test]
fn frame_stack_repeats_the_first_frame_and_shifts() {
    for k in [2, 3, 4] {
        let env = DmcEnv::new(&fast_pixels("cartpole-swingup", 64)).unwrap();
        let mut env = FrameStack::new(ActionRepeat::new(env, 8).unwrap(), k).unwrap();
        assert_eq!(
            env.spec().observation,
            ObservationKind::Pixels {
                frames: k,
                channels: 3,
                height: 64,
                width: 64
            }
        );
        let obs = env.reset(Some(1)).unwrap();
        let p = obs.pixels().unwrap().clone();
        for i in 1..k {
            assert_eq!(
                p.frame(i),
                p.frame(0),
                "k={k}: reset repeats the first frame"
            );
        }
        let s = env.step(&[1.0]).unwrap();
        let q = s.observation.pixels().unwrap();
        assert_eq!(q.frame(k - 2), p.frame(k - 1), "k={k}: frames shift by one");
        assert_ne!(q.latest(), p.latest(), "k={k}: the newest frame is new");
    }
}

#[test]
fn bad_input_gets_clear_errors() {
    let err = DmcEnv::new(&DmcConfig::state("cartpole-balance"))
        .err()
        .unwrap();
    let msg = err.to_string();
    assert!(
        msg.contains("cartpole-balance")
            && msg.contains("cheetah-run")
            && msg.contains("ball-in-cup-catch"),
        "{msg}"
    );

    let mut env = DmcEnv::new(&DmcConfig::state("finger-spin")).unwrap();
    assert!(matches!(
        env.step(&[0.0, 0.0]),
        Err(EnvError::NeedsReset { .. })
    ));
    env.reset(Some(0)).unwrap();
    let msg = env.step(&[0.0]).unwrap_err().to_string();
    assert!(msg.contains("expects 2"), "{msg}");
    let msg = env.step(&[0.0, 1.5]).unwrap_err().to_string();
    assert!(
        msg.contains("action[1] = 1.5") && msg.contains("[-1, 1]"),
        "{msg}"
    );
    assert!(
        env.step(&[f32::NAN, 0.0]).is_err(),
        "NaN actions are rejected"
    );

    let bad = DmcConfig {
        frame_size: 120,
        ..DmcConfig::pixels("cartpole-swingup")
    };
    let msg = DmcEnv::new(&bad).err().unwrap().to_string();
    assert!(msg.contains("frame_size"), "{msg}");
    assert!(ActionRepeat::new(DmcEnv::new(&DmcConfig::state("cheetah-run")).unwrap(), 0).is_err());
    let state_env = DmcEnv::new(&DmcConfig::state("cheetah-run")).unwrap();
    assert!(
        FrameStack::new(state_env, 3).is_err(),
        "frame stacking needs pixels"
    );
}

#[test]
fn state_observations_have_dm_control_sizes() {
    // Lengths of dm_control's flattened observation dicts.
    for (task, dim) in [
        ("cartpole-swingup", 5),
        ("reacher-easy", 6),
        ("cheetah-run", 17),
        ("walker-walk", 24),
        ("finger-spin", 9),
        ("ball-in-cup-catch", 8),
    ] {
        let mut env = DmcEnv::new(&DmcConfig::state(task)).unwrap();
        assert_eq!(
            env.spec().observation,
            ObservationKind::State { dim },
            "{task}"
        );
        let obs = env.reset(Some(0)).unwrap();
        assert_eq!(obs.state().unwrap().len(), dim, "{task}");
    }
}

/// Test threads, and users' own, create, render and drop pixel envs at the same time:
/// a thread per task must get the frames one env alone gets while another thread opens
/// and closes renderers, and the process must not crash (CI once died of SIGSEGV with
/// several `dmc_parity` renderers in flight).
#[test]
fn envs_rendering_in_several_threads_at_once_get_the_frames_of_one_alone() {
    const ROUNDS: usize = 4;
    const STEPS: usize = 3;
    const OPENED_AND_CLOSED: usize = 30;
    let frames = |task: &str| {
        let mut env = DmcEnv::new(&DmcConfig::pixels(task)).unwrap();
        rollout(&mut env, 5, STEPS).0
    };
    let tasks = simoun_envs::dmc::TASKS.map(|t| t.name);
    let alone: Vec<Vec<u8>> = tasks.iter().copied().map(frames).collect();
    std::thread::scope(|scope| {
        for (task, want) in tasks.iter().zip(&alone) {
            scope.spawn(move || {
                for round in 0..ROUNDS {
                    assert!(
                        frames(task) == *want,
                        "{task}, round {round}: frames differ from one env alone"
                    );
                }
            });
        }
        scope.spawn(|| {
            for _ in 0..OPENED_AND_CLOSED {
                drop(DmcEnv::new(&DmcConfig::pixels("walker-walk")).unwrap());
            }
        });
    });
}
