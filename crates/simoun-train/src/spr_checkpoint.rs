//! An SPR run's checkpoint: the same directory, atomic swap and header as a SAC run's
//! ([`crate::checkpoint`]), with SPR's own magic, so that each reader names the other
//! kind instead of decoding it. `state.bin` holds the config (TOML text), the counters and
//! the agent's [`SprSnapshot`]; `replay.bin` the [`SequenceReplay`] with its priorities.

use crate::checkpoint::{CheckpointError, framed, save_files, unframed};
use crate::config::TrainConfig;
use serde::{Deserialize, Serialize};
use simoun_spr::{SequenceReplay, SprSnapshot};
use std::io::{BufReader, BufWriter, Write};
use std::path::Path;

/// The first bytes of an SPR run's `state.bin`.
pub const SPR_MAGIC: [u8; 8] = *b"SIMOUNSP";

/// Bumped when the layout of an SPR checkpoint changes.
pub const SPR_CHECKPOINT_VERSION: u32 = 1;

/// An SPR run's state apart from the replay.
#[derive(Debug, Clone, PartialEq)]
pub struct SprTrainState {
    /// The run's config.
    pub config: TrainConfig,
    /// Env steps done (agent steps: the frame skip is the env's).
    pub env_step: u64,
    /// Training games finished.
    pub episode: u64,
    /// Next evaluation at this env step.
    pub next_eval: u64,
    /// The agent.
    pub agent: SprSnapshot,
}

#[derive(Serialize, Deserialize)]
struct Payload {
    config_toml: String,
    env_step: u64,
    episode: u64,
    next_eval: u64,
    agent: SprSnapshot,
}

fn format_error(path: &Path, reason: impl ToString) -> CheckpointError {
    CheckpointError::Format {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Writes `state` and `replay` atomically as `run_dir/checkpoint`.
pub fn save(
    run_dir: &Path,
    state: &SprTrainState,
    replay: &SequenceReplay,
) -> Result<(), CheckpointError> {
    let payload = Payload {
        config_toml: state.config.to_toml(),
        env_step: state.env_step,
        episode: state.episode,
        next_eval: state.next_eval,
        agent: state.agent.clone(),
    };
    let state_path = run_dir.join("checkpoint.new").join("state.bin");
    let body = bincode::serde::encode_to_vec(&payload, bincode::config::standard())
        .map_err(|e| format_error(&state_path, e))?;
    let bytes = framed(SPR_MAGIC, SPR_CHECKPOINT_VERSION, &body);
    save_files(
        run_dir,
        &bytes,
        state.config.keep_previous_checkpoint,
        None,
        |path| {
            let io = |source| CheckpointError::Io {
                path: path.to_path_buf(),
                source,
            };
            let mut out = BufWriter::new(std::fs::File::create(path).map_err(io)?);
            bincode::serde::encode_into_std_write(replay, &mut out, bincode::config::standard())
                .map_err(|e| format_error(path, e))?;
            out.flush().map_err(io)?;
            out.get_ref().sync_all().map_err(io)
        },
    )
}

/// Reads the state of the SPR checkpoint directory `dir`.
pub fn load_state(dir: &Path) -> Result<SprTrainState, CheckpointError> {
    let path = dir.join("state.bin");
    let bytes = std::fs::read(&path).map_err(|source| CheckpointError::Io {
        path: path.clone(),
        source,
    })?;
    if !bytes.starts_with(&SPR_MAGIC) {
        return Err(format_error(&path, "not an SPR run's checkpoint"));
    }
    let (version, body) = unframed(&bytes).map_err(|e| format_error(&path, e))?;
    if version != SPR_CHECKPOINT_VERSION {
        return Err(format_error(
            &path,
            format!(
                "SPR checkpoint format {version}, but this build reads format \
                 {SPR_CHECKPOINT_VERSION}"
            ),
        ));
    }
    let (payload, used): (Payload, usize) =
        bincode::serde::decode_from_slice(body, bincode::config::standard())
            .map_err(|e| format_error(&path, format!("payload does not decode ({e})")))?;
    if used != body.len() {
        return Err(format_error(
            &path,
            format!("payload decodes in {used} of its {} bytes", body.len()),
        ));
    }
    let config = TrainConfig::from_toml(&payload.config_toml, "its config")
        .map_err(|e| format_error(&path, format!("its config does not parse ({e})")))?;
    Ok(SprTrainState {
        config,
        env_step: payload.env_step,
        episode: payload.episode,
        next_eval: payload.next_eval,
        agent: payload.agent,
    })
}

/// Reads the replay of the SPR checkpoint directory `dir`.
pub fn load_replay(dir: &Path) -> Result<SequenceReplay, CheckpointError> {
    let path = dir.join("replay.bin");
    let file = std::fs::File::open(&path).map_err(|source| CheckpointError::Io {
        path: path.clone(),
        source,
    })?;
    bincode::serde::decode_from_std_read(&mut BufReader::new(file), bincode::config::standard())
        .map_err(|e| format_error(&path, format!("the replay does not decode ({e})")))
}
