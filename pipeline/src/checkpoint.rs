//! Checkpoint files: everything a run needs to continue bit for bit.
//!
//! Layout (format 3; format 2 the same): magic `MPSCKPT\0` (8 bytes), format version (u32 LE), the
//! layout fingerprint of [`Snapshot`] (u64 LE, [`crate::layout`]), payload length
//! (u64 LE), CRC-32 of the payload (u32 LE), then the payload: a [`Snapshot`] encoded
//! by bincode 2 (serde, standard configuration), which carries each stage's state
//! with the fingerprint of its layout. Files are written atomically: temporary file
//! in the same folder, fsync, rename, fsync of the folder.
//!
//! Format policy: a checkpoint resumes only into the layouts it was written with. A
//! reader refuses another snapshot fingerprint, and the driver refuses a stage whose
//! state's fingerprint differs, naming the stage, unless the stage migrates that
//! format or that layout (`Stage::migrate_layout`). Format 1 (before fingerprints) is read by [`v1`]'s migration: the snapshot
//! as it was, and each stage's state through `Stage::migrate_state`. Format 2 (before
//! the count of particles removed at the domain's bounds) is read by [`v2`]'s: no
//! particle had been removed, and the stages' states are format 3's.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::chain::Removed;
use crate::config::Override;
use crate::table::ParticleTable;

pub const MAGIC: &[u8; 8] = b"MPSCKPT\0";
pub const FORMAT_VERSION: u32 = 3;
const HEADER: usize = 8 + 4 + 8 + 8 + 4;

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
    /// Each stage's name and the layout fingerprint of its state, in chain order.
    pub stage_layouts: Vec<(String, u64)>,
    /// The particles removed at the domain's bounds so far.
    pub removed: Removed,
    /// The format the file was written in (not stored: set by the reader).
    #[serde(skip)]
    pub format_version: u32,
}

