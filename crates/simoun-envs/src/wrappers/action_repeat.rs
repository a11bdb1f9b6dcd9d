//! Repeats each action a fixed number of times, summing the rewards.

use crate::{Env, EnvError, EnvSpec, Observation, Outcome, Pixels};

/// Applies every action `repeat` times (stopping early when the episode ends) and returns
/// the summed reward; the episode length is counted in agent steps.
pub struct ActionRepeat<E: Env> {
    inner: E,
    repeat: usize,
    spec: EnvSpec,
}

impl<E: Env> ActionRepeat<E> {
    /// Wraps `inner`; `repeat` must be at least 1.
    pub fn new(inner: E, repeat: usize) -> Result<Self, EnvError> {
        if repeat == 0 {
            return Err(EnvError::InvalidOption {
                option: "action_repeat",
                reason: "must be at least 1".into(),
            });
        }
        let mut spec = inner.spec().clone();
        spec.max_episode_steps = spec.max_episode_steps.div_ceil(repeat);
        Ok(Self {
            inner,
            repeat,
            spec,
        })
    }

    /// How many inner steps one step takes.
    pub fn repeat(&self) -> usize {
        self.repeat
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped environment, mutably.
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }
}

impl<E: Env> Env for ActionRepeat<E> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        self.inner.reset(seed)
    }

    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let mut total = Outcome {
            reward: 0.0,
            terminated: false,
            truncated: false,
            discount: 1.0,
        };
        for _ in 0..self.repeat {
            let o = self.inner.act(action)?;
            total.reward += o.reward;
            total.discount *= o.discount;
            total.terminated = o.terminated;
            total.truncated = o.truncated;
            if o.done() {
                break;
            }
        }
        Ok(total)
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        self.inner.observe()
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        self.inner.render()
    }

    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        self.inner.episode_measures()
    }
}
