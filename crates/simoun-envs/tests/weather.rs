//! The variable-weather wrapper on a real pixel task: seeded, varying across episodes
//! and within them, identical for identical seeds.

#![cfg(feature = "dmc")]

use simoun_envs::dmc::{DmcConfig, DmcEnv};
use simoun_envs::wrappers::{Weather, WeatherConfig};
use simoun_envs::{Env, Observation};

fn frame(obs: Observation) -> Vec<u8> {
    obs.pixels().expect("pixels").data.clone()
}

fn weather(seed: u64) -> Weather<DmcEnv> {
    let env = DmcEnv::new(&DmcConfig::pixels("cartpole-swingup")).unwrap();
    Weather::new(
        env,
        WeatherConfig {
            seed,
            ..WeatherConfig::default()
        },
    )
    .unwrap()
}

fn episode(env: &mut impl Env, seed: u64) -> Vec<Vec<u8>> {
    let mut frames = vec![frame(env.reset(Some(seed)).unwrap())];
    for _ in 0..5 {
        frames.push(frame(env.step(&[0.0]).unwrap().observation));
    }
    frames
}

fn differing(a: &[u8], b: &[u8]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

#[test]
fn the_same_seeds_give_the_same_weather() {
    let (mut a, mut b) = (weather(3), weather(3));
    assert_eq!(episode(&mut a, 11), episode(&mut b, 11));
}

#[test]
fn weather_changes_the_frames_across_and_within_episodes() {
    let mut plain = DmcEnv::new(&DmcConfig::pixels("cartpole-swingup")).unwrap();
    let raw = episode(&mut plain, 11);
    let mut env = weather(3);
    let first = episode(&mut env, 11);
    let n = raw[0].len();
    assert!(
        differing(&raw[0], &first[0]) > n / 10,
        "weather barely changed the frame"
    );
    // Several episodes: their first frames look different from each other.
    let starts: Vec<Vec<u8>> = (0..4)
        .map(|s| episode(&mut env, 20 + s)[0].clone())
        .collect();
    for i in 0..4 {
        for j in i + 1..4 {
            assert!(
                differing(&starts[i], &starts[j]) > n / 20,
                "episodes {i} and {j} look alike"
            );
        }
    }
    // Within an episode the weather drifts on top of the scene's own motion.
    let scene = differing(&raw[0], &raw[5]);
    let weathered = differing(&first[0], &first[5]);
    assert!(
        weathered > scene,
        "weather did not move: {weathered} vs scene {scene}"
    );
    // Another wrapper seed, another weather for the same episode seed.
    assert_ne!(episode(&mut weather(4), 11)[0], first[0]);
}
