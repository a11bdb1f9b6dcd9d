//! DMControl-GB's video backgrounds: every pixel of the green screen is replaced by the
//! current frame of a background clip.
//!
//! Use it over an env whose scene is keyed green (a DMC task made with
//! [`SceneColors::GreenScreen`](crate::dmc::SceneColors)), outside the action repeat, so
//! that the clip advances one frame per agent step as in DMControl-GB. Each reset moves to
//! the next clip: the clip index is the reset seed (its count when reset without one) plus
//! an offset drawn from the wrapper's seed, so training and evaluation episodes with the
//! same reset seeds see the same clips whatever ran before.

use crate::video::Video;
use crate::{Env, EnvError, EnvSpec, Observation, Outcome, Pixels};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// The pixels DMControl-GB keys out, in its units: hue in degrees, saturation and value
/// in 0-255 (inclusive bounds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HsvKey {
    /// Hue range, degrees.
    pub hue: [f32; 2],
    /// Saturation range, 0-255.
    pub saturation: [f32; 2],
    /// Value range, 0-255.
    pub value: [f32; 2],
}

impl HsvKey {
    /// DMControl-GB's key: H 100-185, S 80-255, V 70-255.
    pub const DMCGB: Self = Self {
        hue: [100.0, 185.0],
        saturation: [80.0, 255.0],
        value: [70.0, 255.0],
    };

    /// True when the RGB pixel lies inside the key.
    pub fn matches(&self, r: u8, g: u8, b: u8) -> bool {
        let (h, s, v) = hsv(r, g, b);
        let inside = |x: f32, [lo, hi]: [f32; 2]| lo <= x && x <= hi;
        inside(h, self.hue) && inside(s, self.saturation) && inside(v, self.value)
    }
}

