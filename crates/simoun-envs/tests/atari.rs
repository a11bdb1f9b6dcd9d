//! Atari-100k through the real ale-py (feature `gym`): the protocol's frames, discrete
//! actions, seeded no-ops, life loss and reward clipping in training only.

#![cfg(feature = "gym")]

use simoun_envs::gym::{AtariConfig, AtariEnv, AtariRole, atari_game};
use simoun_envs::{ActionKind, Env};

fn breakout(role: AtariRole) -> AtariEnv {
    AtariEnv::new("atari-breakout", &AtariConfig::default(), role).expect("ale-py's Breakout")
}

#[test]
fn task_names_map_to_ale_games() {
    assert_eq!(atari_game("atari-breakout").as_deref(), Some("Breakout"));
    assert_eq!(atari_game("atari-hero").as_deref(), Some("Hero"));
    assert_eq!(atari_game("atari-ms-pacman").as_deref(), Some("MsPacman"));
    for bad in ["atari-", "breakout", "atari--pong", "atari-pong!"] {
        assert_eq!(atari_game(bad), None, "{bad}");
    }
}

#[test]
fn frames_are_84x84_grey_and_actions_are_the_minimal_set() {
    let mut env = breakout(AtariRole::Evaluation);
    let spec = env.spec().clone();
    assert_eq!(spec.action.kind, ActionKind::Discrete);
    assert_eq!(
        spec.action.dim, 4,
        "Breakout's minimal set: NOOP, FIRE, RIGHT, LEFT"
    );
    assert_eq!(spec.max_episode_steps, 27_000);
    let obs = env.reset(Some(1)).unwrap();
    let p = obs.pixels().unwrap();
    assert_eq!((p.height, p.width), (84, 84));
    let plane = 84 * 84;
    // Grey: the three channels are one.
    assert_eq!(p.data[..plane], p.data[plane..2 * plane]);
    assert_eq!(p.data[..plane], p.data[2 * plane..]);
    let again = env.reset(Some(1)).unwrap();
    assert_eq!(again, obs, "same seed, same no-ops, same frame");
    let hero = AtariEnv::new("atari-hero", &AtariConfig::default(), AtariRole::Evaluation).unwrap();
    assert_eq!(hero.spec().action.dim, 18);
}

/// Plays FIRE (serve), then moves left and right until `lives` lives are lost or the
/// episode ends; returns the rewards and discounts per step.
fn play(env: &mut AtariEnv, steps: usize) -> (Vec<f64>, Vec<f64>, bool) {
    env.reset(Some(3)).unwrap();
    let (mut rewards, mut discounts) = (Vec::new(), Vec::new());
    for t in 0..steps {
        let choice = match t % 40 {
            0 => 1,
            k if k < 20 => 2,
            _ => 3,
        };
        let o = env.act(&env.spec().action.one_hot(choice)).unwrap();
        rewards.push(o.reward);
        discounts.push(o.discount);
        if o.done() {
            return (rewards, discounts, o.terminated);
        }
    }
    (rewards, discounts, false)
}

#[test]
fn lost_lives_stop_bootstrapping_in_training_only() {
    let mut train = breakout(AtariRole::Training);
    let (rewards, discounts, terminated) = play(&mut train, 3000);
    assert!(terminated, "the game ended: all five lives lost");
    let lost = discounts.iter().filter(|&&d| d == 0.0).count();
    assert!(
        (4..=5).contains(&lost),
        "a zero discount at each lost life, got {lost}"
    );
    assert!(rewards.iter().all(|r| (-1.0..=1.0).contains(r)));
    let mut eval = breakout(AtariRole::Evaluation);
    let (raw, eval_discounts, _) = play(&mut eval, 3000);
    assert_eq!(raw.len(), rewards.len(), "the same game");
    assert_eq!(
        eval_discounts.iter().filter(|&&d| d == 0.0).count(),
        1,
        "evaluation: only the game's end"
    );
    assert!(raw.iter().sum::<f64>() >= rewards.iter().sum::<f64>());
}

#[test]
fn bad_settings_are_named_errors() {
    let sticky = AtariConfig {
        sticky_actions: 1.5,
        ..AtariConfig::default()
    };
    let err = AtariEnv::new("atari-breakout", &sticky, AtariRole::Training)
        .unwrap_err()
        .to_string();
    assert!(err.contains("atari.sticky_actions"), "{err}");
    let err = AtariEnv::new(
        "atari-nosuchgame",
        &AtariConfig::default(),
        AtariRole::Training,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("NoSuchgame") || err.contains("Nosuchgame"),
        "{err}"
    );
}
