//! DrawerWorld through the real Meta-World (feature `gym`): frames, seeding, textures, the
//! success measure under a scripted controller, and bad settings.

#![cfg(feature = "gym")]

use simoun_envs::gym::{DrawerConfig, DrawerEnv, TableTexture};
use simoun_envs::{Env, EnvError};
use std::sync::{Mutex, MutexGuard};

/// One test at a time drives Meta-World's renderer (its GL contexts are per thread).
static RENDERER: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    RENDERER.lock().unwrap_or_else(|e| e.into_inner())
}

fn drawer(task: &str, texture: TableTexture) -> DrawerEnv {
    let config = DrawerConfig {
        texture,
        ..DrawerConfig::default()
    };
    DrawerEnv::new(task, &config).expect("Meta-World through the bridge")
}

fn frame(env: &mut DrawerEnv) -> Vec<u8> {
    env.observe().unwrap().pixels().unwrap().data.clone()
}

#[test]
fn frames_are_upright_seeded_and_differ_between_drawer_positions() {
    let _turn = serial();
    let mut env = drawer("drawer-open", TableTexture::Grid);
    let first = env.reset(Some(3)).unwrap();
    let p = first.pixels().unwrap();
    assert_eq!((p.height, p.width, p.data.len()), (84, 84, 3 * 84 * 84));
    let a = p.data.clone();
    let state_a = env.state().unwrap();
    assert_eq!(state_a.len(), 39, "Meta-World's observation");
    env.reset(Some(3)).unwrap();
    assert_eq!(frame(&mut env), a, "same seed, same frame");
    assert_eq!(env.state().unwrap(), state_a);
    env.reset(Some(4)).unwrap();
    let state_b = env.state().unwrap();
    assert_ne!(
        state_a[4..7],
        state_b[4..7],
        "the drawer moved with the seed"
    );
    assert_ne!(frame(&mut env), a);
    // Upright: the grey room is above the table, so the top rows are one flat colour
    // and the bottom rows (table, texture) are not.
    let row_spread = |row: usize| {
        let r = &a[row * 84..(row + 1) * 84];
        r.iter().max().unwrap() - r.iter().min().unwrap()
    };
    assert!(row_spread(1) < 40, "top row spread {}", row_spread(1));
    assert!(row_spread(75) > 60, "bottom row spread {}", row_spread(75));
}

#[test]
fn each_texture_changes_the_table_and_leaves_the_room() {
    let _turn = serial();
    let frames: Vec<Vec<u8>> = TableTexture::ALL
        .iter()
        .map(|&t| {
            let mut env = drawer("drawer-close", t);
            env.reset(Some(1)).unwrap();
            frame(&mut env)
        })
        .collect();
    let plane = 84 * 84;
    for (i, f) in frames.iter().enumerate() {
        for (j, g) in frames.iter().enumerate().skip(i + 1) {
            // The table fills the lower part of the corner view.
            let table_changed = (60 * 84..plane)
                .filter(|&k| (0..3).any(|c| f[c * plane + k] != g[c * plane + k]))
                .count();
            assert!(
                table_changed > 84 * 24 / 3,
                "{:?} and {:?}: only {table_changed} table pixels differ",
                TableTexture::ALL[i],
                TableTexture::ALL[j]
            );
            // The room above the robot's reach does not.
            for c in 0..3 {
                assert_eq!(
                    f[c * plane..c * plane + 84 * 4],
                    g[c * plane..c * plane + 84 * 4],
                    "the room's top rows changed with the texture"
                );
            }
        }
    }
}

#[test]
fn a_texture_image_file_replaces_the_named_texture() {
    let _turn = serial();
    // Meta-World's own file behind `metal`, given as a path, gives the same frames.
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../.venv/lib/python3.11/site-packages/metaworld/assets/textures/metal.png");
    let config = DrawerConfig {
        texture: TableTexture::Grid,
        texture_image: Some(file),
        ..DrawerConfig::default()
    };
    let mut from_file = DrawerEnv::new("drawer-open", &config).unwrap();
    from_file.reset(Some(2)).unwrap();
    let mut named = drawer("drawer-open", TableTexture::Metal);
    named.reset(Some(2)).unwrap();
    assert_eq!(frame(&mut from_file), frame(&mut named));
}

/// A scripted controller for `drawer-open` that reads the state: hover above the handle,
/// go down to it, then pull towards the robot (-y). Actions in [-1, 1].
fn pull_open(state: &[f64]) -> [f32; 4] {
    let hand = [state[0], state[1], state[2]];
    let handle = [state[4], state[5], state[6] - 0.02];
    let xy_far = ((hand[0] - handle[0]).powi(2) + (hand[1] - handle[1]).powi(2)).sqrt() > 0.06;
    let (target, gain) = if xy_far {
        ([handle[0], handle[1], handle[2] + 0.3], 4.0)
    } else if (hand[2] - handle[2]).abs() > 0.04 {
        (handle, 4.0)
    } else {
        ([handle[0], handle[1] - 0.06, handle[2]], 50.0)
    };
    let towards = |i: usize| (((target[i] - hand[i]) * gain) as f32).clamp(-1.0, 1.0);
    [towards(0), towards(1), towards(2), -1.0]
}

#[test]
fn success_is_measured_per_episode() {
    let _turn = serial();
    let mut env = drawer("drawer-open", TableTexture::Grid);
    env.reset(Some(5)).unwrap();
    for _ in 0..150 {
        let a = pull_open(&env.state().unwrap());
        env.act(&a).unwrap();
        if env.success() {
            break;
        }
    }
    assert!(env.success(), "the scripted pull opened the drawer");
    assert_eq!(env.episode_measures(), vec![("success_pct", 100.0)]);
    // A new episode starts unsuccessful, and standing still does not open the drawer.
    env.reset(Some(5)).unwrap();
    assert_eq!(env.episode_measures(), vec![("success_pct", 0.0)]);
    for _ in 0..30 {
        env.act(&[0.0, 0.0, 0.0, 0.0]).unwrap();
    }
    assert!(!env.success());
}

#[test]
fn episodes_are_cut_at_the_configured_length() {
    let _turn = serial();
    let config = DrawerConfig {
        episode_steps: 5,
        ..DrawerConfig::default()
    };
    let mut env = DrawerEnv::new("drawer-close", &config).unwrap();
    env.reset(Some(0)).unwrap();
    let outcomes: Vec<_> = (0..5).map(|_| env.act(&[0.0; 4]).unwrap()).collect();
    assert!(outcomes[..4].iter().all(|o| !o.done()));
    assert!(outcomes[4].truncated && !outcomes[4].terminated);
    assert!(matches!(
        env.act(&[0.0; 4]),
        Err(EnvError::NeedsReset { .. })
    ));
}

#[test]
fn bad_settings_are_named_errors() {
    let _turn = serial();
    let long = DrawerConfig {
        episode_steps: 501,
        ..DrawerConfig::default()
    };
    let err = DrawerEnv::new("drawer-open", &long)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("drawer.episode_steps") && err.contains("500"),
        "{err}"
    );
    let missing = DrawerConfig {
        texture_image: Some("/no/such/texture.png".into()),
        ..DrawerConfig::default()
    };
    let err = DrawerEnv::new("drawer-open", &missing)
        .unwrap_err()
        .to_string();
    assert!(err.contains("/no/such/texture.png"), "{err}");
    let err = DrawerEnv::new("drawer-slam", &DrawerConfig::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("drawer-open, drawer-close"), "{err}");
}
