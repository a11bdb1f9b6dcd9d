//! Checkpoints: everything needed to resume a run, written atomically.
//!
//! A checkpoint is a directory `checkpoint/` with `state.bin` (config, counters, the
//! trainer's RNG, the agent snapshot) and `replay.bin`. It is written as
//! `checkpoint.new/`, then swapped in by renames, so a kill at any moment leaves a
//! complete checkpoint (`checkpoint/`, or `checkpoint.old/` during the swap).
//!
//! `state.bin` is a fixed header (magic `SIMOUNCK`, format version, payload length,
//! CRC-32 of the payload) and a bincode payload. The config travels as TOML text, so a
//! checkpoint stays readable when later builds add config keys (they take their defaults),
//! and a truncated or damaged file is named as such instead of decoding into garbage.

use crate::config::TrainConfig;
use crate::rng::TrainRng;
use serde::{Deserialize, Serialize};
use simoun_sac::AgentSnapshot;
use std::path::{Path, PathBuf};

/// Bumped when the checkpoint layout changes.
///
/// Format 1 (until December 2026) had no header and stored the config as bincode, which
/// breaks whenever a config key is added or left out; this build refuses it by name.
/// Format 2 lacked the agent's generators; this build reads it (they restart from their
/// seeds, as they did then).
pub const CHECKPOINT_VERSION: u32 = 3;

/// The first bytes of every `state.bin` since format 2.
const MAGIC: [u8; 8] = *b"SIMOUNCK";

/// Magic, version, payload length, CRC-32.
const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// The run's state apart from the replay.
#[derive(Debug, Clone, PartialEq)]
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

/// Format 2's agent snapshot: no generators.
#[derive(Deserialize)]
struct AgentSnapshotV2 {
    modules: Vec<(String, Vec<u8>)>,
    optimizers: Vec<(String, Vec<u8>)>,
    intrinsic: simoun_losses::IntrinsicScale,
    updates: u64,
}

/// Format 2's payload.
#[derive(Deserialize)]
struct PayloadV2 {
    config_toml: String,
    env_step: u64,
    episode: u64,
    next_eval: u64,
    rng: TrainRng,
    agent: AgentSnapshotV2,
}

impl From<PayloadV2> for Payload {
    fn from(p: PayloadV2) -> Self {
        Self {
            config_toml: p.config_toml,
            env_step: p.env_step,
            episode: p.episode,
            next_eval: p.next_eval,
            rng: p.rng,
            agent: AgentSnapshot {
                modules: p.agent.modules,
                optimizers: p.agent.optimizers,
                generators: Vec::new(),
                intrinsic: p.agent.intrinsic,
                updates: p.agent.updates,
            },
        }
    }
}

/// What the payload holds: the state with its config as TOML text.
#[derive(Serialize, Deserialize)]
struct Payload {
    config_toml: String,
    env_step: u64,
    episode: u64,
    next_eval: u64,
    rng: TrainRng,
    agent: AgentSnapshot,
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

/// Test hook: with `SIMOUN_CHECKPOINT_PAUSE_MS` set, each stage of a checkpoint write
/// waits that long, so the kill-anywhere test can land kills inside a write.
fn pause_for_tests() {
    if let Some(ms) = std::env::var("SIMOUN_CHECKPOINT_PAUSE_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
}

/// Test hook: with `SIMOUN_CHECKPOINT_FAIL_AT=N`, the N-th checkpoint write of the process
/// fails as a full disk would, after `state.bin` is written and before the replay is.
fn fail_for_tests(path: &Path) -> Result<(), CheckpointError> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let Some(at) = std::env::var("SIMOUN_CHECKPOINT_FAIL_AT")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    else {
        return Ok(());
    };
    if WRITES.fetch_add(1, Ordering::Relaxed) + 1 == at {
        return Err(CheckpointError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::from_raw_os_error(28), // ENOSPC
        });
    }
    Ok(())
}

/// The checkpoint directory of a run (falling back to `checkpoint.old` if a swap was
/// interrupted).
pub fn locate(run_dir: &Path) -> Option<PathBuf> {
    ["checkpoint", "checkpoint.old"]
        .iter()
        .map(|d| run_dir.join(d))
        .find(|d| d.join("state.bin").exists() && d.join("replay.bin").exists())
}

