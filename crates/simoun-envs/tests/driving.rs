//! The driving task through the real highway-env (feature `gym`): frames, seeding, Eq. 1,
//! collisions, truncation, and the bridge's errors.

#![cfg(feature = "gym")]

use simoun_envs::gym::{DrivingConfig, DrivingEnv, FrameSource, GymConfig, GymEnv, ImageLayout};
use simoun_envs::{Env, EnvError, Observation, Outcome};
use std::sync::{Mutex, MutexGuard};

fn frame(obs: &Observation) -> Vec<u8> {
    obs.pixels().expect("pixels").data.clone()
}

/// pygame (highway-env's renderer) is not thread-safe: the tests take turns.
static PYGAME: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    PYGAME.lock().unwrap_or_else(|e| e.into_inner())
}

fn driving() -> DrivingEnv {
    DrivingEnv::new(DrivingConfig::default()).expect("highway-env through the bridge")
}

#[test]
fn frames_are_wide_not_blank_and_change_when_the_car_moves() {
    let _turn = serial();
    let mut env = driving();
    let first = env.reset(Some(1)).unwrap();
    let p = first.pixels().unwrap();
    assert_eq!((p.height, p.width, p.data.len()), (84, 252, 3 * 84 * 252));
    let distinct: std::collections::BTreeSet<u8> = p.data.iter().copied().collect();
    assert!(
        distinct.len() >= 4,
        "road, lanes and cars, got only {distinct:?}"
    );
    let x0 = env.ego().position[0];
    let mut last = Vec::new();
    for _ in 0..10 {
        env.act(&[1.0, 0.0]).unwrap();
        last = frame(&env.observe().unwrap());
    }
    assert!(env.ego().position[0] > x0 + 10.0, "the car drove forward");
    let changed = last.iter().zip(&p.data).filter(|(a, b)| a != b).count();
    assert!(
        changed > last.len() / 100,
        "only {changed} bytes changed after driving 10 steps"
    );
}

fn rollout(env: &mut DrivingEnv, seed: u64, steps: usize) -> (Vec<f64>, Vec<u8>) {
    env.reset(Some(seed)).unwrap();
    let mut rewards = Vec::new();
    for t in 0..steps {
        let a = [
            ((t % 7) as f32 / 3.5) - 1.0,
            0.2 * ((t % 5) as f32 / 2.5 - 1.0),
        ];
        let o = env.act(&a).unwrap();
        rewards.push(o.reward);
        if o.done() {
            break;
        }
    }
    (rewards, frame(&env.observe().unwrap()))
}

#[test]
fn the_same_seed_gives_the_same_episode() {
    let _turn = serial();
    let mut env = driving();
    let (r1, f1) = rollout(&mut env, 7, 30);
    let (r2, f2) = rollout(&mut env, 7, 30);
    assert_eq!(r1, r2);
    assert_eq!(f1, f2);
    // The ego's own motion does not depend on the seed; the traffic does.
    let first7 = frame(&env.reset(Some(7)).unwrap());
    let first8 = frame(&env.reset(Some(8)).unwrap());
    assert_ne!(first7, first8, "another seed, another traffic");
}

#[test]
fn the_reward_is_eq1_of_the_ego_state() {
    let _turn = serial();
    let mut env = driving();
    env.reset(Some(3)).unwrap();
    let dt = 1.0 / 5.0;
    for t in 0..40 {
        let steer = 0.3 * ((t as f32) * 0.7).sin();
        let o = env.act(&[0.5, steer]).unwrap();
        let ego = env.read_ego().unwrap();
        let progress = (ego.velocity[0] * ego.lane_direction[0]
            + ego.velocity[1] * ego.lane_direction[1])
            * dt;
        let crash = if ego.crashed {
            1e-4 * 1500.0 * ego.speed
        } else {
            0.0
        };
        let want = progress - crash - f64::from(steer.abs());
        assert!(
            (o.reward - want).abs() < 1e-6,
            "step {t}: {} vs {want}",
            o.reward
        );
        if o.done() {
            break;
        }
    }
}

#[test]
fn a_collision_is_penalised_and_ends_the_episode() {
    let _turn = serial();
    let mut env = driving();
    // Full throttle into the traffic ahead until something is hit.
    let steer = 0.05;
    for seed in 0..6 {
        env.reset(Some(seed)).unwrap();
        for _ in 0..400 {
            let o: Outcome = env
                .act(&[1.0, if env.ego().speed > 0.0 { 0.0 } else { steer }])
                .unwrap();
            if o.terminated {
                let ego = env.ego();
                assert!(ego.crashed, "terminated without a crash");
                let config = env.config();
                let progress = (ego.velocity[0] * ego.lane_direction[0]
                    + ego.velocity[1] * ego.lane_direction[1])
                    * config.dt();
                let penalty = progress - o.reward;
                assert!(
                    (penalty - 1e-4 * 1500.0 * ego.speed).abs() < 1e-6 && penalty > 0.0,
                    "crash penalty {penalty} at speed {}",
                    ego.speed
                );
                assert_eq!(o.discount, 0.0);
                return;
            }
        }
    }
    panic!("no collision in 6 episodes of full throttle");
}

