//! The generic gymnasium adapter on a Discrete-action env (gymnasium's CartPole-v1,
//! rendered): argmax actions, terminated kept apart from truncated, seeding.

#![cfg(feature = "gym")]

use simoun_envs::gym::{FrameSource, GymConfig, GymEnv, ImageLayout};
use simoun_envs::{Env, EnvError};

fn cartpole(max_episode_steps: usize) -> GymEnv {
    GymEnv::new(GymConfig {
        name: "cartpole-v1".into(),
        id: "CartPole-v1".into(),
        imports: vec![],
        kwargs: serde_json::json!({"render_mode": "rgb_array"}),
        frames: FrameSource::Render,
        layout: ImageLayout::Hwc,
        height: 400,
        width: 600,
        max_episode_steps,
        allow_blank_frames: false,
    })
    .expect("gymnasium's CartPole through the bridge")
}

/// Always pushing right (choice 1 of Discrete(2)) tips the pole over quickly.
fn episode(env: &mut GymEnv, seed: u64) -> (usize, bool, bool, Vec<u8>) {
    env.reset(Some(seed)).unwrap();
    for t in 1..=500 {
        let o = env.act(&[0.0, 1.0]).unwrap();
        if o.done() {
            let frame = env.observe().unwrap().pixels().unwrap().data.clone();
            return (t, o.terminated, o.truncated, frame);
        }
    }
    panic!("pushing right for 500 steps never ended the episode");
}

#[test]
fn discrete_actions_terminate_and_truncate_apart_and_seeds_repeat() {
    let mut env = cartpole(0);
    assert_eq!(
        env.spec().action,
        simoun_envs::ActionSpec::discrete(2),
        "Discrete(2) is two one-hot values, argmax picks"
    );
    env.reset(Some(0)).unwrap();
    assert!(
        matches!(
            env.act(&[-1.0, 1.0]),
            Err(EnvError::ActionOutOfBounds { .. })
        ),
        "one-hot values lie in [0, 1]"
    );
    let (len, terminated, truncated, frame) = episode(&mut env, 5);
    assert!(
        terminated && !truncated,
        "the pole fell: terminated, not truncated"
    );
    assert!(len < 100, "always right falls fast, took {len}");
    assert_eq!(
        episode(&mut env, 5),
        (len, terminated, truncated, frame.clone())
    );
    assert!(matches!(
        env.act(&[0.0, 1.0]),
        Err(EnvError::NeedsReset { .. })
    ));

    // Our own limit truncates (and is not a termination).
    let mut short = cartpole(3);
    short.reset(Some(5)).unwrap();
    let outcomes: Vec<_> = (0..3).map(|_| short.act(&[1.0, 0.0]).unwrap()).collect();
    assert!(outcomes[2].truncated && !outcomes[2].terminated);
    assert!(!outcomes[0].done() && !outcomes[1].done());
    assert_eq!(outcomes[2].discount, 1.0);
}