/// Writes `state` and the replay (via `save_replay`) atomically into `run_dir/checkpoint`;
/// the one it replaces stays as `checkpoint.old` when the config's
/// `keep_previous_checkpoint` is on.
pub fn save(
    run_dir: &Path,
    state: &TrainState,
    save_replay: impl FnOnce(&Path) -> Result<(), simoun_replay::ReplayError>,
) -> Result<(), CheckpointError> {
    let bytes = encode_state(state).map_err(|reason| CheckpointError::Format {
        path: run_dir.join("checkpoint.new").join("state.bin"),
        reason,
    })?;
    let c = &state.config;
    save_files(
        run_dir,
        &bytes,
        c.keep_previous_checkpoint,
        c.keep_checkpoint_weights.then_some(state.env_step),
        |path| save_replay(path).map_err(CheckpointError::from),
    )
}

/// Writes a checkpoint directory of `state_bytes` (its `state.bin`) and the replay (via
/// `save_replay`) as `checkpoint.new/` and swaps it in by renames; `keep_previous` keeps
/// the one it replaces as `checkpoint.old`, and `keep_weights_at` (an env step) keeps
/// `state.bin` under `checkpoints/`. Every algorithm's checkpoint goes through here.
pub(crate) fn save_files(
    run_dir: &Path,
    state_bytes: &[u8],
    keep_previous: bool,
    keep_weights_at: Option<u64>,
    save_replay: impl FnOnce(&Path) -> Result<(), CheckpointError>,
) -> Result<(), CheckpointError> {
    let new = run_dir.join("checkpoint.new");
    let current = run_dir.join("checkpoint");
    let old = run_dir.join("checkpoint.old");
    if new.exists() {
        std::fs::remove_dir_all(&new).map_err(io(&new))?;
    }
    std::fs::create_dir_all(&new).map_err(io(&new))?;
    let state_path = new.join("state.bin");
    std::fs::write(&state_path, state_bytes).map_err(io(&state_path))?;
    pause_for_tests();
    let replay_path = new.join("replay.bin");
    fail_for_tests(&replay_path)?;
    save_replay(&replay_path)?;
    pause_for_tests();
    if current.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        std::fs::rename(&current, &old).map_err(io(&current))?;
    }
    pause_for_tests();
    std::fs::rename(&new, &current).map_err(io(&new))?;
    if old.exists() && !keep_previous {
        std::fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    if let Some(env_step) = keep_weights_at {
        keep_weights(run_dir, &current, env_step)?;
    }
    Ok(())
}

/// Where `keep_checkpoint_weights` keeps the checkpoint of `env_step`'s `state.bin`.
pub fn kept_weights_path(run_dir: &Path, env_step: u64) -> PathBuf {
    run_dir
        .join("checkpoints")
        .join(format!("env-step-{env_step:09}.bin"))
}

/// Keeps the `state.bin` of checkpoint directory `checkpoint` (of `env_step`) under
/// `checkpoints/`: a hard link where the file system has them (no extra disk until the
/// checkpoint moves on), a copy elsewhere, swapped in by a rename.
pub fn keep_weights(
    run_dir: &Path,
    checkpoint: &Path,
    env_step: u64,
) -> Result<(), CheckpointError> {
    let target = kept_weights_path(run_dir, env_step);
    let dir = run_dir.join("checkpoints");
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let source = checkpoint.join("state.bin");
    let tmp = target.with_extension("bin.new");
    if tmp.exists() {
        std::fs::remove_file(&tmp).map_err(io(&tmp))?;
    }
    if std::fs::hard_link(&source, &tmp).is_err() {
        std::fs::copy(&source, &tmp).map_err(io(&tmp))?;
    }
    std::fs::rename(&tmp, &target).map_err(io(&target))
}

/// The env steps and files of the checkpoints kept by `keep_checkpoint_weights`, in
/// step order.
pub fn kept_weights(run_dir: &Path) -> Vec<(u64, PathBuf)> {
    let Ok(entries) = std::fs::read_dir(run_dir.join("checkpoints")) else {
        return Vec::new();
    };
    let mut kept: Vec<(u64, PathBuf)> = entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let step = name.strip_prefix("env-step-")?.strip_suffix(".bin")?;
            Some((step.parse().ok()?, e.path()))
        })
        .collect();
    kept.sort();
    kept
}

