//! Checkpoint files: everything a run needs to continue bit for bit.
//!
//! Layout: magic `MPSCKPT\0` (8 bytes), format version (u32 LE), payload length
//! (u64 LE), CRC-32 of the payload (u32 LE), then the payload: a [`Snapshot`] encoded
//! by bincode 2 (serde, standard configuration). Files are written atomically:
//! temporary file in the same folder, fsync, rename, fsync of the folder.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::Override;
use crate::table::ParticleTable;

pub const MAGIC: &[u8; 8] = b"MPSCKPT\0";
pub const FORMAT_VERSION: u32 = 1;
const HEADER: usize = 8 + 4 + 8 + 4;

/// The serialised state of a run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Snapshot {
    /// The case's YAML text as the user wrote it, and the overrides applied to it.
    pub config_text: String,
    pub config_file: String,
    pub overrides: Vec<Override>,
    /// Identifies the run; also a global attribute of its NetCDF result.
    pub run_id: String,
    pub step: u64,
    pub time: f64,
    pub table: ParticleTable,
    /// Each stage's state, bincode-encoded, in chain order.
    pub stage_states: Vec<Vec<u8>>,
    /// Frames on the `output.every` grid written so far (frame k is at t ≥ k·every).
    pub frames_on_grid: u64,
    /// Simulated time of the next time-based checkpoint.
    pub next_checkpoint_time: f64,
    /// NetCDF particle capacity.
    pub capacity: usize,
    /// Wall seconds spent before this checkpoint (all sessions of the run).
    pub wall_seconds: f64,
    /// Δt statistics so far: (smallest, largest, last).
    pub dt_stats: (f64, f64, f64),
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: cannot read the checkpoint: {cause}")]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: cannot write the checkpoint: {cause}")]
    Write {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: not an mpscast checkpoint (wrong magic bytes)")]
    NotACheckpoint { path: PathBuf },
    #[error("{path}: checkpoint format version {found}, this mpscast reads version {expected}")]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
    #[error("{path}: truncated checkpoint: the header announces {expected} payload bytes, the file has {found}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    #[error("{path}: corrupted checkpoint: checksum {found:08x} does not match {expected:08x}")]
    Corrupted {
        path: PathBuf,
        expected: u32,
        found: u32,
    },
    #[error("{path}: the checkpoint payload does not decode: {message}")]
    Decode { path: PathBuf, message: String },
}

/// Encodes a snapshot with its header.
pub fn encode(s: &Snapshot) -> Vec<u8> {
    let payload =
        bincode::serde::encode_to_vec(s, bincode::config::standard()).expect("snapshot encodes");
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Decodes and checks a checkpoint's bytes.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Snapshot, CheckpointError> {
    let p = || path.to_path_buf();
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path: p() });
    }
    if bytes.len() < HEADER {
        return Err(CheckpointError::Truncated {
            path: p(),
            expected: 0,
            found: 0,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path: p(),
            found: version,
            expected: FORMAT_VERSION,
        });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    let crc = u32::from_le_bytes(bytes[20..24].try_into().unwrap());
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != len {
        return Err(CheckpointError::Truncated {
            path: p(),
            expected: len,
            found: payload.len() as u64,
        });
    }
    let found = crc32fast::hash(payload);
    if found != crc {
        return Err(CheckpointError::Corrupted {
            path: p(),
            expected: crc,
            found,
        });
    }
    let (s, used): (Snapshot, usize) =
        bincode::serde::decode_from_slice(payload, bincode::config::standard()).map_err(|e| {
            CheckpointError::Decode {
                path: p(),
                message: e.to_string(),
            }
        })?;
    if used != payload.len() {
        return Err(CheckpointError::Decode {
            path: p(),
            message: format!("{} trailing bytes", payload.len() - used),
        });
    }
    s.table
        .check_consistent()
        .map_err(|message| CheckpointError::Decode { path: p(), message })?;
    Ok(s)
}

pub fn read(path: &Path) -> Result<Snapshot, CheckpointError> {
    let bytes = fs::read(path).map_err(|source| CheckpointError::Read {
        path: path.to_path_buf(),
        cause: source,
    })?;
    decode(&bytes, path)
}

/// Writes `bytes` to `path` atomically: a reader sees the old file or the new one,
/// never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp",
        path.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("checkpoint")
    ));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes a checkpoint named after its step into `dir` and keeps the newest `keep`.
pub fn write(dir: &Path, s: &Snapshot, keep: usize) -> Result<PathBuf, CheckpointError> {
    let path = dir.join(format!("step_{:010}.ckpt", s.step));
    write_atomic(&path, &encode(s)).map_err(|source| CheckpointError::Write {
        path: path.clone(),
        cause: source,
    })?;
    let mut old = list(dir);
    old.retain(|p| p != &path);
    let n = old.len();
    if n + 1 > keep {
        for p in &old[..n + 1 - keep] {
            let _ = fs::remove_file(p);
        }
    }
    Ok(path)
}

/// Checkpoints in `dir`, oldest first.
pub fn list(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("step_") && n.ends_with(".ckpt"))
        })
        .collect();
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap() -> Snapshot {
        let mut t = ParticleTable::new(2);
        t.push(crate::table::Particle {
            kind: crate::table::Kind::Liquid,
            material: 0,
            position: vec![0.5, 0.25],
            velocity: vec![0.0, -1.0],
            mass: 1.0,
            enthalpy: 2.0,
            temperature: 3.0,
            solid_fraction: 0.0,
            density: 1000.0,
            r0: 0.01,
        });
        Snapshot {
            config_text: "x: 1\n".into(),
            config_file: "case.yaml".into(),
            overrides: vec![],
            run_id: "abc".into(),
            step: 7,
            time: 0.125,
            table: t,
            stage_states: vec![vec![1, 2, 3]],
            frames_on_grid: 2,
            next_checkpoint_time: 1.0,
            capacity: 1,
            wall_seconds: 0.5,
            dt_stats: (0.1, 0.2, 0.15),
        }
    }

    #[test]
    fn round_trip() {
        let s = snap();
        let b = encode(&s);
        let back = decode(&b, Path::new("x")).unwrap();
        // NaN freezing records: compare through the encoding.
        assert_eq!(encode(&back), b);
    }

    #[test]
    fn refuses_truncated_corrupted_and_foreign() {
        let b = encode(&snap());
        let p = Path::new("c.ckpt");
        assert!(matches!(
            decode(&b[..b.len() - 3], p),
            Err(CheckpointError::Truncated { .. })
        ));
        let mut c = b.clone();
        let last = c.len() - 1;
        c[last] ^= 0x40;
        assert!(matches!(
            decode(&c, p),
            Err(CheckpointError::Corrupted { .. })
        ));
        let mut v = b.clone();
        v[8] = 9;
        assert!(matches!(
            decode(&v, p),
            Err(CheckpointError::Version { found: 9, .. })
        ));
        assert!(matches!(
            decode(b"hello world, not a checkpoint", p),
            Err(CheckpointError::NotACheckpoint { .. })
        ));
    }
}
