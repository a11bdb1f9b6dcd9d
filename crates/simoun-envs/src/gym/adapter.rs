//! [`GymEnv`]: one gymnasium environment behind the crate's [`Env`] trait.

use super::python::{bridge, load_embedded, python_error};
use crate::{ActionSpec, Env, EnvError, EnvSpec, Observation, ObservationKind, Outcome, Pixels};
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyModule;
use serde::{Deserialize, Serialize};

/// Where an environment's frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrameSource {
    /// The observation returned by `reset` / `step` is the image.
    Observation,
    /// `env.render()` (with `render_mode="rgb_array"`) is the image.
    Render,
}

/// How the image array is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImageLayout {
    /// `(height, width, channels)`, as `render()` gives.
    Hwc,
    /// `(channels, height, width)`.
    Chw,
}

/// What to make and how to read it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GymConfig {
    /// The task name used in errors and [`EnvSpec::name`].
    pub name: String,
    /// The registered id, e.g. `highway-fast-v0`.
    pub id: String,
    /// Python modules imported first because importing them registers the id.
    pub imports: Vec<String>,
    /// Keyword arguments of `gymnasium.make` (a JSON object).
    pub kwargs: serde_json::Value,
    /// Where frames come from.
    pub frames: FrameSource,
    /// Their layout.
    pub layout: ImageLayout,
    /// Expected frame height (checked on every frame).
    pub height: usize,
    /// Expected frame width.
    pub width: usize,
    /// Truncate after this many steps of this env (0: only the env's own limit).
    pub max_episode_steps: usize,
    /// Accept frames whose every pixel is the same (a game's black screen); otherwise such
    /// a frame is an error, as a rendered scene never is one.
    #[serde(default)]
    pub allow_blank_frames: bool,
}

/// The environment's action space, mapped from our `[-1, 1]^dim` box or one-hot choice.
#[derive(Debug, Clone)]
enum GymAction {
    /// `a in [-1, 1]` maps linearly onto `[low_i, high_i]`.
    Box { low: Vec<f32>, high: Vec<f32> },
    /// One value per choice; the largest picks (`start + argmax`).
    Discrete { n: usize, start: i64 },
}

/// A gymnasium environment behind [`Env`]. Frames are RGB (grey frames are repeated to
/// three channels), copied from NumPy in one pass; an all-constant frame is an error
/// (it is how a misconfigured headless renderer shows up).
pub struct GymEnv {
    config: GymConfig,
    spec: EnvSpec,
    action: GymAction,
    env: Py<PyAny>,
    last_obs: Option<Py<PyAny>>,
    running: bool,
    steps: usize,
}

impl std::fmt::Debug for GymEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GymEnv")
            .field("config", &self.config)
            .finish()
    }
}

impl GymEnv {
    /// Makes the environment (`gymnasium.make(id, **kwargs)`).
    pub fn new(config: GymConfig) -> Result<Self, EnvError> {
        if !config.kwargs.is_object() {
            return Err(EnvError::Gym {
                task: config.name.clone(),
                reason: format!("kwargs must be a JSON object, got {}", config.kwargs),
            });
        }
        Python::attach(|py| {
            let b = bridge(py)?;
            load_embedded(py, &config.imports).map_err(|e| {
                python_error(py, e, &config.name, "loading simoun's Python modules")
            })?;
            let made = b
                .call_method1(
                    "make",
                    (
                        &config.id,
                        config.kwargs.to_string(),
                        config.imports.clone(),
                    ),
                )
                .map_err(|e| {
                    python_error(py, e, &config.name, &format!("making `{}`", config.id))
                })?;
            let (env, action): (Py<PyAny>, (String, Bound<'_, PyAny>, Bound<'_, PyAny>)) = made
                .extract()
                .map_err(|e| python_error(py, e, &config.name, "reading the action space"))?;
            let action = match action.0.as_str() {
                "box" => GymAction::Box {
                    low: action
                        .1
                        .extract()
                        .map_err(|e| python_error(py, e, &config.name, "action low"))?,
                    high: action
                        .2
                        .extract()
                        .map_err(|e| python_error(py, e, &config.name, "action high"))?,
                },
                _ => GymAction::Discrete {
                    n: action
                        .1
                        .extract()
                        .map_err(|e| python_error(py, e, &config.name, "action n"))?,
                    start: action
                        .2
                        .extract()
                        .map_err(|e| python_error(py, e, &config.name, "action start"))?,
                },
            };
            let action_spec = match &action {
                GymAction::Box { low, .. } => ActionSpec::continuous(low.len()),
                GymAction::Discrete { n, .. } => ActionSpec::discrete(*n),
            };
            let spec = EnvSpec {
                name: config.name.clone(),
                action: action_spec,
                observation: ObservationKind::Pixels {
                    frames: 1,
                    channels: 3,
                    height: config.height,
                    width: config.width,
                },
                max_episode_steps: config.max_episode_steps,
            };
            Ok(Self {
                config,
                spec,
                action,
                env,
                last_obs: None,
                running: false,
                steps: 0,
            })
        })
    }