#[test]
fn episodes_are_truncated_at_1000_steps() {
    let _turn = serial();
    // One other car and a slow, steady ego: nothing to crash into for 1000 steps.
    let config = DrivingConfig {
        vehicles: 1,
        ..DrivingConfig::default()
    };
    let mut env = DrivingEnv::new(config).unwrap();
    for seed in 0..5 {
        env.reset(Some(100 + seed)).unwrap();
        for t in 1..=1000 {
            let thrust = (-0.2 * (env.ego().speed - 5.0)).clamp(-1.0, 1.0) as f32;
            let o = env.act(&[thrust, 0.0]).unwrap();
            if o.terminated {
                assert!(env.ego().crashed);
                break;
            }
            assert_eq!(o.truncated, t == 1000, "truncated flag at step {t}");
            if t == 1000 {
                assert!(matches!(
                    env.act(&[0.0, 0.0]),
                    Err(EnvError::NeedsReset { .. })
                ));
                return;
            }
        }
    }
    panic!("every episode crashed before 1000 steps");
}

fn gym(id: &str, imports: &[&str], kwargs: serde_json::Value) -> Result<GymEnv, EnvError> {
    GymEnv::new(GymConfig {
        name: "test".into(),
        id: id.into(),
        imports: imports.iter().map(|s| s.to_string()).collect(),
        kwargs,
        frames: FrameSource::Render,
        layout: ImageLayout::Hwc,
        height: 84,
        width: 252,
        max_episode_steps: 0,
        allow_blank_frames: false,
    })
}

#[test]
fn errors_say_what_happened() {
    let _turn = serial();
    match gym("no-such-env-v0", &["highway_env"], serde_json::json!({})) {
        Err(EnvError::Python { hint, error, .. }) => {
            assert!(hint.contains("not registered"), "{hint}");
            assert!(error.contains("no-such-env"), "{error}");
        }
        other => panic!("expected a Python error, got {other:?}"),
    }
    match gym(
        "highway-fast-v0",
        &["no_such_package"],
        serde_json::json!({}),
    ) {
        Err(EnvError::Python { hint, .. }) => assert!(hint.contains("missing"), "{hint}"),
        other => panic!("expected a Python error, got {other:?}"),
    }
    // An exception raised inside the environment carries its traceback.
    let kwargs = serde_json::json!({"render_mode": "rgb_array", "config": {"lanes_count": "four"}});
    let err = gym("highway-fast-v0", &["highway_env"], kwargs).and_then(|mut e| e.reset(Some(0)));
    match err {
        Err(EnvError::Python { error, .. }) => assert!(error.contains("Traceback"), "{error}"),
        other => panic!("expected a Python error, got {other:?}"),
    }
    // A frame of the wrong size is refused with both sizes named.
    let kwargs = serde_json::json!({"render_mode": "rgb_array", "config": {"screen_width": 100, "screen_height": 50}});
    match gym("highway-fast-v0", &["highway_env"], kwargs).and_then(|mut e| e.reset(Some(0))) {
        Err(EnvError::Gym { reason, .. }) => assert!(reason.contains("84x252"), "{reason}"),
        other => panic!("expected a frame-shape error, got {other:?}"),
    }
}

/// Table 2's measures: distance and crash intensity are the sums of Eq. 1's terms over
/// the episode's steps, steer and brake the mean |steer| and brake in % of full scale;
/// a reset starts them afresh.
#[test]
fn episode_measures_sum_the_steps_of_the_episode() {
    let _turn = serial();
    let mut env = driving();
    env.reset(Some(3)).unwrap();
    let (mut distance, mut impulse) = (0.0, 0.0);
    let actions = [[-0.5f32, 0.4], [0.8, -0.2], [0.3, 0.0], [-1.0, 0.6]];
    for t in 0..20 {
        env.act(&actions[t % 4]).unwrap();
        distance += env.config().progress(&env.ego());
        impulse += env.config().impulse(&env.ego());
    }
    let named: std::collections::BTreeMap<&str, f64> = env.episode_measures().into_iter().collect();
    assert!((named["distance_m"] - distance).abs() < 1e-9);
    assert!(
        distance.abs() > 0.1,
        "the car moved along the road: {distance}"
    );
    assert!((named["crash_intensity"] - impulse).abs() < 1e-9);
    // |steer|: 0.4, 0.2, 0, 0.6 -> 30 %; brake: 0.5, 0, 0, 1 -> 37.5 %.
    assert!((named["steer_pct"] - 30.0).abs() < 1e-4, "{named:?}");
    assert!((named["brake_pct"] - 37.5).abs() < 1e-4, "{named:?}");
    env.reset(Some(4)).unwrap();
    assert!(env.episode_measures().iter().all(|(_, v)| *v == 0.0));
}
