//! DMControl-GB's colour and video modes on the real renderer: what the green screen keys,
//! what the backgrounds replace, and that seeds fix what an episode looks like.

use simoun_envs::dmc::{DmcConfig, DmcEnv, SceneColors};
use simoun_envs::video::Video;
use simoun_envs::wrappers::{HsvKey, VideoBackground};
use simoun_envs::{Env, Pixels};
use std::path::PathBuf;

fn env(task: &str, colors: SceneColors) -> DmcEnv {
    DmcEnv::new(&DmcConfig {
        colors,
        ..DmcConfig::pixels(task)
    })
    .unwrap()
}

fn pixel(p: &Pixels, i: usize) -> [u8; 3] {
    let plane = p.height * p.width;
    [p.data[i], p.data[plane + i], p.data[2 * plane + i]]
}

fn keyed(p: &Pixels) -> Vec<bool> {
    (0..p.height * p.width)
        .map(|i| {
            let [r, g, b] = pixel(p, i);
            HsvKey::DMCGB.matches(r, g, b)
        })
        .collect()
}

fn first_frame(e: &mut impl Env, seed: u64) -> Pixels {
    e.reset(Some(seed)).unwrap().pixels().unwrap().clone()
}

/// Two clips of flat colours far from the key, one colour per frame, as a user's video
/// folder holds them.
fn clip_dir(name: &str) -> (PathBuf, Vec<PathBuf>) {
    let dir =
        std::env::temp_dir().join(format!("simoun-distraction-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut paths = Vec::new();
    for v in 0..2u8 {
        let frames = (0..8u8)
            .map(|t| [200 + 5 * v, 20 + 10 * t, 180 - 60 * v].repeat(32 * 32))
            .collect();
        let clip = Video {
            width: 32,
            height: 32,
            frames,
        };
        let path = dir.join(format!("video{v}.mp4"));
        clip.write_mp4(&path, 25).unwrap();
        paths.push(path);
    }
    (dir, paths)
}

#[test]
fn video_modes_replace_the_green_screen_and_nothing_else() {
    let (dir, clips) = clip_dir("modes");
    let seed = 11;
    for task in ["walker-walk", "cartpole-swingup"] {
        let plain = first_frame(&mut env(task, SceneColors::Dmc), seed);
        let easy_raw = first_frame(
            &mut env(task, SceneColors::GreenScreen { floor: false }),
            seed,
        );
        let hard_raw = first_frame(
            &mut env(task, SceneColors::GreenScreen { floor: true }),
            seed,
        );
        let n = plain.height * plain.width;
        let count = |m: &[bool]| m.iter().filter(|&&k| k).count();
        let (plain_k, easy_k, hard_k) = (keyed(&plain), keyed(&easy_raw), keyed(&hard_raw));
        assert!(
            count(&plain_k) < n / 200,
            "{task}: dm_control's colours are not in the key"
        );
        assert!(
            count(&easy_k) > n / 5,
            "{task}: the green sky is keyed ({} px)",
            count(&easy_k)
        );
        // The sky is keyed in both modes; the floor only in video-hard.
        assert!(easy_k.iter().zip(&hard_k).all(|(e, h)| !e || *h), "{task}");
        let floor: Vec<bool> = easy_k.iter().zip(&hard_k).map(|(e, h)| *h && !e).collect();
        if task == "walker-walk" {
            assert!(
                count(&floor) > n / 10,
                "walker's floor is keyed in video-hard ({} px)",
                count(&floor)
            );
        }
        // The agent (dm_control's `self` orange, hue 20-40 degrees) is never keyed.
        let agent: Vec<bool> = (0..n)
            .map(|i| {
                let [r, g, b] = pixel(&plain, i);
                r > g && g > b && r as i32 - b as i32 > 60
            })
            .collect();
        assert!(count(&agent) > 30, "{task}: the agent is in view");
        assert!(
            agent.iter().zip(&hard_k).all(|(a, k)| !a || !k),
            "{task}: agent keyed"
        );

        for (floor_too, raw, mask) in [(false, &easy_raw, &easy_k), (true, &hard_raw, &hard_k)] {
            let mut wrapped = VideoBackground::new(
                env(task, SceneColors::GreenScreen { floor: floor_too }),
                clips.clone(),
                seed,
            )
            .unwrap();
            let obs = first_frame(&mut wrapped, seed);
            let clip =
                Video::read_mp4_resized(&clips[wrapped.clip().unwrap()], obs.height, obs.width)
                    .unwrap();
            for (i, &in_key) in mask.iter().enumerate() {
                let got = pixel(&obs, i);
                if in_key {
                    assert_eq!(
                        &got[..],
                        &clip.frames[0][i * 3..i * 3 + 3],
                        "{task} px {i}: background"
                    );
                } else {
                    assert_eq!(
                        got,
                        pixel(raw, i),
                        "{task} px {i}: untouched outside the key"
                    );
                }
            }
            // The clip advances one frame per step.
            let o1 = wrapped
                .step(&vec![0.0; wrapped.spec().action.dim])
                .unwrap()
                .observation;
            let sky = (0..n).find(|&i| easy_k[i] && mask[i]).unwrap();
            assert_eq!(
                &pixel(o1.pixels().unwrap(), sky)[..],
                &clip.frames[1][sky * 3..sky * 3 + 3]
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn same_seeds_give_the_same_frames_and_resets_move_through_the_clips() {
    let (dir, clips) = clip_dir("seeds");
    let make = |seed| {
        VideoBackground::new(
            env("cartpole-swingup", SceneColors::GreenScreen { floor: true }),
            clips.clone(),
            seed,
        )
        .unwrap()
    };
    let rollout = |e: &mut VideoBackground<DmcEnv>, reset_seed| {
        let mut frames = e
            .reset(Some(reset_seed))
            .unwrap()
            .pixels()
            .unwrap()
            .data
            .clone();
        for t in 0..5 {
            let a = [((t as f32) * 0.7).sin()];
            frames.extend(
                e.step(&a)
                    .unwrap()
                    .observation
                    .pixels()
                    .unwrap()
                    .data
                    .clone(),
            );
        }
        (e.clip().unwrap(), frames)
    };
    let (mut a, mut b) = (make(3), make(3));
    assert_eq!(rollout(&mut a, 100), rollout(&mut b, 100));
    // Consecutive reset seeds take the next clip.
    let (c0, _) = rollout(&mut a, 100);
    let (c1, _) = rollout(&mut a, 101);
    assert_eq!(c1, (c0 + 1) % clips.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn colour_modes_change_colours_between_episodes_not_within_one() {
    for hard in [false, true] {
        let mut e = env("cartpole-swingup", SceneColors::Random { hard, seed: 5 });
        let sky = |p: &Pixels| pixel(p, 2 * p.width + p.width / 2);
        let mut skies = Vec::new();
        for reset_seed in 0..4u64 {
            let first = first_frame(&mut e, reset_seed);
            let s = sky(&first);
            for _ in 0..4 {
                let o = e.step(&[0.5]).unwrap().observation;
                assert_eq!(
                    sky(o.pixels().unwrap()),
                    s,
                    "hard={hard}: colours stay within an episode"
                );
            }
            skies.push(s);
        }
        let distinct = skies.iter().collect::<std::collections::HashSet<_>>().len();
        assert!(
            distinct >= 3,
            "hard={hard}: colours change between episodes: {skies:?}"
        );
        // The same reset seed gives the same colours (and frame) again.
        let again = first_frame(&mut e, 2);
        assert_eq!(sky(&again), skies[2]);
        let mut other = env("cartpole-swingup", SceneColors::Random { hard, seed: 5 });
        assert_eq!(first_frame(&mut other, 2).data, again.data);
    }
    // dm_control's colours are not among the easy ones' sky by accident: the default sky
    // differs from at least one easy episode.
    let plain = first_frame(&mut env("cartpole-swingup", SceneColors::Dmc), 0);
    let easy = first_frame(
        &mut env(
            "cartpole-swingup",
            SceneColors::Random {
                hard: false,
                seed: 5,
            },
        ),
        0,
    );
    assert_ne!(plain.data, easy.data);
}

#[test]
fn state_envs_refuse_colour_modes() {
    let err = DmcEnv::new(&DmcConfig {
        colors: SceneColors::GreenScreen { floor: false },
        ..DmcConfig::state("cartpole-swingup")
    })
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("pixel"), "{err}");
}