    /// Steps taken in the current episode.
    pub fn episode_steps(&self) -> usize {
        self.steps
    }

    /// The last observation gymnasium returned, flattened to numbers: the state vector of
    /// envs whose frames come from `render()` (what scripted controllers read).
    pub fn observation_values(&self) -> Result<Vec<f64>, EnvError> {
        let Some(obs) = &self.last_obs else {
            return Err(EnvError::NeedsReset {
                task: self.config.name.clone(),
            });
        };
        self.with_python("reading the observation vector", |_, b| {
            b.call_method1("values", (obs,))?.extract()
        })
    }

    /// A boolean attribute a wrapper of the Python environment keeps (DrawerWorld's
    /// `episode_success`, Atari's `life_lost`), read after a step; `during` says what
    /// was read in errors.
    pub(crate) fn flag(&self, name: &str, during: &str) -> Result<bool, EnvError> {
        self.with_python(during, |env, b| {
            b.call_method1("flag", (env, name))?.extract()
        })
    }

    /// Runs `f` on the Python environment and the bridge module (for task presets that
    /// read more than gymnasium's step returns).
    pub(crate) fn with_python<R>(
        &self,
        during: &str,
        f: impl for<'py> FnOnce(&Bound<'py, PyAny>, &Bound<'py, PyModule>) -> PyResult<R>,
    ) -> Result<R, EnvError> {
        Python::attach(|py| {
            let b = bridge(py)?;
            f(self.env.bind(py), b).map_err(|e| python_error(py, e, &self.config.name, during))
        })
    }

