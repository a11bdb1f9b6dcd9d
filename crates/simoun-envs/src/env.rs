//! The environment trait and the values that cross it.

use crate::EnvError;

/// Whether an action is a point in a box or a choice among options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionKind {
    /// `dim` continuous values in `[low, high]` (the DMControl tasks, driving, DrawerWorld).
    #[default]
    Continuous,
    /// One of `dim` choices, given as a vector of `dim` values in `[0, 1]` whose largest
    /// entry picks (a one-hot vector; Atari).
    Discrete,
}

/// The actions an environment takes: a box of continuous values (every continuous task
/// in this crate uses `[-1, 1]^dim`) or a choice encoded one-hot.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSpec {
    /// Number of action values (the number of choices for a discrete action).
    pub dim: usize,
    /// Lower bound of each value.
    pub low: f32,
    /// Upper bound of each value.
    pub high: f32,
    /// Continuous or discrete.
    pub kind: ActionKind,
}

impl ActionSpec {
    /// A box `[-1, 1]^dim`.
    pub fn continuous(dim: usize) -> Self {
        Self {
            dim,
            low: -1.0,
            high: 1.0,
            kind: ActionKind::Continuous,
        }
    }

    /// A choice among `n`, one-hot in `[0, 1]^n`.
    pub fn discrete(n: usize) -> Self {
        Self {
            dim: n,
            low: 0.0,
            high: 1.0,
            kind: ActionKind::Discrete,
        }
    }

    /// Whether actions are choices.
    pub fn is_discrete(&self) -> bool {
        self.kind == ActionKind::Discrete
    }

    /// The one-hot action of choice `index`.
    pub fn one_hot(&self, index: usize) -> Vec<f32> {
        let mut action = vec![0.0; self.dim];
        if let Some(a) = action.get_mut(index) {
            *a = 1.0;
        }
        action
    }

    /// A uniformly random action: each value in `[low, high]`, or a uniform choice
    /// (one-hot) when discrete. For random exploration and epsilon-greedy evaluation.
    pub fn random(&self, rng: &mut (impl rand::Rng + ?Sized)) -> Vec<f32> {
        if self.is_discrete() {
            self.one_hot(rng.random_range(0..self.dim))
        } else {
            (0..self.dim)
                .map(|_| rng.random_range(self.low..=self.high))
                .collect()
        }
    }

    /// Checks length, NaN and bounds, naming the task in the error.
    pub fn validate(&self, task: &str, action: &[f32]) -> Result<(), EnvError> {
        if action.len() != self.dim {
            return Err(EnvError::ActionLength {
                task: task.into(),
                expected: self.dim,
                got: action.len(),
            });
        }
        for (index, &value) in action.iter().enumerate() {
            if !(value >= self.low && value <= self.high) {
                return Err(EnvError::ActionOutOfBounds {
                    task: task.into(),
                    index,
                    value,
                    low: self.low,
                    high: self.high,
                });
            }
        }
        Ok(())
    }
}

/// What kind of observation an environment produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObservationKind {
    /// Stacks of `frames` images, channel-first, `channels x height x width` each: RGB
    /// (3 channels), or RGB with two optical-flow planes (5, [`crate::wrappers::OpticalFlowPlanes`]).
    Pixels {
        /// Frames per observation (1 without frame stacking).
        frames: usize,
        /// Planes per frame: 3 for RGB, 5 with the optical flow appended.
        channels: usize,
        /// Image height.
        height: usize,
        /// Image width.
        width: usize,
    },
    /// A flat state vector of `dim` values.
    State {
        /// Length of the vector.
        dim: usize,
    },
}

/// Static facts about an environment.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpec {
    /// Task name, e.g. `cartpole-swingup`.
    pub name: String,
    /// The action box.
    pub action: ActionSpec,
    /// The observation shape.
    pub observation: ObservationKind,
    /// Steps after which an episode is truncated (counting this env's own steps).
    pub max_episode_steps: usize,
}

/// A stack of frames, `[frames, channels, height, width]`, u8, top row first: RGB, with
/// two quantised optical-flow planes after it where [`crate::wrappers::OpticalFlowPlanes`] added them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pixels {
    /// Number of frames in the stack.
    pub frames: usize,
    /// Planes per frame (3: RGB; 5: RGB and the flow's x and y).
    pub channels: usize,
    /// Image height.
    pub height: usize,
    /// Image width.
    pub width: usize,
    /// The bytes, frame-major then channel-first.
    pub data: Vec<u8>,
}

impl Pixels {
    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        self.channels * self.height * self.width
    }

    /// The `i`-th frame of the stack (0 = oldest).
    pub fn frame(&self, i: usize) -> &[u8] {
        let n = self.frame_len();
        &self.data[i * n..(i + 1) * n]
    }

    /// The newest frame.
    pub fn latest(&self) -> &[u8] {
        self.frame(self.frames - 1)
    }
}

