//! H.264 MP4 decoding against clips this test encodes with a real encoder (OpenH264), and
//! the stand-in video set made from scikit-image's photographs.

#![cfg(feature = "video")]

use simoun_envs::video::{Video, standin_photos_dir, write_standin_set};
use std::path::PathBuf;

/// A clip whose frame `t` has four flat quadrants with colours set by `t`.
fn known_clip(frames: usize, width: usize, height: usize) -> Video {
    let colour = |t: usize, q: usize| -> [u8; 3] {
        let v = (t * 23 + q * 61) % 200 + 30;
        [v as u8, (255 - v) as u8, ((v * 3) % 200 + 20) as u8]
    };
    let frames = (0..frames)
        .map(|t| {
            let mut f = Vec::with_capacity(width * height * 3);
            for y in 0..height {
                for x in 0..width {
                    let q = (y >= height / 2) as usize * 2 + (x >= width / 2) as usize;
                    f.extend_from_slice(&colour(t, q));
                }
            }
            f
        })
        .collect();
    Video {
        width,
        height,
        frames,
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("simoun-video-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn decoder_returns_the_frames_an_encoder_wrote() {
    let dir = temp_dir("known");
    let path = dir.join("known.mp4");
    let clip = known_clip(24, 96, 64);
    clip.write_mp4(&path, 25).unwrap();
    let decoded = Video::read_mp4(&path).unwrap();
    assert_eq!(
        decoded.frames.len(),
        24,
        "one decoded frame per encoded frame"
    );
    assert_eq!((decoded.width, decoded.height), (96, 64));
    // Lossy codec: compare the middle of each quadrant (away from block edges), per frame,
    // so that a reordered, repeated or colour-swapped frame fails.
    for (t, (want, got)) in clip.frames.iter().zip(&decoded.frames).enumerate() {
        for (qx, qy) in [(24, 16), (72, 16), (24, 48), (72, 48)] {
            let i = (qy * 96 + qx) * 3;
            for c in 0..3 {
                let (w, g) = (want[i + c] as i32, got[i + c] as i32);
                assert!(
                    (w - g).abs() <= 6,
                    "frame {t} pixel ({qx},{qy}) channel {c}: wrote {w}, decoded {g}"
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unreadable_videos_are_errors_naming_the_file() {
    let dir = temp_dir("bad");
    let path = dir.join("not-a-video.mp4");
    std::fs::write(&path, b"this is not an mp4 file").unwrap();
    let err = Video::read_mp4(&path).unwrap_err().to_string();
    assert!(err.contains("not-a-video.mp4"), "{err}");
    let err = Video::read_mp4(&dir.join("missing.mp4"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.mp4"), "{err}");
    let odd = known_clip(2, 15, 16);
    assert!(odd.write_mp4(&dir.join("odd.mp4"), 25).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

fn skimage_data() -> PathBuf {
    standin_photos_dir().unwrap()
}

#[test]
fn the_stand_in_set_is_moving_natural_content_in_the_benchmark_layout() {
    let dir = temp_dir("standin");
    let set = write_standin_set(&skimage_data(), &dir).unwrap();
    assert_eq!((set.easy, set.hard), (10, 100));
    for (sub, n) in [("video_easy", 10), ("video_hard", 100)] {
        for i in [0, n - 1] {
            let clip = Video::read_mp4(&dir.join(sub).join(format!("video{i}.mp4"))).unwrap();
            assert!(clip.width >= 100 && clip.height >= 100);
            assert!(clip.frames.len() >= 50);
            // Moving: frames differ over time.
            let (a, b) = (&clip.frames[0], &clip.frames[clip.frames.len() / 4]);
            let moved = a
                .iter()
                .zip(b)
                .filter(|(x, y)| x.abs_diff(**y) > 20)
                .count();
            assert!(
                moved > a.len() / 20,
                "{sub}/video{i} barely moves ({moved} bytes)"
            );
            // Natural, not noise: horizontally adjacent pixels are close far more often
            // than those of uniform noise would be (about 12%).
            let close = a
                .chunks_exact(3)
                .zip(a.chunks_exact(3).skip(1))
                .filter(|(p, q)| p[0].abs_diff(q[0]) < 16)
                .count();
            assert!(close * 2 > a.len() / 3, "{sub}/video{i} looks like noise");
        }
    }
    // Deterministic: writing again gives the same files.
    let again = temp_dir("standin-again");
    write_standin_set(&skimage_data(), &again).unwrap();
    for f in ["video_easy/video3.mp4", "video_hard/video57.mp4"] {
        assert_eq!(
            std::fs::read(dir.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap()
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&again).unwrap();
}
