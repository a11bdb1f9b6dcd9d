//! Checkpoints: everything needed to resume a run, written atomically.
//!
//! A checkpoint is a directory `checkpoint/` with `state.bin` (bincode: config, counters,
//! the trainer's RNG, the agent snapshot) and `replay.bin`. It is written as
//! `checkpoint.new/`, then swapped in by renames, so a kill at any moment leaves a
//! complete checkpoint (`checkpoint/`, or `checkpoint.old/` during the swap).

use crate::config::TrainConfig;
use crate::rng::TrainRng;
use serde::{Deserialize, Serialize};
use simoun_sac::AgentSnapshot;
use std::path::{Path, PathBuf};

/// Bumped when the checkpoint layout changes.
pub const CHECKPOINT_VERSION: u32 = 1;

/// The run's state apart from the replay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Layout version.
    pub version: u32,
    /// The run's config.
    pub config: TrainConfig,
    /// Environment steps done (action repeat counted).
    pub env_step: u64,
    /// Training episodes finished.
    pub episode: u64,
    /// Next evaluation at this env step.
    pub next_eval: u64,
    /// The trainer's generator.
    pub rng: TrainRng,
    /// The agent.
    pub agent: AgentSnapshot,
}

/// A checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Encoding or decoding failed, or the checkpoint is of another version.
    #[error("{}: {reason}", path.display())]
    Format {
        /// The path.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The replay part failed.
    #[error(transparent)]
    Replay(#[from] simoun_replay::ReplayError),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The checkpoint directory of a run (falling back to `checkpoint.old` if a swap was
/// interrupted).
pub fn locate(run_dir: &Path) -> Option<PathBuf> {
    ["checkpoint", "checkpoint.old"]
        .iter()
        .map(|d| run_dir.join(d))
        .find(|d| d.join("state.bin").exists() && d.join("replay.bin").exists())
}

/// Writes `state` and the replay (via `save_replay`) atomically into `run_dir/checkpoint`.
pub fn save(
    run_dir: &Path,
    state: &TrainState,
    save_replay: impl FnOnce(&Path) -> Result<(), simoun_replay::ReplayError>,
) -> Result<(), CheckpointError> {
    let new = run_dir.join("checkpoint.new");
    let current = run_dir.join("checkpoint");
    let old = run_dir.join("checkpoint.old");
    if new.exists() {
        std::fs::remove_dir_all(&new).map_err(io(&new))?;
    }
    std::fs::create_dir_all(&new).map_err(io(&new))?;
    let state_path = new.join("state.bin");
    let bytes = bincode::serde::encode_to_vec(state, bincode::config::standard()).map_err(|e| {
        CheckpointError::Format {
            path: state_path.clone(),
            reason: e.to_string(),
        }
    })?;
    std::fs::write(&state_path, bytes).map_err(io(&state_path))?;
    save_replay(&new.join("replay.bin"))?;
    if current.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        std::fs::rename(&current, &old).map_err(io(&current))?;
    }
    std::fs::rename(&new, &current).map_err(io(&new))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    Ok(())
}

/// Reads the state of a checkpoint directory.
pub fn load_state(dir: &Path) -> Result<TrainState, CheckpointError> {
    let path = dir.join("state.bin");
    let bytes = std::fs::read(&path).map_err(io(&path))?;
    let (state, _): (TrainState, usize) =
        bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).map_err(|e| {
            CheckpointError::Format {
                path: path.clone(),
                reason: format!("not a simoun checkpoint of version {CHECKPOINT_VERSION} ({e})"),
            }
        })?;
    if state.version != CHECKPOINT_VERSION {
        return Err(CheckpointError::Format {
            path,
            reason: format!(
                "checkpoint version {} but this build reads {CHECKPOINT_VERSION}",
                state.version
            ),
        });
    }
    Ok(state)
}
