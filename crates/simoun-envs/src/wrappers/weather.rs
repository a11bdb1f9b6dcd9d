//! Variable weather (Table A3's harder setting): the look of every frame changes per
//! episode and drifts within it: brightness, sun glare, clouds, shadows, rain streaks.
//!
//! The effects are drawn on the rendered frames, so they work for any pixel [`Env`]. Each
//! episode's weather comes from the wrapper's seed and the episode's reset seed (or its
//! index when reset without one); each frame's from that and the step, so the same seeds
//! give the same weather in training and evaluation.

use crate::{Env, EnvError, EnvSpec, Observation, Outcome, Pixels};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Which effects run, and the wrapper's seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WeatherConfig {
    /// Seed of the weather stream (independent of the environment's).
    pub seed: u64,
    /// Global brightness changes (dusk to noon).
    pub brightness: bool,
    /// A bright sun-glare disc that wanders.
    pub glare: bool,
    /// Soft dark clouds drifting across.
    pub clouds: bool,
    /// Hard dark shadow bands.
    pub shadows: bool,
    /// Rain streaks, redrawn every frame.
    pub rain: bool,
}

impl Default for WeatherConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            brightness: true,
            glare: true,
            clouds: true,
            shadows: true,
            rain: true,
        }
    }
}

/// One episode's weather; frames evaluate it at their step.
#[derive(Debug, Clone)]
struct EpisodeWeather {
    key: u64,
    brightness: (f32, f32, f32),
    glare: Option<([f32; 2], [f32; 2], f32, f32)>,
    clouds: Vec<([f32; 2], [f32; 2], f32, f32)>,
    shadows: Vec<(f32, f32, f32, f32)>,
    rain: Option<(usize, f32, f32)>,
}

impl EpisodeWeather {
    fn draw(config: &WeatherConfig, key: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(key);
        let uv = |rng: &mut StdRng| [rng.random::<f32>(), rng.random::<f32>()];
        let drift = |rng: &mut StdRng| {
            [
                rng.random_range(-0.004..0.004),
                rng.random_range(-0.002..0.002),
            ]
        };
        let brightness = (
            rng.random_range(0.55..1.35),
            rng.random_range(0.0..0.25),
            rng.random_range(80.0..400.0),
        );
        let glare = config.glare.then(|| {
            let at = uv(&mut rng);
            (
                at,
                drift(&mut rng),
                rng.random_range(0.15..0.4),
                rng.random_range(0.4..0.9),
            )
        });
        let clouds = if config.clouds {
            (0..rng.random_range(1..4))
                .map(|_| {
                    let at = uv(&mut rng);
                    (
                        at,
                        drift(&mut rng),
                        rng.random_range(0.2..0.5),
                        rng.random_range(0.2..0.5),
                    )
                })
                .collect()
        } else {
            Vec::new()
        };
        let shadows = if config.shadows {
            (0..rng.random_range(0..3))
                .map(|_| {
                    (
                        rng.random_range(0.0..1.0),
                        rng.random_range(0.05..0.2),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(0.3..0.6),
                    )
                })
                .collect()
        } else {
            Vec::new()
        };
        let rain = (config.rain && rng.random_bool(0.6)).then(|| {
            (
                rng.random_range(40..200),
                rng.random_range(-0.5..0.5),
                rng.random_range(0.5..0.9),
            )
        });
        Self {
            key,
            brightness: if config.brightness {
                brightness
            } else {
                (1.0, 0.0, 1.0)
            },
            glare,
            clouds,
            shadows,
            rain,
        }
    }