    fn python_action<'py>(
        &self,
        py: Python<'py>,
        b: &Bound<'py, PyModule>,
        action: &[f32],
    ) -> PyResult<Bound<'py, PyAny>> {
        match &self.action {
            GymAction::Box { low, high } => {
                let mapped: Vec<f32> = action
                    .iter()
                    .zip(low.iter().zip(high))
                    .map(|(a, (l, h))| l + (a + 1.0) * 0.5 * (h - l))
                    .collect();
                b.call_method1("box_action", (mapped,))
            }
            GymAction::Discrete { n, start } => {
                let best = (0..*n)
                    .max_by(|&i, &j| action[i].total_cmp(&action[j]))
                    .unwrap_or(0);
                Ok((start + best as i64).into_pyobject(py)?.into_any())
            }
        }
    }

    /// Copies a NumPy frame into channel-first RGB, checking shape and contents.
    fn to_pixels(&self, frame: &Bound<'_, PyAny>) -> Result<Pixels, EnvError> {
        let name = &self.config.name;
        let bad = |reason: String| EnvError::Gym {
            task: name.clone(),
            reason,
        };
        let array = frame
            .cast::<PyArrayDyn<u8>>()
            .map_err(|_| bad("the frame is not a uint8 NumPy array".into()))?;
        let shape = array.shape().to_vec();
        let (h, w, c) = match (self.config.layout, shape.as_slice()) {
            (ImageLayout::Hwc, [h, w, c]) => (*h, *w, *c),
            (ImageLayout::Hwc, [h, w]) => (*h, *w, 1),
            (ImageLayout::Chw, [c, h, w]) => (*h, *w, *c),
            (_, other) => return Err(bad(format!("unexpected frame shape {other:?}"))),
        };
        if (h, w) != (self.config.height, self.config.width) || !(c == 1 || c == 3 || c == 4) {
            return Err(bad(format!(
                "expected {}x{} frames with 1, 3 or 4 channels, the environment gave {shape:?} ({:?} layout)",
                self.config.height, self.config.width, self.config.layout
            )));
        }
        let readonly = array.readonly();
        let src = readonly
            .as_slice()
            .map_err(|_| bad("the frame is not contiguous".into()))?;
        let mut data = vec![0u8; 3 * h * w];
        let plane = h * w;
        for ch in 0..3 {
            let sc = if c == 1 { 0 } else { ch };
            let dst = &mut data[ch * plane..(ch + 1) * plane];
            match self.config.layout {
                ImageLayout::Hwc => {
                    for (i, d) in dst.iter_mut().enumerate() {
                        *d = src[i * c + sc];
                    }
                }
                ImageLayout::Chw => dst.copy_from_slice(&src[sc * plane..(sc + 1) * plane]),
            }
        }
        if !self.config.allow_blank_frames && data.iter().all(|&v| v == data[0]) {
            return Err(EnvError::BlankFrame {
                task: name.clone(),
                value: data[0],
            });
        }
        Ok(Pixels {
            frames: 1,
            channels: 3,
            height: h,
            width: w,
            data,
        })
    }

    /// Closes the Python environment.
    pub fn close(&mut self) -> Result<(), EnvError> {
        self.running = false;
        self.with_python("closing", |env, b| {
            b.call_method1("close", (env,)).map(|_| ())
        })
    }
}

impl Env for GymEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let obs = self.with_python("reset", |env, b| {
            b.call_method1("reset", (env, seed)).map(|o| o.unbind())
        })?;
        self.last_obs = Some(obs);
        self.running = true;
        self.steps = 0;
        self.observe()
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        if !self.running {
            return Err(EnvError::NeedsReset {
                task: self.config.name.clone(),
            });
        }
        self.spec.action.validate(&self.config.name, action)?;
        let (obs, reward, terminated, truncated) = Python::attach(|py| {
            let b = bridge(py)?;
            let run = || -> PyResult<(Py<PyAny>, f64, bool, bool)> {
                let a = self.python_action(py, b, action)?;
                let out = b.call_method1("step", (self.env.bind(py), a))?;
                let (o, r, te, tr): (Bound<'_, PyAny>, f64, bool, bool) = out.extract()?;
                Ok((o.unbind(), r, te, tr))
            };
            run().map_err(|e| python_error(py, e, &self.config.name, "step"))
        })?;
        self.last_obs = Some(obs);
        self.steps += 1;
        let truncated = truncated
            || (self.config.max_episode_steps > 0 && self.steps >= self.config.max_episode_steps);
        let truncated = truncated && !terminated;
        self.running = !(terminated || truncated);
        Ok(Outcome {
            reward,
            terminated,
            truncated,
            discount: if terminated { 0.0 } else { 1.0 },
        })
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        let source = match self.config.frames {
            FrameSource::Observation => "observation",
            FrameSource::Render => "render",
        };
        let pixels = Python::attach(|py| {
            let b = bridge(py)?;
            let obs = match &self.last_obs {
                Some(o) => o.bind(py).clone(),
                None => py.None().into_bound(py),
            };
            let frame = b
                .call_method1("image", (obs, source, self.env.bind(py)))
                .map_err(|e| python_error(py, e, &self.config.name, "reading a frame"))?;
            self.to_pixels(&frame)
        })?;
        Ok(Observation::Pixels(pixels))
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        match self.observe()? {
            Observation::Pixels(p) => Ok(p),
            Observation::State(_) => unreachable!("GymEnv observes pixels"),
        }
    }
}

impl Drop for GymEnv {
    fn drop(&mut self) {
        // Best effort: a failing close must not panic in drop.
        let _ = self.close();
    }
}