/// One observation.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// Rendered frames.
    Pixels(Pixels),
    /// The proprioceptive state vector (dm_control's observation dict, flattened in order).
    State(Vec<f32>),
}

impl Observation {
    /// The pixels, if this is a pixel observation.
    pub fn pixels(&self) -> Option<&Pixels> {
        match self {
            Observation::Pixels(p) => Some(p),
            Observation::State(_) => None,
        }
    }

    /// The observation with its pixels passed through `f` (a state is returned as it is):
    /// what wrappers that draw on frames do to each observation.
    pub fn map_pixels(self, f: impl FnOnce(Pixels) -> Pixels) -> Self {
        match self {
            Observation::Pixels(p) => Observation::Pixels(f(p)),
            state => state,
        }
    }

    /// The state vector, if this is a state observation.
    pub fn state(&self) -> Option<&[f32]> {
        match self {
            Observation::State(s) => Some(s),
            Observation::Pixels(_) => None,
        }
    }
}

/// What one action did, without the observation (which may not be needed, e.g. inside
/// action repeat, and costs a render).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Reward of the step (summed over repeats under action repeat).
    pub reward: f64,
    /// The episode ended in a terminal state (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut by the time limit (bootstrapping continues).
    pub truncated: bool,
    /// The discount of the step: 0 where bootstrapping stops (a terminal state; a lost life
    /// in Atari training, where the game goes on), else 1.
    pub discount: f64,
}

impl Outcome {
    /// True when the episode is over for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// The outcome of one `step`, with the observation after it.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step.
    pub observation: Observation,
    /// Reward of the step (summed over repeats under action repeat).
    pub reward: f64,
    /// The episode ended in a terminal state (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut by the time limit (bootstrapping continues).
    pub truncated: bool,
    /// The discount of the step (as [`Outcome::discount`]).
    pub discount: f64,
}

impl Step {
    /// True when the episode is over for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A reinforcement-learning environment with a gymnasium-like interface.
///
/// `step` is `act` then `observe`; the two halves are separate so that wrappers such as
/// action repeat render only the observation they return.
pub trait Env {
    /// Static facts: name, action box, observation shape, episode length.
    fn spec(&self) -> &EnvSpec;

    /// Starts an episode. `Some(seed)` re-seeds the environment's generator (same seed,
    /// same episode); `None` continues its stream.
    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError>;

    /// Applies one action; errors on a malformed action or when no episode is running.
    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError>;

    /// The observation of the current state.
    fn observe(&mut self) -> Result<Observation, EnvError>;

    /// Applies one action and observes the result.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        let o = self.act(action)?;
        Ok(Step {
            observation: self.observe()?,
            reward: o.reward,
            terminated: o.terminated,
            truncated: o.truncated,
            discount: o.discount,
        })
    }

    /// Renders the current state as one RGB frame of the observation size, for videos.
    fn render(&mut self) -> Result<Pixels, EnvError>;

    /// Measures of the episode since the last reset besides its return, by name (the
    /// driving task's Table 2 measures; none for DMControl), for the evaluation log.
    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn spec(&self) -> &EnvSpec {
        (**self).spec()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<Observation, EnvError> {
        (**self).reset(seed)
    }
    fn act(&mut self, action: &[f32]) -> Result<Outcome, EnvError> {
        (**self).act(action)
    }
    fn observe(&mut self) -> Result<Observation, EnvError> {
        (**self).observe()
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        (**self).step(action)
    }
    fn render(&mut self) -> Result<Pixels, EnvError> {
        (**self).render()
    }
    fn episode_measures(&self) -> Vec<(&'static str, f64)> {
        (**self).episode_measures()
    }
}

#[cfg(test)]
mod tests {
    use super::ActionSpec;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    #[test]
    fn random_actions_are_valid_and_cover_the_space() {
        let mut rng = StdRng::seed_from_u64(3);
        let discrete = ActionSpec::discrete(4);
        let mut seen = [0usize; 4];
        for _ in 0..400 {
            let a = discrete.random(&mut rng);
            discrete.validate("test", &a).unwrap();
            assert_eq!(a.iter().filter(|&&v| v == 1.0).count(), 1, "{a:?}");
            assert_eq!(a.iter().filter(|&&v| v == 0.0).count(), 3, "{a:?}");
            seen[a.iter().position(|&v| v == 1.0).unwrap()] += 1;
        }
        assert!(
            seen.iter().all(|&n| n > 50),
            "every choice is drawn: {seen:?}"
        );

        let continuous = ActionSpec::continuous(3);
        let values: Vec<f32> = (0..200).flat_map(|_| continuous.random(&mut rng)).collect();
        assert_eq!(values.len(), 600);
        assert!(values.iter().all(|v| (-1.0..=1.0).contains(v)));
        assert!(values.iter().any(|&v| v < -0.9) && values.iter().any(|&v| v > 0.9));
    }
}
