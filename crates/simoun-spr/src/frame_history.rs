//! The agent's input while it plays: the last `frames` grey frames, blank (zero) before
//! the first frame of an episode and after a lost life, as rlpyt's Atari env keeps it
//! (`_reset_obs` at reset and at a life loss), and as [`crate::SequenceReplay`] rebuilds
//! the stacks it stores.

/// The last `frames` frames of `frame_len` bytes, oldest first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameHistory {
    frame_len: usize,
    data: Vec<u8>,
}

impl FrameHistory {
    /// A blank history of `frames` frames of `frame_len` bytes.
    pub fn new(frames: usize, frame_len: usize) -> Self {
        Self {
            frame_len,
            data: vec![0; frames * frame_len],
        }
    }

    /// Blanks every frame (an episode starts, or a life was lost).
    pub fn clear(&mut self) {
        self.data.fill(0);
    }

    /// Drops the oldest frame and appends `frame` (which must be `frame_len` bytes).
    pub fn push(&mut self, frame: &[u8]) {
        assert_eq!(frame.len(), self.frame_len, "a frame of the history's size");
        self.data.copy_within(self.frame_len.., 0);
        let at = self.data.len() - self.frame_len;
        self.data[at..].copy_from_slice(frame);
    }

    /// The stack, `[frames, frame_len]`, oldest first.
    pub fn stack(&self) -> &[u8] {
        &self.data
    }

    /// The newest frame.
    pub fn latest(&self) -> &[u8] {
        &self.data[self.data.len() - self.frame_len..]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_shift_in_and_a_clear_blanks_them() {
        let mut h = FrameHistory::new(3, 2);
        h.push(&[1, 1]);
        assert_eq!(h.stack(), [0, 0, 0, 0, 1, 1]);
        h.push(&[2, 2]);
        h.push(&[3, 3]);
        h.push(&[4, 4]);
        assert_eq!(h.stack(), [2, 2, 3, 3, 4, 4]);
        assert_eq!(h.latest(), [4, 4]);
        h.clear();
        h.push(&[5, 5]);
        assert_eq!(h.stack(), [0, 0, 0, 0, 5, 5]);
    }
}
