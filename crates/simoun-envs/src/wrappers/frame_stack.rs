//! Stacks the last `k` frames into one observation.

use crate::{Env, EnvError, EnvSpec, Observation, ObservationKind, Outcome, Pixels};
use std::collections::VecDeque;

/// Keeps the last `k` frames; at an episode's start the first frame is repeated `k` times,
/// as DrQ's and CURL's frame-stack wrappers do.
pub struct FrameStack<E: Env> {
    inner: E,
    k: usize,
    frames: VecDeque<Vec<u8>>,
    spec: EnvSpec,
    channels: usize,
    height: usize,
    width: usize,
}

impl<E: Env> FrameStack<E> {
    /// Wraps a pixel environment that yields single frames; `k` must be at least 1.
    pub fn new(inner: E, k: usize) -> Result<Self, EnvError> {
        if k == 0 {
            return Err(EnvError::InvalidOption {
                option: "frame_stack",
                reason: "must be at least 1".into(),
            });
        }
        let ObservationKind::Pixels {
            frames: 1,
            channels,
            height,
            width,
        } = inner.spec().observation
        else {
            return Err(EnvError::InvalidOption {
                option: "frame_stack",
                reason: "the wrapped environment must produce single pixel frames".into(),
            });
        };
        let mut spec = inner.spec().clone();
        spec.observation = ObservationKind::Pixels {
            frames: k,
            channels,
            height,
            width,
        };
        Ok(Self {
            inner,
            k,
            frames: VecDeque::with_capacity(k),
            spec,
            channels,
            height,
            width,
        })
    }

    fn stacked(&self) -> Observation {
        let mut data = Vec::with_capacity(self.k * self.channels * self.height * self.width);
        for f in &self.frames {
            data.extend_from_slice(f);
        }
        Observation::Pixels(Pixels {
            frames: self.k,
            channels: self.channels,
            height: self.height,
            width: self.width,
            data,
        })
    }

    fn latest_frame(obs: Observation) -> Vec<u8> {
        match obs {
            Observation::Pixels(p) => p.data,
            Observation::State(_) => unreachable!("checked pixel observations at construction"),
        }
    }
}

impl<E: Env> Env for FrameStack<E> {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        let first = Self::latest_frame(self.inner.reset(seed)?);
        self.frames.clear();
        for _ in 0..self.k {
            self.frames.push_back(first.clone());
        }
        Ok(self.stacked())
    }

    /// Steps the inner env and pushes its new frame, so the stack is current whether or
    /// not the caller observes.
    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        let outcome = self.inner.act(action)?;
        let frame = Self::latest_frame(self.inner.observe()?);
        self.frames.pop_front();
        self.frames.push_back(frame);
        Ok(outcome)
    }

    fn observe(&mut self) -> Result<Observation, EnvError> {
        Ok(self.stacked())
    }

    fn render(&mut self) -> Result<Pixels, EnvError> {
        self.inner.render()
    }

    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        self.inner.episode_measures()
    }
}
