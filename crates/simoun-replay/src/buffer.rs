//! The frame ring and the index of transitions.

use crate::{Batch, ReplayError};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Shape and size of a replay buffer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReplayConfig {
    /// Transitions the buffer keeps (500,000 for DMControl in the paper).
    pub capacity: usize,
    /// Values per frame: `3 * H * W` for pixels, the state size for states.
    pub frame_len: usize,
    /// Frames per observation stack (`k`; 1 for states).
    pub stack: usize,
    /// Values per action.
    pub action_dim: usize,
}

impl ReplayConfig {
    /// Frame slots in the ring: the capacity plus 1% for the frames that end episodes
    /// (which start no transition), so episodes of 100 steps or more never reduce the
    /// number of transitions kept.
    pub fn slots(&self) -> usize {
        self.capacity + self.capacity.div_ceil(100) + self.stack
    }

    fn validate(&self) -> Result<(), ReplayError> {
        let positive = [
            ("capacity", self.capacity),
            ("frame_len", self.frame_len),
            ("stack", self.stack),
            ("action_dim", self.action_dim),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(ReplayError::Config {
                    field,
                    reason: "must be at least 1".into(),
                });
            }
        }
        Ok(())
    }
}

const HAS_TRANSITION: u8 = 1;
const TERMINAL: u8 = 2;

/// A ring of frames with, per frame, the action taken from it, the reward and whether the
/// step was terminal. Sequence number `s` (counting every frame ever added) lives in slot
/// `s % slots`.
#[derive(Debug, Clone)]
pub struct ReplayBuffer<T> {
    pub(crate) config: ReplayConfig,
    pub(crate) frames: Vec<T>,
    pub(crate) actions: Vec<f32>,
    pub(crate) rewards: Vec<f32>,
    pub(crate) flags: Vec<u8>,
    /// Steps since the episode's first frame, per slot.
    pub(crate) step_in_episode: Vec<u32>,
    /// Transitions recorded before each slot's frame was added (monotonic in sequence
    /// number), to find the window of the newest `capacity` transitions.
    pub(crate) transitions_before: Vec<u64>,
    /// Frames ever added.
    pub(crate) total: u64,
    /// Transitions ever recorded.
    pub(crate) transitions: u64,
    /// Whether the last frame may start a transition (an episode is running).
    pub(crate) open: bool,
}