/// The layout fingerprint of [`Snapshot`] (with the table), in every format-3 header.
pub fn snapshot_layout() -> u64 {
    crate::layout::fingerprint::<Snapshot>()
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
    #[error(
        "{path}: checkpoint format version {found}, this mpscast reads versions 1 to {expected}"
    )]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
    #[error("{path}: the checkpoint's run layout (table and counters) is {found:016x}, this mpscast's is {expected:016x}: it was written by another version, with no migration between them")]
    Layout {
        path: PathBuf,
        found: u64,
        expected: u64,
    },
    #[error("{path}: truncated checkpoint: the header announces {expected} payload bytes, the file has {found}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    #[error("{path}: truncated checkpoint: its header is cut off ({found} of {expected} bytes)")]
    HeaderCut {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    #[error("{path}: the checkpoint has {extra} bytes after the {expected} payload bytes its header announces (another file appended to it?)")]
    Trailing {
        path: PathBuf,
        expected: u64,
        extra: u64,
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
    out.extend_from_slice(&snapshot_layout().to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Decodes `bytes` with bincode, allowing it to claim no more memory than such bytes
/// can hold (8 × their length, the widest a varint grows, plus 1 MiB; rounded up to
/// a power of 8, since each limit is a type of its own): a length field that claims
/// more (a damaged or forged file) is an error, not an allocation.
pub fn decode_bounded<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
) -> Result<(T, usize), bincode::error::DecodeError> {
    let need = (bytes.len() as u64)
        .saturating_mul(8)
        .saturating_add(1 << 20);
    macro_rules! within {
        ($($k:literal),*) => {
            $(
                if need <= 1u64 << $k {
                    return bincode::serde::decode_from_slice(
                        bytes,
                        bincode::config::standard().with_limit::<{ 1usize << $k }>(),
                    );
                }
            )*
        };
    }
    within!(21, 24, 27, 30, 33, 36, 39);
    bincode::serde::decode_from_slice(
        bytes,
        bincode::config::standard().with_limit::<{ 1usize << 44 }>(),
    )
}

/// Decodes and checks a checkpoint's bytes.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Snapshot, CheckpointError> {
    let p = || path.to_path_buf();
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path: p() });
    }
    if bytes.len() < 12 {
        return Err(CheckpointError::HeaderCut {
            path: p(),
            expected: 12,
            found: bytes.len() as u64,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    let header = match version {
        1 => v1::HEADER,
        2 | FORMAT_VERSION => HEADER,
        _ => {
            return Err(CheckpointError::Version {
                path: p(),
                found: version,
                expected: FORMAT_VERSION,
            })
        }
    };
    if bytes.len() < header {
        return Err(CheckpointError::HeaderCut {
            path: p(),
            expected: header as u64,
            found: bytes.len() as u64,
        });
    }
    let at = header - 12;
    if version >= 2 {
        let found = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
        let expected = if version == 2 {
            crate::layout::fingerprint::<v2::Snapshot>()
        } else {
            snapshot_layout()
        };
        if found != expected {
            return Err(CheckpointError::Layout {
                path: p(),
                found,
                expected,
            });
        }
    }
    let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
    let crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
    let payload = &bytes[header..];
    if payload.len() as u64 > len {
        return Err(CheckpointError::Trailing {
            path: p(),
            expected: len,
            extra: payload.len() as u64 - len,
        });
    }
    if (payload.len() as u64) < len {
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
    let decoded = if version == 1 {
        v1::decode(payload).map(|(s, used)| (s.into(), used))
    } else if version == 2 {
        decode_bounded::<v2::Snapshot>(payload).map(|(s, used)| (s.into(), used))
    } else {
        decode_bounded::<Snapshot>(payload)
    };
    let (mut s, used) = decoded.map_err(|e| CheckpointError::Decode {
        path: p(),
        message: match e {
            bincode::error::DecodeError::LimitExceeded => {
                "a length in it claims more memory than a file of its size can hold (a damaged or forged file)".into()
            }
            e => e.to_string(),
        },
    })?;
    s.format_version = version;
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
    let err = |source| CheckpointError::Read {
        path: path.to_path_buf(),
        cause: source,
    };
    // a device or pipe (/dev/zero) would be read without end
    let meta = fs::metadata(path).map_err(err)?;
    if !meta.is_file() {
        return Err(err(std::io::Error::other("not a regular file")));
    }
    let bytes = fs::read(path).map_err(err)?;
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

/// Format 1, as 84cd33e and before wrote it: a 24-byte header without the layout
/// fingerprint, and a snapshot without the stages' layouts.
pub mod v1 {
    use serde::Deserialize;

    use crate::config::Override;
    use crate::table::ParticleTable;

    pub const HEADER: usize = 8 + 4 + 8 + 4;

    /// The snapshot of format 1, field for field.
    #[derive(Deserialize)]
    pub struct Snapshot {
        pub config_text: String,
        pub config_file: String,
        pub overrides: Vec<Override>,
        pub run_id: String,
        pub step: u64,
        pub time: f64,
        pub table: ParticleTable,
        pub stage_states: Vec<Vec<u8>>,
        pub frames_on_grid: u64,
        pub next_checkpoint_time: f64,
        pub capacity: usize,
        pub wall_seconds: f64,
        pub dt_stats: (f64, f64, f64),
    }

    pub fn decode(payload: &[u8]) -> Result<(Snapshot, usize), bincode::error::DecodeError> {
        super::decode_bounded(payload)
    }

    /// The stages' layouts are not known for format 1: each stage's state goes
    /// through its own migration when the run is restored.
    impl From<Snapshot> for super::Snapshot {
        fn from(s: Snapshot) -> Self {
            super::Snapshot {
                config_text: s.config_text,
                config_file: s.config_file,
                overrides: s.overrides,
                run_id: s.run_id,
                step: s.step,
                time: s.time,
                table: s.table,
                stage_states: s.stage_states,
                frames_on_grid: s.frames_on_grid,
                next_checkpoint_time: s.next_checkpoint_time,
                capacity: s.capacity,
                wall_seconds: s.wall_seconds,
                dt_stats: s.dt_stats,
                stage_layouts: vec![],
                removed: crate::chain::Removed::default(),
                format_version: 1,
            }
        }
    }
}

/// Format 2: format 3 without the count of removed particles.
pub mod v2 {
    use serde::Deserialize;

    use crate::chain::Removed;
    use crate::config::Override;
    use crate::table::ParticleTable;

    /// The snapshot of format 2, field for field (its layout fingerprint is the one
    /// format-2 headers carry).
    #[derive(Deserialize)]
    pub struct Snapshot {
        pub config_text: String,
        pub config_file: String,
        pub overrides: Vec<Override>,
        pub run_id: String,
        pub step: u64,
        pub time: f64,
        pub table: ParticleTable,
        pub stage_states: Vec<Vec<u8>>,
        pub frames_on_grid: u64,
        pub next_checkpoint_time: f64,
        pub capacity: usize,
        pub wall_seconds: f64,
        pub dt_stats: (f64, f64, f64),
        pub stage_layouts: Vec<(String, u64)>,
    }

    /// No run before format 3 removed particles.
    impl From<Snapshot> for super::Snapshot {
        fn from(s: Snapshot) -> Self {
            super::Snapshot {
                config_text: s.config_text,
                config_file: s.config_file,
                overrides: s.overrides,
                run_id: s.run_id,
                step: s.step,
                time: s.time,
                table: s.table,
                stage_states: s.stage_states,
                frames_on_grid: s.frames_on_grid,
                next_checkpoint_time: s.next_checkpoint_time,
                capacity: s.capacity,
                wall_seconds: s.wall_seconds,
                dt_stats: s.dt_stats,
                stage_layouts: s.stage_layouts,
                removed: Removed::default(),
                format_version: 2,
            }
        }
    }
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
            stage_layouts: vec![("s".into(), 1)],
            removed: crate::chain::Removed::default(),
            format_version: FORMAT_VERSION,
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
