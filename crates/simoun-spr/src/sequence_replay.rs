//! SPR's replay: one grey frame, action, clipped reward and end flag per env step, from
//! which a sample at step `s` gets the stacks at `s ... s + K` (the K-step rollout's
//! targets), the n-step return from `s` and the stack it bootstraps from at `s + n`, the
//! end flags that mask the rollout, and an importance weight from the prioritised
//! sampler. rlpyt's `PrioritizedSequenceReplay` on frames is the reference
//! (`rlpyt/replays/sequence/`, `rlpyt/replays/frame.py`):
//!
//! - a stack holds the `frames` newest frames up to its step, and a frame from before the
//!   latest end is zero (`rlpyt/replays/sequence/frame.py`, lines 37-48: a lost life, or a
//!   new game after the last one's end, starts from blank frames);
//! - a step becomes drawable, with priority 1, once every step its sample reads is
//!   stored, that is `max(K, n)` steps later.
//!
//! Nothing is overwritten: the buffer holds every step up to its capacity (Atari-100k's
//! 100,000 fit; SPR's 1,000,000 are never reached), and a push past it is an error.

use crate::SprError;
use rand::Rng;
use simoun_replay::{PrioritizedSampler, n_step_return};

/// One sampled batch, everything in sample order.
#[derive(Debug, Clone, PartialEq)]
pub struct SprBatch {
    /// Samples.
    pub size: usize,
    /// The stacks at `s, s + 1, ..., s + K`: `[B, K + 1, frames, h, w]` bytes.
    pub stacks: Vec<u8>,
    /// The stack at `s + n` the target bootstraps from: `[B, frames, h, w]` bytes.
    pub bootstrap_stacks: Vec<u8>,
    /// The actions at `s ... s + K - 1`: `[B, K]` (the first is the one the RL loss
    /// scores; all K drive the rollout).
    pub actions: Vec<usize>,
    /// The n-step returns from `s`.
    pub returns: Vec<f32>,
    /// 1 where the n steps from `s` did not end the episode (bootstrap), else 0.
    pub bootstrap: Vec<f32>,
    /// The end flags of steps `s ... s + K`: `[B, K + 1]`.
    pub ends: Vec<bool>,
    /// The importance weights (largest 1).
    pub weights: Vec<f32>,
    /// The sampled start steps, for the priority update.
    pub indices: Vec<usize>,
}

impl SprBatch {
    /// Every sample's stack at step `s + j` (`j` in `0..=K`), `[B, frames, h, w]` bytes,
    /// for stacks of `stack_len` bytes.
    pub fn stacks_at(&self, j: usize, stack_len: usize) -> Vec<u8> {
        let per_sample = self.stacks.len() / self.size;
        self.stacks
            .chunks(per_sample)
            .flat_map(|sample| &sample[j * stack_len..(j + 1) * stack_len])
            .copied()
            .collect()
    }
}

/// Frames, actions, rewards and ends of every step, with their priorities: plain data,
/// so that a checkpoint can hold it (serde).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SequenceReplay {
    frame_len: usize,
    frames: Vec<u8>,
    actions: Vec<usize>,
    rewards: Vec<f32>,
    ends: Vec<bool>,
    capacity: usize,
    stack: usize,
    jumps: usize,
    n_step: usize,
    gamma: f32,
    sampler: PrioritizedSampler,
}

impl SequenceReplay {
    /// An empty replay of `capacity` steps of `frame_len`-byte frames, for stacks of
    /// `stack` frames, `jumps` (K) predicted steps and `n_step` returns discounted by
    /// `gamma`, with priority exponent `alpha`.
    pub fn new(
        capacity: usize,
        frame_len: usize,
        stack: usize,
        jumps: usize,
        n_step: usize,
        gamma: f32,
        alpha: f64,
    ) -> Result<Self, SprError> {
        if frame_len == 0 || stack == 0 || n_step == 0 || jumps == 0 {
            return Err(SprError::Config {
                field: "replay",
                reason: "frame size, stack, jumps and n_step must each be at least 1".into(),
            });
        }
        Ok(Self {
            frame_len,
            frames: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            ends: Vec::new(),
            capacity,
            stack,
            jumps,
            n_step,
            gamma,
            sampler: PrioritizedSampler::new(capacity, alpha)?,
        })
    }

    /// Steps stored.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether no step is stored.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Steps that can be drawn (their whole sequence is stored).
    pub fn drawable(&self) -> usize {
        self.len().saturating_sub(self.span())
    }