impl<T: Copy + Default> ReplayBuffer<T> {
    /// An empty buffer; the ring is allocated at once.
    pub fn new(config: ReplayConfig) -> Result<Self, ReplayError> {
        config.validate()?;
        let slots = config.slots();
        Ok(Self {
            frames: vec![T::default(); slots * config.frame_len],
            actions: vec![0.0; slots * config.action_dim],
            rewards: vec![0.0; slots],
            flags: vec![0; slots],
            step_in_episode: vec![0; slots],
            transitions_before: vec![0; slots],
            total: 0,
            transitions: 0,
            open: false,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ReplayConfig {
        &self.config
    }

    fn slots(&self) -> u64 {
        self.flags.len() as u64
    }

    fn slot(&self, seq: u64) -> usize {
        (seq % self.slots()) as usize
    }

    fn frame(&self, seq: u64) -> &[T] {
        let n = self.config.frame_len;
        let s = self.slot(seq);
        &self.frames[s * n..(s + 1) * n]
    }

    fn check_frame(&self, frame: &[T]) -> Result<(), ReplayError> {
        if frame.len() != self.config.frame_len {
            return Err(ReplayError::Shape {
                what: "frame",
                expected: self.config.frame_len,
                got: frame.len(),
            });
        }
        Ok(())
    }

    fn add_frame(&mut self, frame: &[T], step_in_episode: u32) {
        let s = self.slot(self.total);
        let n = self.config.frame_len;
        self.frames[s * n..(s + 1) * n].copy_from_slice(frame);
        self.flags[s] = 0;
        self.step_in_episode[s] = step_in_episode;
        self.transitions_before[s] = self.transitions;
        self.total += 1;
    }

    /// Begins an episode with its first observation frame.
    pub fn start_episode(&mut self, first_frame: &[T]) -> Result<(), ReplayError> {
        self.check_frame(first_frame)?;
        self.add_frame(first_frame, 0);
        self.open = true;
        Ok(())
    }

    /// Records one step from the last frame: the action taken, its reward, whether the
    /// new state is terminal, and the new frame. After a terminal step the episode is
    /// closed; after a truncation call `start_episode` for the next one.
    pub fn push(
        &mut self,
        action: &[f32],
        reward: f32,
        terminated: bool,
        next_frame: &[T],
    ) -> Result<(), ReplayError> {
        self.record(action, reward, terminated, terminated, next_frame)
    }

    /// Records a step after which bootstrapping stops but the episode goes on (a lost life
    /// in Atari training): the transition's `not_done` is 0, and the next observation
    /// stacks still reach back into the frames before it, as the agent saw them.
    pub fn push_without_bootstrap(
        &mut self,
        action: &[f32],
        reward: f32,
        next_frame: &[T],
    ) -> Result<(), ReplayError> {
        self.record(action, reward, true, false, next_frame)
    }

    fn record(
        &mut self,
        action: &[f32],
        reward: f32,
        terminal: bool,
        closes: bool,
        next_frame: &[T],
    ) -> Result<(), ReplayError> {
        if !self.open {
            return Err(ReplayError::NoEpisode);
        }
        if action.len() != self.config.action_dim {
            return Err(ReplayError::Shape {
                what: "action",
                expected: self.config.action_dim,
                got: action.len(),
            });
        }
        self.check_frame(next_frame)?;
        let last = self.slot(self.total - 1);
        let a = self.config.action_dim;
        self.actions[last * a..(last + 1) * a].copy_from_slice(action);
        self.rewards[last] = reward;
        self.flags[last] = HAS_TRANSITION | if terminal { TERMINAL } else { 0 };
        self.transitions += 1;
        let step = self.step_in_episode[last].saturating_add(1);
        self.add_frame(next_frame, step);
        self.open = !closes;
        Ok(())
    }

    /// The oldest sequence number whose frame is still stored.
    fn oldest(&self) -> u64 {
        self.total.saturating_sub(self.slots())
    }

    /// First sequence number of the stack ending at `seq`, clamped to its episode.
    fn stack_start(&self, seq: u64) -> u64 {
        let back =
            (self.config.stack as u64 - 1).min(u64::from(self.step_in_episode[self.slot(seq)]));
        seq - back
    }

    /// Whether transition `seq -> seq + 1` is stored with its whole obs stack.
    fn valid(&self, seq: u64) -> bool {
        seq + 1 < self.total
            && seq >= self.oldest()
            && self.flags[self.slot(seq)] & HAS_TRANSITION != 0
            && self.stack_start(seq) >= self.oldest()
    }

    /// Transitions that can be sampled (at most `capacity`).
    pub fn len(&self) -> usize {
        let first = self.first_sampleable();
        (first..self.total.saturating_sub(1))
            .filter(|&s| self.valid(s))
            .count()
    }

    /// True when nothing can be sampled.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The sampling window's first sequence number: the oldest stored frame from which
    /// at most `capacity` transitions were recorded up to now.
    fn first_sampleable(&self) -> u64 {
        let cap = self.config.capacity as u64;
        let (mut lo, mut hi) = (self.oldest(), self.total);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.transitions - self.transitions_before[self.slot(mid)] <= cap {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        lo
    }

    /// Writes the stack of `k` frames ending at `seq` (first frame repeated at an
    /// episode's start) into `out`.
    fn write_stack(&self, seq: u64, out: &mut Vec<T>) {
        let start = self.stack_start(seq);
        let k = self.config.stack as u64;
        for i in 0..k {
            // Missing history before the episode's start repeats its first frame.
            let s = (seq + 1 + i).saturating_sub(k).max(start);
            out.extend_from_slice(self.frame(s));
        }
    }

    /// The transition starting at sequence number `seq`, as a batch of one (for tests and
    /// inspection); `None` when it is not stored.
    pub fn get(&self, seq: u64) -> Option<Batch<T>> {
        self.valid(seq).then(|| self.gather(&[seq]))
    }

    /// Frames ever added (the next frame's sequence number).
    pub fn total_frames(&self) -> u64 {
        self.total
    }

    fn gather(&self, seqs: &[u64]) -> Batch<T> {
        let (k, n, a) = (
            self.config.stack,
            self.config.frame_len,
            self.config.action_dim,
        );
        let b = seqs.len();
        let mut batch = Batch {
            size: b,
            stack: k,
            frame_len: n,
            obs: Vec::with_capacity(b * k * n),
            action: Vec::with_capacity(b * a),
            reward: Vec::with_capacity(b),
            next_obs: Vec::with_capacity(b * k * n),
            not_done: Vec::with_capacity(b),
        };
        for &seq in seqs {
            let slot = self.slot(seq);
            self.write_stack(seq, &mut batch.obs);
            self.write_stack(seq + 1, &mut batch.next_obs);
            batch
                .action
                .extend_from_slice(&self.actions[slot * a..(slot + 1) * a]);
            batch.reward.push(self.rewards[slot]);
            batch.not_done.push(if self.flags[slot] & TERMINAL != 0 {
                0.0
            } else {
                1.0
            });
        }
        batch
    }

    /// A batch of `size` transitions drawn uniformly (with replacement).
    pub fn sample(&self, size: usize, rng: &mut impl Rng) -> Result<Batch<T>, ReplayError> {
        let first = self.first_sampleable();
        let end = self.total.saturating_sub(1);
        if first >= end || !(first..end).any(|s| self.valid(s)) {
            return Err(ReplayError::Empty { stored: 0 });
        }
        let mut seqs = Vec::with_capacity(size);
        while seqs.len() < size {
            let s = rng.random_range(first..end);
            if self.valid(s) {
                seqs.push(s);
            }
        }
        Ok(self.gather(&seqs))
    }

    /// Slots written so far (all of them once the ring has wrapped).
    pub(crate) fn used_slots(&self) -> usize {
        self.total.min(self.slots()) as usize
    }

    /// Heap bytes held by the buffer.
    pub fn heap_bytes(&self) -> usize {
        self.frames.capacity() * std::mem::size_of::<T>()
            + self.actions.capacity() * 4
            + self.rewards.capacity() * 4
            + self.flags.capacity()
            + self.step_in_episode.capacity() * 4
            + self.transitions_before.capacity() * 8
    }
}
