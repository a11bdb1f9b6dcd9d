//! Saving and loading a buffer: a bincode header (magic, format version, config,
//! counters, element type) and its CRC-32, the raw arrays, and their CRC-32, written
//! atomically. The header is checked before any array is allocated, so a damaged size
//! is reported instead of attempted.

use crate::{ReplayBuffer, ReplayConfig, ReplayError};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

const MAGIC: [u8; 8] = *b"SIMOUNRB";
/// Bumped whenever the on-disk layout changes. Format 1 had no CRCs; it still loads.
pub const FORMAT_VERSION: u32 = 2;

/// The most bytes a header can take (its config and counters are a few dozen).
const HEADER_LIMIT: usize = 4096;

/// A writer that hashes what passes through it.
struct Hashing<W> {
    inner: W,
    crc: crc32fast::Hasher,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.crc.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// A reader that hashes what passes through it.
struct HashingRead<R> {
    inner: R,
    crc: crc32fast::Hasher,
}

impl<R: Read> HashingRead<R> {
    /// Whether the next 4 bytes (not hashed) are the CRC-32 of what was read since the
    /// last check; the hash restarts for what follows.
    fn matches_stored_crc(&mut self) -> std::io::Result<bool> {
        let computed = std::mem::replace(&mut self.crc, crc32fast::Hasher::new()).finalize();
        let mut stored = [0u8; 4];
        self.inner.read_exact(&mut stored)?;
        Ok(u32::from_le_bytes(stored) == computed)
    }
}

impl<R: Read> Read for HashingRead<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.crc.update(&buf[..n]);
        Ok(n)
    }
}

/// Frame values that can be written to disk (u8 pixels, f32 states).
pub trait Element: Copy + Default {
    /// Name stored in the header, checked on load.
    const NAME: &'static str;
    /// Bytes per value.
    const SIZE: usize;
    /// Little-endian bytes of `values` appended to `out`.
    fn write_le(values: &[Self], out: &mut Vec<u8>);
    /// Values from little-endian bytes.
    fn read_le(bytes: &[u8], out: &mut [Self]);
}

impl Element for u8 {
    const NAME: &'static str = "u8";
    const SIZE: usize = 1;
    fn write_le(values: &[Self], out: &mut Vec<u8>) {
        out.extend_from_slice(values);
    }
    fn read_le(bytes: &[u8], out: &mut [Self]) {
        out.copy_from_slice(bytes);
    }
}