/// Python's `colorsys.rgb_to_hsv` in DMControl-GB's units (H degrees, S and V 0-255).
fn hsv(r: u8, g: u8, b: u8) -> (f32, f32, f32) {
    let (r, g, b) = (r as f32 / 255.0, g as f32 / 255.0, b as f32 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    if max == min {
        return (0.0, 0.0, max * 255.0);
    }
    let d = max - min;
    let (rc, gc, bc) = ((max - r) / d, (max - g) / d, (max - b) / d);
    let h = if r == max {
        bc - gc
    } else if g == max {
        2.0 + rc - bc
    } else {
        4.0 + gc - rc
    };
    (
        (h / 6.0).rem_euclid(1.0) * 360.0,
        d / max * 255.0,
        max * 255.0,
    )
}

/// Replaces the keyed pixels of `frame` (one CHW RGB frame) by those of `background`
/// (HWC, the frame's size); returns how many were replaced.
pub fn composite(frame: &mut Pixels, background: &[u8], key: &HsvKey) -> usize {
    let plane = frame.height * frame.width;
    debug_assert_eq!(background.len(), plane * 3);
    let mut replaced = 0;
    for f in 0..frame.frames {
        let data = &mut frame.data[f * 3 * plane..(f + 1) * 3 * plane];
        for i in 0..plane {
            if key.matches(data[i], data[plane + i], data[2 * plane + i]) {
                for c in 0..3 {
                    data[c * plane + i] = background[i * 3 + c];
                }
                replaced += 1;
            }
        }
    }
    replaced
}

/// The clips `dir/video0.mp4 .. dir/video{count-1}.mp4`, DMControl-GB's layout; an error
/// names the first missing one.
pub fn clip_paths(dir: &Path, count: usize) -> Result<Vec<PathBuf>, EnvError> {
    let paths: Vec<PathBuf> = (0..count)
        .map(|i| dir.join(format!("video{i}.mp4")))
        .collect();
    if let Some(missing) = paths.iter().find(|p| !p.is_file()) {
        return Err(EnvError::Video {
            path: missing.clone(),
            reason: format!(
                "missing: {} should hold video0.mp4 .. video{}.mp4 (DMControl-GB's data/{} folder, or leave distraction.videos unset for the stand-in set)",
                dir.display(),
                count - 1,
                dir.file_name()
                    .map(|n| n.to_string_lossy())
                    .unwrap_or_default()
            ),
        });
    }
    Ok(paths)
}

/// Composites background clips into the green screen of the wrapped env's frames.
pub struct VideoBackground<E> {
    inner: E,
    clips: Vec<PathBuf>,
    offset: u64,
    resets: u64,
    loaded: Option<(usize, Video)>,
    frame: usize,
}

impl<E: Env> VideoBackground<E> {
    /// Wraps `inner` (pixel observations) with the clips `clips`, in order, and the
    /// stream `seed` (the run seed).
    pub fn new(inner: E, clips: Vec<PathBuf>, seed: u64) -> Result<Self, EnvError> {
        if !matches!(
            inner.spec().observation,
            crate::ObservationKind::Pixels { channels: 3, .. }
        ) {
            return Err(EnvError::InvalidOption {
                option: "distraction",
                reason: "video backgrounds need RGB pixel observations (wrap them before the optical flow)".into(),
            });
        }
        if clips.is_empty() {
            return Err(EnvError::InvalidOption {
                option: "distraction.videos",
                reason: "no background clips".into(),
            });
        }
        let offset = StdRng::seed_from_u64(seed ^ 0x5649_4445_4F00_0000).random::<u64>();
        Ok(Self {
            inner,
            clips,
            offset,
            resets: 0,
            loaded: None,
            frame: 0,
        })
    }

    /// The index of the clip the current episode plays.
    pub fn clip(&self) -> Option<usize> {
        self.loaded.as_ref().map(|(i, _)| *i)
    }

    fn paint(&self, mut pixels: Pixels) -> Pixels {
        if let Some((_, video)) = &self.loaded {
            let background = &video.frames[self.frame % video.frames.len()];
            composite(&mut pixels, background, &HsvKey::DMCGB);
        }
        pixels
    }
}

impl<E: Env> Env for VideoBackground<E> {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let obs = self.inner.reset(seed)?;
        let episode_key = seed.unwrap_or(self.resets);
        self.resets += 1;
        let index = (episode_key.wrapping_add(self.offset) % self.clips.len() as u64) as usize;
        if self.clip() != Some(index) {
            let (height, width) = match self.inner.spec().observation {
                crate::ObservationKind::Pixels { height, width, .. } => (height, width),
                crate::ObservationKind::State { .. } => unreachable!("checked in new"),
            };
            let video = Video::read_mp4_resized(&self.clips[index], height, width)?;
            self.loaded = Some((index, video));
        }
        self.frame = 0;
        Ok(obs.map_pixels(|p| self.paint(p)))
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let o = self.inner.act(action)?;
        self.frame += 1;
        Ok(o)
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        let obs = self.inner.observe()?;
        Ok(obs.map_pixels(|p| self.paint(p)))
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        let p = self.inner.render()?;
        Ok(self.paint(p))
    }

    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        self.inner.episode_measures()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_takes_the_green_screen_and_leaves_dmc_colours() {
        let key = HsvKey::DMCGB;
        let px = |c: [f64; 3]| c.map(|v| (v * 255.0).round() as u8);
        let [r, g, b] = px([0.2, 0.8, 0.2]);
        assert!(key.matches(r, g, b), "the key colour itself");
        // Shaded green stays keyed until it is too dark (V < 70).
        assert!(key.matches(30, 120, 30));
        assert!(!key.matches(15, 60, 15));
        // dm_control's agent, floor and skybox colours are not keyed.
        for c in [
            [0.7, 0.5, 0.3],
            [0.1, 0.2, 0.3],
            [0.2, 0.3, 0.4],
            [0.4, 0.6, 0.8],
        ] {
            let [r, g, b] = px(c);
            assert!(!key.matches(r, g, b), "{c:?}");
        }
        // Grey (no saturation) and the hue bounds.
        assert!(!key.matches(128, 128, 128));
        assert_eq!(hsv(0, 255, 0).0, 120.0);
        assert_eq!(hsv(0, 255, 255).0, 180.0);
    }

    #[test]
    fn composite_replaces_only_keyed_pixels() {
        // Two pixels: green screen, then agent orange.
        let mut frame = Pixels {
            frames: 1,
            channels: 3,
            height: 1,
            width: 2,
            data: vec![51, 178, 204, 128, 51, 76],
        };
        let background = [1, 2, 3, 4, 5, 6];
        assert_eq!(composite(&mut frame, &background, &HsvKey::DMCGB), 1);
        assert_eq!(frame.data, vec![1, 178, 2, 128, 3, 76]);
    }
}