/// On resume from checkpoint directory `resumed` (of `env_step`): kept checkpoints from
/// after it (of a branch the resume abandons) go, and its own is kept if a kill came
/// between the checkpoint and its copy.
pub fn reconcile_kept_weights(
    run_dir: &Path,
    resumed: &Path,
    env_step: u64,
    keep: bool,
) -> Result<(), CheckpointError> {
    for (step, path) in kept_weights(run_dir) {
        if step > env_step {
            std::fs::remove_file(&path).map_err(io(&path))?;
        }
    }
    if keep && !kept_weights_path(run_dir, env_step).exists() {
        keep_weights(run_dir, resumed, env_step)?;
    }
    Ok(())
}

/// The earlier checkpoint of a run (`checkpoint.old`: kept by `keep_previous_checkpoint`,
/// or left by a swap that was interrupted), when `checkpoint/` is the last one.
pub fn earlier(run_dir: &Path) -> Option<PathBuf> {
    let dir = run_dir.join("checkpoint.old");
    (run_dir.join("checkpoint/state.bin").exists()
        && dir.join("state.bin").exists()
        && dir.join("replay.bin").exists())
    .then_some(dir)
}

/// Reads the state of a checkpoint directory.
pub fn load_state(dir: &Path) -> Result<TrainState, CheckpointError> {
    load_state_file(&dir.join("state.bin"))
}

/// Reads a `state.bin` (of a checkpoint directory, or one kept under `checkpoints/`).
pub fn load_state_file(path: &Path) -> Result<TrainState, CheckpointError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    decode_state(&bytes).map_err(|reason| CheckpointError::Format {
        path: path.to_path_buf(),
        reason,
    })
}

/// The bytes of `state.bin` for `state`.
pub fn encode_state(state: &TrainState) -> Result<Vec<u8>, String> {
    let payload = Payload {
        config_toml: state.config.to_toml(),
        env_step: state.env_step,
        episode: state.episode,
        next_eval: state.next_eval,
        rng: state.rng.clone(),
        agent: state.agent.clone(),
    };
    let body = bincode::serde::encode_to_vec(&payload, bincode::config::standard())
        .map_err(|e| e.to_string())?;
    Ok(framed(MAGIC, CHECKPOINT_VERSION, &body))
}

/// `body` behind the header: `magic`, `version`, length and CRC-32.
pub(crate) fn framed(magic: [u8; 8], version: u32, body: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER_LEN + body.len());
    bytes.extend_from_slice(&magic);
    bytes.extend_from_slice(&version.to_le_bytes());
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(body).to_le_bytes());
    bytes.extend_from_slice(body);
    bytes
}