impl Element for f32 {
    const NAME: &'static str = "f32";
    const SIZE: usize = 4;
    fn write_le(values: &[Self], out: &mut Vec<u8>) {
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    fn read_le(bytes: &[u8], out: &mut [Self]) {
        for (o, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
            *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Header {
    magic: [u8; 8],
    version: u32,
    element: String,
    config: ReplayConfig,
    slots: u64,
    total: u64,
    transitions: u64,
    open: bool,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ReplayError + '_ {
    move |source| ReplayError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn write_chunked<T: Element>(
    w: &mut impl Write,
    values: &[T],
    path: &Path,
) -> Result<(), ReplayError> {
    let mut buf = Vec::with_capacity(1 << 20);
    for chunk in values.chunks((1 << 20) / T::SIZE) {
        buf.clear();
        T::write_le(chunk, &mut buf);
        w.write_all(&buf).map_err(io(path))?;
    }
    Ok(())
}

fn read_chunked<T: Element>(
    r: &mut impl Read,
    values: &mut [T],
    path: &Path,
) -> Result<(), ReplayError> {
    let mut buf = vec![0u8; 1 << 20];
    for chunk in values.chunks_mut((1 << 20) / T::SIZE) {
        let bytes = &mut buf[..chunk.len() * T::SIZE];
        r.read_exact(bytes).map_err(|e| ReplayError::Format {
            path: path.to_path_buf(),
            reason: format!("truncated file ({e})"),
        })?;
        T::read_le(bytes, chunk);
    }
    Ok(())
}

impl<T: Element> ReplayBuffer<T> {
    /// Writes the buffer to `path` atomically (a temporary file renamed over it), so a
    /// crash leaves either the old file or the new one.
    pub fn save(&self, path: &Path) -> Result<(), ReplayError> {
        let tmp = path.with_extension("partial");
        let file = File::create(&tmp).map_err(io(&tmp))?;
        let mut w = BufWriter::new(file);
        let header = Header {
            magic: MAGIC,
            version: FORMAT_VERSION,
            element: T::NAME.into(),
            config: self.config.clone(),
            slots: self.flags.len() as u64,
            total: self.total,
            transitions: self.transitions,
            open: self.open,
        };
        let header_bytes = bincode::serde::encode_to_vec(&header, bincode::config::standard())
            .map_err(|e| ReplayError::Format {
                path: tmp.clone(),
                reason: e.to_string(),
            })?;
        w.write_all(&header_bytes).map_err(io(&tmp))?;
        w.write_all(&crc32fast::hash(&header_bytes).to_le_bytes())
            .map_err(io(&tmp))?;
        let mut w = Hashing {
            inner: w,
            crc: crc32fast::Hasher::new(),
        };
        // Slots are filled in order until the ring wraps: only the used prefix is written.
        let used = self.used_slots();
        let (n, a) = (self.config.frame_len, self.config.action_dim);
        write_chunked(&mut w, &self.frames[..used * n], &tmp)?;
        write_chunked(&mut w, &self.actions[..used * a], &tmp)?;
        write_chunked(&mut w, &self.rewards[..used], &tmp)?;
        w.write_all(&self.flags[..used]).map_err(io(&tmp))?;
        let steps: Vec<u8> = self.step_in_episode[..used]
            .iter()
            .flat_map(|s| s.to_le_bytes())
            .collect();
        w.write_all(&steps).map_err(io(&tmp))?;
        let before: Vec<u8> = self.transitions_before[..used]
            .iter()
            .flat_map(|s| s.to_le_bytes())
            .collect();
        w.write_all(&before).map_err(io(&tmp))?;
        let Hashing { inner: mut w, crc } = w;
        w.write_all(&crc.finalize().to_le_bytes())
            .map_err(io(&tmp))?;
        let file = w.into_inner().map_err(|e| io(&tmp)(e.into_error()))?;
        file.sync_all().map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))?;
        Ok(())
    }

    /// Reads a buffer written by [`ReplayBuffer::save`], checking the magic, the format
    /// version, the element type and, when given, that its config equals `expected`.
    pub fn load(path: &Path, expected: Option<&ReplayConfig>) -> Result<Self, ReplayError> {
        let format = |reason: String| ReplayError::Format {
            path: path.to_path_buf(),
            reason,
        };
        let file = File::open(path).map_err(io(path))?;
        let mut r = HashingRead {
            inner: BufReader::new(file),
            crc: crc32fast::Hasher::new(),
        };
        let limited = bincode::config::standard().with_limit::<HEADER_LIMIT>();
        let header: Header =
            bincode::serde::decode_from_std_read(&mut r, limited).map_err(|e| {
                format(format!(
                    "not a simoun replay file, or a damaged header ({e})"
                ))
            })?;
        if header.magic != MAGIC {
            return Err(format("not a simoun replay file (bad magic)".into()));
        }
        if header.version != FORMAT_VERSION && header.version != 1 {
            return Err(format(format!(
                "format version {} but this build reads versions 1 and {FORMAT_VERSION}",
                header.version
            )));
        }
        let checked = header.version >= 2;
        if checked
            && !r
                .matches_stored_crc()
                .map_err(|e| format(format!("truncated file ({e})")))?
        {
            return Err(format(
                "damaged header: its CRC-32 does not match (nothing was allocated)".into(),
            ));
        }
        if header.element != T::NAME {
            return Err(format(format!(
                "stores {} frames, expected {}",
                header.element,
                T::NAME
            )));
        }
        if let Some(expected) = expected
            && &header.config != expected
        {
            return Err(format(format!(
                "config {:?} does not match the run's {:?}",
                header.config, expected
            )));
        }
        let mut buffer = Self::new(header.config)?;
        if buffer.flags.len() as u64 != header.slots {
            return Err(format("slot count does not match the config".into()));
        }
        buffer.total = header.total;
        let used = buffer.used_slots();
        let (n, a) = (buffer.config.frame_len, buffer.config.action_dim);
        read_chunked(&mut r, &mut buffer.frames[..used * n], path)?;
        read_chunked(&mut r, &mut buffer.actions[..used * a], path)?;
        read_chunked(&mut r, &mut buffer.rewards[..used], path)?;
        r.read_exact(&mut buffer.flags[..used])
            .map_err(|e| format(format!("truncated file ({e})")))?;
        let mut steps = vec![0u8; used * 4];
        r.read_exact(&mut steps)
            .map_err(|e| format(format!("truncated file ({e})")))?;
        for (s, b) in buffer.step_in_episode.iter_mut().zip(steps.chunks_exact(4)) {
            *s = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        let mut before = vec![0u8; used * 8];
        r.read_exact(&mut before)
            .map_err(|e| format(format!("truncated file ({e})")))?;
        for (s, b) in buffer
            .transitions_before
            .iter_mut()
            .zip(before.chunks_exact(8))
        {
            *s = u64::from_le_bytes(b.try_into().expect("8-byte chunk"));
        }
        if checked {
            if !r
                .matches_stored_crc()
                .map_err(|e| format(format!("truncated file ({e})")))?
            {
                return Err(format(
                    "damaged: the stored transitions' CRC-32 does not match".into(),
                ));
            }
            let mut rest = [0u8; 1];
            if r.inner.read(&mut rest).map_err(io(path))? != 0 {
                return Err(format("bytes after the end of the buffer".into()));
            }
        }
        buffer.transitions = header.transitions;
        buffer.open = header.open;
        Ok(buffer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_format_one_file_without_crcs_still_loads() {
        let config = ReplayConfig {
            capacity: 50,
            frame_len: 2,
            stack: 2,
            action_dim: 1,
        };
        let mut buffer = ReplayBuffer::<f32>::new(config).unwrap();
        buffer.start_episode(&[0.5, 1.5]).unwrap();
        for i in 0..5 {
            let v = i as f32;
            buffer.push(&[v], v, false, &[v, -v]).unwrap();
        }
        let dir = std::env::temp_dir().join(format!("simoun-replay-v1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("replay.bin");
        buffer.save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let (mut header, used): (Header, usize) =
            bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
        assert_eq!(header.version, 2);
        header.version = 1;
        let mut v1 = bincode::serde::encode_to_vec(&header, bincode::config::standard()).unwrap();
        v1.extend_from_slice(&bytes[used + 4..bytes.len() - 4]);
        std::fs::write(&path, &v1).unwrap();
        let loaded = ReplayBuffer::<f32>::load(&path, None).unwrap();
        assert_eq!(loaded.len(), buffer.len());
        for seq in 0..buffer.total_frames() {
            assert_eq!(loaded.get(seq), buffer.get(seq));
        }
        let _ = std::fs::remove_dir_all(dir);
    }
}