    /// Applies the weather at `step` to one CHW RGB frame in place.
    fn apply(&self, frame: &mut [u8], height: usize, width: usize, step: usize) {
        let t = step as f32;
        let plane = height * width;
        let (base, swing, period) = self.brightness;
        let gain = base * (1.0 + swing * (std::f32::consts::TAU * t / period).sin());
        let mut light = vec![gain; plane];
        let wrap = |x: f32| x.rem_euclid(1.0);
        for (at, v, radius, strength) in &self.clouds {
            let (cx, cy) = (wrap(at[0] + v[0] * t), wrap(at[1] + v[1] * t));
            Self::field(&mut light, height, width, cx, cy, *radius, |l, w| {
                *l *= 1.0 - strength * w
            });
        }
        for (pos, thickness, slope, darkness) in &self.shadows {
            for y in 0..height {
                let fy = y as f32 / height as f32;
                for x in 0..width {
                    let fx = x as f32 / width as f32;
                    if (fx - pos - slope * (fy - 0.5)).abs() < *thickness * 0.5 {
                        light[y * width + x] *= 1.0 - darkness;
                    }
                }
            }
        }
        let mut add = vec![0.0f32; plane];
        if let Some((at, v, radius, strength)) = &self.glare {
            let (cx, cy) = (wrap(at[0] + v[0] * t), wrap(at[1] + v[1] * t));
            Self::field(&mut add, height, width, cx, cy, *radius, |a, w| {
                *a += 255.0 * strength * w
            });
        }
        if let Some((count, slant, brightness)) = self.rain {
            let mut rng =
                StdRng::seed_from_u64(self.key ^ (step as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let length = (height / 8).max(3);
            for _ in 0..count {
                let (x0, y0) = (
                    rng.random_range(0..width) as f32,
                    rng.random_range(0..height) as f32,
                );
                for i in 0..length {
                    let (x, y) = ((x0 + slant * i as f32) as isize, y0 as isize + i as isize);
                    if x >= 0 && (x as usize) < width && (y as usize) < height {
                        let p = y as usize * width + x as usize;
                        add[p] = add[p].max(255.0 * brightness * 0.6);
                    }
                }
            }
        }
        for c in 0..3 {
            for (p, v) in frame[c * plane..(c + 1) * plane].iter_mut().enumerate() {
                *v = (f32::from(*v) * light[p] + add[p]).clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// Calls `f(value, weight)` with a smooth radial weight around `(cx, cy)` (fractions
    /// of the frame), `radius` a fraction of the height.
    fn field(
        values: &mut [f32],
        height: usize,
        width: usize,
        cx: f32,
        cy: f32,
        radius: f32,
        f: impl Fn(&mut f32, f32),
    ) {
        let r = radius * height as f32;
        let (px, py) = (cx * width as f32, cy * height as f32);
        for y in 0..height {
            for x in 0..width {
                let d2 = ((x as f32 - px).powi(2) + (y as f32 - py).powi(2)) / (r * r);
                if d2 < 4.0 {
                    f(&mut values[y * width + x], (-d2).exp());
                }
            }
        }
    }
}

/// Draws [`WeatherConfig`]'s effects on every frame of `inner`.
pub struct Weather<E: Env> {
    inner: E,
    config: WeatherConfig,
    episode: Option<EpisodeWeather>,
    episodes: u64,
    step: usize,
}

impl<E: Env> Weather<E> {
    /// Wraps a pixel environment.
    pub fn new(inner: E, config: WeatherConfig) -> Result<Self, EnvError> {
        if !matches!(
            inner.spec().observation,
            crate::ObservationKind::Pixels { channels: 3, .. }
        ) {
            return Err(EnvError::InvalidOption {
                option: "weather",
                reason: format!(
                    "{} does not observe RGB pixels (wrap them before the optical flow)",
                    inner.spec().name
                ),
            });
        }
        Ok(Self {
            inner,
            config,
            episode: None,
            episodes: 0,
            step: 0,
        })
    }

    fn paint(&self, mut pixels: Pixels) -> Pixels {
        if let Some(w) = &self.episode {
            let n = pixels.frame_len();
            let (h, wd) = (pixels.height, pixels.width);
            for frame in pixels.data.chunks_mut(n) {
                w.apply(frame, h, wd, self.step);
            }
        }
        pixels
    }
}

impl<E: Env> Env for Weather<E> {
    fn spec(&self) -> &EnvSpec {
        self.inner.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let obs = self.inner.reset(seed)?;
        let key = crate::episode_key::episode_key(self.config.seed, seed, self.episodes);
        self.episode = Some(EpisodeWeather::draw(&self.config, key));
        self.episodes += 1;
        self.step = 0;
        Ok(obs.map_pixels(|p| self.paint(p)))
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let o = self.inner.act(action)?;
        self.step += 1;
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
