//! A sampled batch of transitions.

/// `B` transitions; observations are stacks of `k` frames, `[B, k, frame_len]` row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch<T> {
    /// Transitions in the batch.
    pub size: usize,
    /// Frames per stack.
    pub stack: usize,
    /// Values per frame (`3 * H * W` for pixels, the state size for states).
    pub frame_len: usize,
    /// Observation stacks.
    pub obs: Vec<T>,
    /// Actions, `[B, action_dim]`.
    pub action: Vec<f32>,
    /// Rewards, `[B]`.
    pub reward: Vec<f32>,
    /// Next observation stacks.
    pub next_obs: Vec<T>,
    /// 0 after a terminal step, else 1 (time-limit truncation keeps 1), `[B]`.
    pub not_done: Vec<f32>,
}