    fn span(&self) -> usize {
        self.jumps.max(self.n_step)
    }

    /// Stores step `t`: its observed `frame` (grey, `frame_len` bytes), the `action`
    /// taken, the (clipped) `reward` and whether the episode ended for learning after it
    /// (`end`: a lost life, the game's end, or the step cap). The step `max(K, n)` steps
    /// back becomes drawable.
    pub fn push(
        &mut self,
        frame: &[u8],
        action: usize,
        reward: f32,
        end: bool,
    ) -> Result<(), SprError> {
        if frame.len() != self.frame_len {
            return Err(SprError::Input {
                what: "frame",
                reason: format!("{} bytes, expected {}", frame.len(), self.frame_len),
            });
        }
        if !reward.is_finite() {
            return Err(SprError::Input {
                what: "reward",
                reason: format!("{reward} is not finite"),
            });
        }
        if self.len() == self.capacity {
            return Err(SprError::Input {
                what: "replay",
                reason: format!("the replay's {} steps are full", self.capacity),
            });
        }
        self.frames.extend_from_slice(frame);
        self.actions.push(action);
        self.rewards.push(reward);
        self.ends.push(end);
        if let Some(start) = self.len().checked_sub(self.span() + 1) {
            self.sampler.admit(start)?;
        }
        Ok(())
    }

    /// Marks the last stored step as an episode's end (a run stopped inside a game: the
    /// resumed run starts a new one, so no stack or return may reach across). No step
    /// drawable yet depends on it.
    pub fn end_last(&mut self) {
        if let Some(end) = self.ends.last_mut() {
            *end = true;
        }
    }

    /// The stack at step `t` into `out` (`stack x frame_len` bytes): frames `t - stack + 1
    /// ... t`, a frame zero when it is before the first step or before an end at any step
    /// from it to `t - 1`.
    pub fn stack_into(&self, t: usize, out: &mut [u8]) {
        let l = self.frame_len;
        let mut blank = false;
        for slot in (0..self.stack).rev() {
            let offset = self.stack - 1 - slot;
            let dst = &mut out[slot * l..(slot + 1) * l];
            // Frame t - offset; it is blank once an end lies in [t - offset, t - 1].
            if offset > 0 {
                blank |= t < offset || self.ends[t - offset];
            }
            if blank {
                dst.fill(0);
            } else {
                let j = t - offset;
                dst.copy_from_slice(&self.frames[j * l..(j + 1) * l]);
            }
        }
    }

    /// Draws `batch` samples with importance exponent `beta`.
    pub fn sample(
        &self,
        batch: usize,
        beta: f64,
        rng: &mut impl Rng,
    ) -> Result<SprBatch, SprError> {
        let draw = self.sampler.sample(batch, beta, rng)?;
        let (k, n, l) = (self.jumps, self.n_step, self.frame_len);
        let stack_len = self.stack * l;
        let mut out = SprBatch {
            size: batch,
            stacks: vec![0; batch * (k + 1) * stack_len],
            bootstrap_stacks: vec![0; batch * stack_len],
            actions: Vec::with_capacity(batch * k),
            returns: Vec::with_capacity(batch),
            bootstrap: Vec::with_capacity(batch),
            ends: Vec::with_capacity(batch * (k + 1)),
            weights: draw.weights,
            indices: draw.indices.clone(),
        };
        for (b, &s) in draw.indices.iter().enumerate() {
            for j in 0..=k {
                let at = (b * (k + 1) + j) * stack_len;
                self.stack_into(s + j, &mut out.stacks[at..at + stack_len]);
            }
            self.stack_into(
                s + n,
                &mut out.bootstrap_stacks[b * stack_len..][..stack_len],
            );
            out.actions.extend_from_slice(&self.actions[s..s + k]);
            out.ends.extend_from_slice(&self.ends[s..=s + k]);
            let (ret, ended) =
                n_step_return(&self.rewards[s..s + n], &self.ends[s..s + n], n, self.gamma)
                    .expect("a drawable step has its n steps stored");
            out.returns.push(ret);
            out.bootstrap.push(if ended { 0.0 } else { 1.0 });
        }
        Ok(out)
    }

    /// Sets the priorities of a batch's samples (SPR: the KL divergence of each).
    pub fn update_priorities(
        &mut self,
        indices: &[usize],
        priorities: &[f64],
    ) -> Result<(), SprError> {
        Ok(self.sampler.update(indices, priorities)?)
    }
}