/// The version and payload of framed bytes whose magic was checked: the length and the
/// CRC-32 must match the header's.
pub(crate) fn unframed(bytes: &[u8]) -> Result<(u32, &[u8]), String> {
    if bytes.len() < HEADER_LEN {
        return Err(format!(
            "truncated: {} bytes, shorter than the header",
            bytes.len()
        ));
    }
    let field = |at: usize, n: usize| &bytes[at..at + n];
    let version = u32::from_le_bytes(field(8, 4).try_into().expect("4 bytes"));
    let len = u64::from_le_bytes(field(12, 8).try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(field(20, 4).try_into().expect("4 bytes"));
    let body = &bytes[HEADER_LEN..];
    if body.len() as u64 != len {
        return Err(format!(
            "truncated or padded: the header announces {len} payload bytes, the file holds {}",
            body.len()
        ));
    }
    if crc32fast::hash(body) != crc {
        return Err("damaged: the payload's CRC-32 does not match the header's".to_string());
    }
    Ok((version, body))
}

/// Whether the checkpoint directory `dir` is an SPR run's (its `state.bin` begins with
/// SPR's magic).
pub fn is_spr(dir: &Path) -> bool {
    let mut magic = [0u8; 8];
    std::fs::File::open(dir.join("state.bin"))
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
        .is_ok()
        && magic == crate::spr_checkpoint::SPR_MAGIC
}

/// Reads `state.bin`'s bytes; the error says what is wrong with them.
pub fn decode_state(bytes: &[u8]) -> Result<TrainState, String> {
    if bytes.starts_with(&crate::spr_checkpoint::SPR_MAGIC) {
        return Err(
            "an SPR run's checkpoint (algorithm = \"spr\"): `simoun train --resume` continues \
             it; eval and analyze read SAC runs only"
                .to_string(),
        );
    }
    if bytes.len() < HEADER_LEN || bytes[..8] != MAGIC {
        // Format 1 began with bincode's varint 1 and had no magic.
        return Err(if bytes.first() == Some(&1) {
            format!(
                "a checkpoint of format 1, which this build (format {CHECKPOINT_VERSION}) \
                 cannot read; finish that run with the build that started it"
            )
        } else if bytes.len() < HEADER_LEN && MAGIC.starts_with(bytes) {
            format!("truncated: {} bytes, shorter than the header", bytes.len())
        } else {
            "not a simoun checkpoint (no SIMOUNCK header)".to_string()
        });
    }
    let (version, body) = unframed(bytes)?;
    if version != CHECKPOINT_VERSION && version != 2 {
        return Err(format!(
            "checkpoint format {version}, but this build reads formats 2 and {CHECKPOINT_VERSION}"
        ));
    }
    let decoded = if version == 2 {
        bincode::serde::decode_from_slice::<PayloadV2, _>(body, bincode::config::standard())
            .map(|(p, used)| (Payload::from(p), used))
    } else {
        bincode::serde::decode_from_slice::<Payload, _>(body, bincode::config::standard())
    };
    let (payload, used) = decoded.map_err(|e| format!("payload does not decode ({e})"))?;
    if used != body.len() {
        return Err(format!(
            "payload decodes in {used} of its {} bytes",
            body.len()
        ));
    }
    let config = TrainConfig::from_toml(&payload.config_toml, "its config")
        .map_err(|e| format!("its config does not parse ({e})"))?;
    Ok(TrainState {
        version,
        config,
        env_step: payload.env_step,
        episode: payload.episode,
        next_eval: payload.next_eval,
        rng: payload.rng,
        agent: payload.agent,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use simoun_losses::{CuriosityScale, IntrinsicScale};

    /// A pixel run's state: its encoder leaves the interaction's optional keys absent,
    /// which format 1 could write but not read back.
    fn pixel_state() -> TrainState {
        let config = TrainConfig::for_task("cartpole-swingup").unwrap();
        assert!(
            config
                .agent
                .encoder
                .as_ref()
                .unwrap()
                .interaction_key_dim
                .is_none(),
            "the case format 1 lost"
        );
        let mut intrinsic = IntrinsicScale::new(1.0, 0.5, CuriosityScale::MaxRatio);
        intrinsic.extrinsic_max = 0.75;
        TrainState {
            version: CHECKPOINT_VERSION,
            config,
            env_step: 20_000,
            episode: 20,
            next_eval: 30_000,
            rng: TrainRng::new(7),
            agent: AgentSnapshot {
                modules: vec![("critic".into(), (0..200u8).collect())],
                optimizers: vec![("encoder".into(), vec![9; 40])],
                generators: vec![("augmentation".into(), vec![3; 56])],
                intrinsic,
                updates: 2_375,
            },
        }
    }

    #[test]
    fn a_pixel_state_round_trips() {
        let state = pixel_state();
        let bytes = encode_state(&state).unwrap();
        assert_eq!(&bytes[..8], b"SIMOUNCK");
        assert_eq!(decode_state(&bytes).unwrap(), state);
    }

    #[test]
    fn a_config_written_without_a_later_key_still_loads() {
        let state = pixel_state();
        let toml = state.config.to_toml();
        let without: String = toml
            .lines()
            .filter(|l| !l.starts_with("eval_video"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(without, toml, "the key was present to remove");
        let payload = Payload {
            config_toml: without,
            env_step: 1,
            episode: 0,
            next_eval: 0,
            rng: state.rng.clone(),
            agent: state.agent.clone(),
        };
        let body = bincode::serde::encode_to_vec(&payload, bincode::config::standard()).unwrap();
        let loaded = decode_state(&framed(MAGIC, CHECKPOINT_VERSION, &body)).unwrap();
        assert!(!loaded.config.eval_video, "a missing key takes its default");
        assert_eq!(loaded.config.agent, state.config.agent);
    }

    #[test]
    fn damage_anywhere_is_reported_not_decoded() {
        let bytes = encode_state(&pixel_state()).unwrap();
        for cut in [
            0,
            3,
            8,
            HEADER_LEN - 1,
            HEADER_LEN,
            HEADER_LEN + 17,
            bytes.len() - 1,
        ] {
            let err = decode_state(&bytes[..cut]).unwrap_err();
            assert!(
                err.contains("truncated") || err.contains("not a simoun checkpoint"),
                "cut at {cut}: {err}"
            );
        }
        let mut flips = 0;
        for at in (HEADER_LEN..bytes.len()).step_by(97) {
            let mut flipped = bytes.clone();
            flipped[at] ^= 0x10;
            let err = decode_state(&flipped).unwrap_err();
            assert!(err.contains("CRC-32"), "byte {at}: {err}");
            flips += 1;
        }
        eprintln!(
            "state.bin of {} bytes: 7 cuts and {flips} bit flips refused",
            bytes.len()
        );
        let mut wrong_magic = bytes.clone();
        wrong_magic[2] ^= 1;
        assert!(
            decode_state(&wrong_magic)
                .unwrap_err()
                .contains("not a simoun")
        );
        let mut future = bytes;
        future[8] = 4;
        assert!(decode_state(&future).unwrap_err().contains("format 4"));
    }

    #[test]
    fn a_resume_drops_later_kept_weights_and_keeps_its_own() {
        let run = std::env::temp_dir().join(format!("simoun-kept-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&run);
        let resumed = run.join("checkpoint.old");
        std::fs::create_dir_all(&resumed).unwrap();
        std::fs::write(resumed.join("state.bin"), b"the state of 2000").unwrap();
        std::fs::create_dir_all(run.join("checkpoints")).unwrap();
        std::fs::write(kept_weights_path(&run, 1000), b"1000").unwrap();
        std::fs::write(kept_weights_path(&run, 3000), b"3000").unwrap();
        reconcile_kept_weights(&run, &resumed, 2000, true).unwrap();
        let steps: Vec<u64> = kept_weights(&run).into_iter().map(|(s, _)| s).collect();
        assert_eq!(steps, [1000, 2000], "3000 was of the abandoned branch");
        assert_eq!(
            std::fs::read(kept_weights_path(&run, 2000)).unwrap(),
            b"the state of 2000"
        );
        reconcile_kept_weights(&run, &resumed, 1000, false).unwrap();
        let steps: Vec<u64> = kept_weights(&run).into_iter().map(|(s, _)| s).collect();
        assert_eq!(
            steps,
            [1000],
            "without keep_checkpoint_weights nothing is added"
        );
        let _ = std::fs::remove_dir_all(run);
    }

    #[test]
    fn a_format_one_checkpoint_is_named() {
        let err = decode_state(&[
            1, 0, 17, 99, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4,
        ])
        .unwrap_err();
        assert!(err.contains("format 1"), "{err}");
    }

    #[test]
    fn a_format_two_checkpoint_loads_without_generators() {
        #[derive(Serialize)]
        struct SnapshotV2<'a> {
            modules: &'a [(String, Vec<u8>)],
            optimizers: &'a [(String, Vec<u8>)],
            intrinsic: &'a simoun_losses::IntrinsicScale,
            updates: u64,
        }
        let state = pixel_state();
        let a = &state.agent;
        let body = bincode::serde::encode_to_vec(
            (
                state.config.to_toml(),
                state.env_step,
                state.episode,
                state.next_eval,
                &state.rng,
                SnapshotV2 {
                    modules: &a.modules,
                    optimizers: &a.optimizers,
                    intrinsic: &a.intrinsic,
                    updates: a.updates,
                },
            ),
            bincode::config::standard(),
        )
        .unwrap();
        let loaded = decode_state(&framed(MAGIC, 2, &body)).unwrap();
        assert_eq!(loaded.version, 2);
        assert!(loaded.agent.generators.is_empty());
        assert_eq!(loaded.agent.modules, a.modules);
        assert_eq!(loaded.env_step, state.env_step);
    }
}
