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
//!
//! A run over ranks writes its checkpoint in pieces (design §9): each rank writes its
//! own rows to `step_N.ckpt.rankK` (magic `MPSCKPCE`, then the same header as above
//! with the layout of [`ParticleTable`], the payload a table), and the first rank then
//! writes the manifest `step_N.ckpt` (magic `MPSCKMAN`, the header with the layout
//! of [`Manifest`]): the snapshot without rows, the split, and each piece's row
//! count, length and CRC. The manifest is written last, so a checkpoint whose
//! manifest exists has all its pieces. [`read`] puts the pieces back together into
//! one table in id order, the table one process would hold: any reader takes either
//! kind of checkpoint.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::chain::Removed;
use crate::config::Override;
use crate::table::ParticleTable;

pub const MAGIC: &[u8; 8] = b"MPSCKPT\0";
/// The magic bytes of a run over ranks' manifest, and of a rank's piece.
pub const MANIFEST_MAGIC: &[u8; 8] = b"MPSCKMAN";
pub const PIECE_MAGIC: &[u8; 8] = b"MPSCKPCE";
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

/// The layout fingerprints of [`Manifest`] and of a piece's [`ParticleTable`].
pub fn manifest_layout() -> u64 {
    static L: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *L.get_or_init(crate::layout::fingerprint::<Manifest>)
}
pub fn piece_layout() -> u64 {
    static L: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *L.get_or_init(crate::layout::fingerprint::<ParticleTable>)
}

/// The checkpoint of a run over ranks, without its rows, which are in the pieces.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// The run's snapshot; its table has no rows (its dimension and next id only).
    pub snapshot: Snapshot,
    /// The ranks' boxes, as the split encodes them, so that a run resumed on as many
    /// ranks takes the same steps.
    pub split: Vec<u8>,
    /// Rank k's piece, in rank order.
    pub pieces: Vec<Piece>,
}

/// What the manifest knows of a rank's piece, to check it against.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Piece {
    pub rows: u64,
    /// Payload bytes and their CRC-32.
    pub bytes: u64,
    pub checksum: u32,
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
    #[error("{path}: piece {rank} of the checkpoint {manifest}: {message}")]
    Piece {
        path: PathBuf,
        manifest: PathBuf,
        rank: usize,
        message: String,
    },
}

/// Encodes a snapshot with its header.
pub fn encode(s: &Snapshot) -> Vec<u8> {
    seal(MAGIC, snapshot_layout(), &bincode_of(s))
}

fn bincode_of<T: Serialize>(v: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(v, bincode::config::standard()).expect("encodes")
}

/// `payload` behind the format-3 header: `magic`, the version, `layout`, the
/// payload's length and CRC-32.
fn seal(magic: &[u8; 8], layout: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(magic);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&layout.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// The payload of what [`seal`] wrote, each part of the header checked (format 3
/// only: pieces and manifests have no older format).
fn unseal<'a>(
    bytes: &'a [u8],
    magic: &[u8; 8],
    layout: u64,
    path: &Path,
) -> Result<&'a [u8], CheckpointError> {
    let p = || path.to_path_buf();
    if bytes.len() < 8 || &bytes[..8] != magic {
        return Err(CheckpointError::NotACheckpoint { path: p() });
    }
    if bytes.len() < HEADER {
        return Err(CheckpointError::HeaderCut {
            path: p(),
            expected: HEADER as u64,
            found: bytes.len() as u64,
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
    let found = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    if found != layout {
        return Err(CheckpointError::Layout {
            path: p(),
            found,
            expected: layout,
        });
    }
    payload_of(bytes, 20, HEADER, path)
}

/// The payload after a header of `header` bytes whose length and CRC-32 are at byte
/// `at`, checked against both.
fn payload_of<'a>(
    bytes: &'a [u8],
    at: usize,
    header: usize,
    path: &Path,
) -> Result<&'a [u8], CheckpointError> {
    let p = || path.to_path_buf();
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
    Ok(payload)
}

/// Decodes the whole of `payload` as a `T`.
fn decode_all<T: serde::de::DeserializeOwned>(
    payload: &[u8],
    path: &Path,
) -> Result<T, CheckpointError> {
    let (v, used) = decode_bounded::<T>(payload).map_err(|e| CheckpointError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    if used != payload.len() {
        return Err(CheckpointError::Decode {
            path: path.to_path_buf(),
            message: format!("{} trailing bytes", payload.len() - used),
        });
    }
    Ok(v)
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
    let payload = payload_of(bytes, at, header, path)?;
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

/// The bytes of the checkpoint file `path`.
fn read_checkpoint_bytes(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    read_bytes(path).map_err(|cause| CheckpointError::Read {
        path: path.to_path_buf(),
        cause,
    })
}

/// The bytes of the regular file `path`.
fn read_bytes(path: &Path) -> std::io::Result<Vec<u8>> {
    // a device or pipe (/dev/zero) would be read without end
    if !fs::metadata(path)?.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    fs::read(path)
}

/// The checkpoint at `path`, whole: a run over ranks' pieces put back together into
/// one table in id order.
pub fn read(path: &Path) -> Result<Snapshot, CheckpointError> {
    let bytes = read_checkpoint_bytes(path)?;
    if !bytes.starts_with(MANIFEST_MAGIC) {
        return decode(&bytes, path);
    }
    let m = decode_manifest(&bytes, path)?;
    let pieces = (0..m.pieces.len())
        .map(|k| read_piece(path, &m, k))
        .collect::<Result<Vec<_>, _>>()?;
    let t = ParticleTable::merged(m.snapshot.table.dim, m.snapshot.table.next_id, pieces);
    t.check_consistent()
        .map_err(|message| CheckpointError::Decode {
            path: path.to_path_buf(),
            message,
        })?;
    let mut s = m.snapshot;
    s.table = t;
    Ok(s)
}

/// The manifest at `path` if it is one (None for a whole checkpoint).
pub fn read_manifest(path: &Path) -> Result<Option<Manifest>, CheckpointError> {
    let bytes = read_checkpoint_bytes(path)?;
    if !bytes.starts_with(MANIFEST_MAGIC) {
        return Ok(None);
    }
    decode_manifest(&bytes, path).map(Some)
}

fn decode_manifest(bytes: &[u8], path: &Path) -> Result<Manifest, CheckpointError> {
    let payload = unseal(bytes, MANIFEST_MAGIC, manifest_layout(), path)?;
    let mut m: Manifest = decode_all(payload, path)?;
    m.snapshot.format_version = FORMAT_VERSION;
    if !m.snapshot.table.is_empty() {
        return Err(CheckpointError::Decode {
            path: path.to_path_buf(),
            message: "the manifest's table has rows (they belong in the pieces)".into(),
        });
    }
    Ok(m)
}

/// Where rank `rank`'s piece of the checkpoint `manifest` is.
pub fn piece_path(manifest: &Path, rank: usize) -> PathBuf {
    let mut p = manifest.as_os_str().to_owned();
    p.push(format!(".rank{rank}"));
    PathBuf::from(p)
}

/// Rank `rank`'s rows of the checkpoint whose manifest `m` is at `path`, checked
/// against the manifest.
pub fn read_piece(
    path: &Path,
    m: &Manifest,
    rank: usize,
) -> Result<ParticleTable, CheckpointError> {
    let at = piece_path(path, rank);
    let fail = |message: String| CheckpointError::Piece {
        path: at.clone(),
        manifest: path.to_path_buf(),
        rank,
        message,
    };
    let Some(want) = m.pieces.get(rank) else {
        return Err(fail(format!(
            "the manifest lists {} pieces",
            m.pieces.len()
        )));
    };
    let bytes = read_bytes(&at).map_err(|e| fail(format!("cannot read it: {e}")))?;
    let payload =
        unseal(&bytes, PIECE_MAGIC, piece_layout(), &at).map_err(|e| fail(e.to_string()))?;
    // the header's CRC, which unseal checked against the payload
    let crc = u32::from_le_bytes(bytes[28..32].try_into().unwrap());
    if payload.len() as u64 != want.bytes || crc != want.checksum {
        return Err(fail(format!(
            "{} bytes of CRC {crc:08x}, the manifest's piece is {} bytes of CRC {:08x} (a piece of another checkpoint?)",
            payload.len(),
            want.bytes,
            want.checksum
        )));
    }
    let mut t: ParticleTable = decode_all(payload, &at).map_err(|e| fail(e.to_string()))?;
    if t.len() as u64 != want.rows || t.dim != m.snapshot.table.dim {
        return Err(fail(format!(
            "{} rows of dimension {}, the manifest's {} of {}",
            t.len(),
            t.dim,
            want.rows,
            m.snapshot.table.dim
        )));
    }
    t.next_id = m.snapshot.table.next_id;
    t.check_consistent().map_err(fail)?;
    Ok(t)
}

/// Writes rank `rank`'s rows `t` as its piece of the checkpoint `manifest`
/// (atomically), and says what the manifest is to hold of it.
pub fn write_piece(
    manifest: &Path,
    rank: usize,
    t: &ParticleTable,
) -> Result<Piece, CheckpointError> {
    let path = piece_path(manifest, rank);
    let payload = bincode_of(t);
    let piece = Piece {
        rows: t.len() as u64,
        bytes: payload.len() as u64,
        checksum: crc32fast::hash(&payload),
    };
    let bytes = seal(PIECE_MAGIC, piece_layout(), &payload);
    write_atomic(&path, &bytes).map_err(|cause| CheckpointError::Write { path, cause })?;
    Ok(piece)
}

/// Writes the manifest `m` (after every rank wrote its piece) and keeps the newest
/// `keep` checkpoints.
pub fn write_manifest(dir: &Path, m: &Manifest, keep: usize) -> Result<PathBuf, CheckpointError> {
    let path = path_of(dir, m.snapshot.step);
    let bytes = seal(MANIFEST_MAGIC, manifest_layout(), &bincode_of(m));
    write_atomic(&path, &bytes).map_err(|source| CheckpointError::Write {
        path: path.clone(),
        cause: source,
    })?;
    prune(dir, &path, m.pieces.len(), keep);
    Ok(path)
}

/// Where the checkpoint of step `step` goes in `dir`.
pub fn path_of(dir: &Path, step: u64) -> PathBuf {
    dir.join(format!("step_{step:010}.ckpt"))
}

/// Removes the checkpoint `path` and the files that belong to it (its pieces).
pub fn remove(path: &Path) -> std::io::Result<()> {
    fs::remove_file(path)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    remove_pieces(path.parent().unwrap_or(Path::new(".")), |ckpt, _| {
        ckpt == name
    });
    Ok(())
}

/// The checkpoint's file name and the rank of the piece named `name`.
fn piece_of(name: &str) -> Option<(&str, usize)> {
    let (ckpt, rank) = name.rsplit_once(".rank")?;
    Some((ckpt, rank.parse().ok()?))
}

/// Removes the pieces in `dir` that `drop` (the checkpoint's file name, the rank)
/// chooses.
fn remove_pieces(dir: &Path, drop: impl Fn(&str, usize) -> bool) {
    for e in fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = e.file_name();
        if name
            .to_str()
            .and_then(piece_of)
            .is_some_and(|(ckpt, rank)| drop(ckpt, rank))
        {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// Keeps the newest `keep` checkpoints of `dir` (`written`, of `ranks` pieces, among
/// them), and removes the pieces that belong to no checkpoint (theirs removed, or a
/// manifest never written) or to another split of `written`'s step (a run that wrote
/// it again on fewer ranks).
fn prune(dir: &Path, written: &Path, ranks: usize, keep: usize) {
    let mut old = list(dir);
    old.retain(|p| p != written);
    let n = old.len();
    if n + 1 > keep {
        for p in &old[..n + 1 - keep] {
            let _ = fs::remove_file(p);
        }
    }
    let name = written.file_name().and_then(|n| n.to_str()).unwrap_or("");
    remove_pieces(dir, |ckpt, rank| {
        (ckpt == name && rank >= ranks) || !dir.join(ckpt).exists()
    });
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
    let path = path_of(dir, s.step);
    write_atomic(&path, &encode(s)).map_err(|source| CheckpointError::Write {
        path: path.clone(),
        cause: source,
    })?;
    prune(dir, &path, 0, keep);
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

    /// Three ranks' rows of `snap()`'s case, ids 0–5 dealt out of order.
    fn pieces() -> Vec<ParticleTable> {
        let one = snap().table;
        let mut ranks = vec![
            ParticleTable::new(2),
            ParticleTable::new(2),
            ParticleTable::new(2),
        ];
        for (k, id) in [(2, 0u32), (0, 1), (1, 2), (0, 3), (2, 4), (1, 5)] {
            let mut row = one.clone();
            row.id[0] = id;
            row.position[0] = id as f64;
            ranks[k].append(&row);
        }
        ranks
    }

    /// Writes `pieces` and their manifest for `s` into `dir`.
    fn write_split(dir: &Path, s: &Snapshot, pieces: &[ParticleTable], keep: usize) -> PathBuf {
        let manifest = path_of(dir, s.step);
        let written = pieces
            .iter()
            .enumerate()
            .map(|(k, t)| write_piece(&manifest, k, t).unwrap())
            .collect();
        let mut bare = s.clone();
        bare.table = ParticleTable::new(2);
        bare.table.next_id = 6;
        let m = Manifest {
            snapshot: bare,
            split: vec![7, 7],
            pieces: written,
        };
        write_manifest(dir, &m, keep).unwrap()
    }

    #[test]
    fn pieces_read_back_as_one_table_in_id_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = write_split(dir.path(), &snap(), &pieces(), 3);
        let s = read(&path).unwrap();
        assert_eq!(s.table.id, vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(s.table.position[2 * 4], 4.0);
        assert_eq!(s.table.next_id, 6);
        assert_eq!((s.step, s.stage_states.clone()), (7, vec![vec![1, 2, 3]]));
        let m = read_manifest(&path).unwrap().expect("a manifest");
        assert_eq!(m.split, vec![7, 7]);
        assert_eq!(read_piece(&path, &m, 1).unwrap().id, vec![2, 5]);
        // a whole checkpoint is no manifest
        let whole = write(dir.path(), &Snapshot { step: 8, ..snap() }, 3).unwrap();
        assert!(read_manifest(&whole).unwrap().is_none());
    }

    #[test]
    fn a_missing_damaged_or_foreign_piece_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = write_split(dir.path(), &snap(), &pieces(), 3);
        let piece = piece_path(&path, 1);
        let good = fs::read(&piece).unwrap();
        let named = |e: CheckpointError| {
            let text = e.to_string();
            assert!(
                text.contains("step_0000000007.ckpt.rank1") && text.contains("piece 1"),
                "{text}"
            );
            text
        };
        fs::remove_file(&piece).unwrap();
        named(read(&path).unwrap_err());
        let mut bad = good.clone();
        let last = bad.len() - 1;
        bad[last] ^= 1;
        fs::write(&piece, &bad).unwrap();
        assert!(named(read(&path).unwrap_err()).contains("corrupted"));
        // another step's piece, whole and sound, in its place
        let mut other = pieces();
        other[1].temperature[0] = 4.0;
        let elsewhere = tempfile::tempdir().unwrap();
        write_split(elsewhere.path(), &snap(), &other, 3);
        fs::copy(piece_path(&path_of(elsewhere.path(), 7), 1), &piece).unwrap();
        assert!(named(read(&path).unwrap_err()).contains("another checkpoint"));
        fs::write(&piece, &good).unwrap();
        assert_eq!(read(&path).unwrap().table.len(), 6);
    }

    #[test]
    fn old_checkpoints_go_with_their_pieces() {
        let dir = tempfile::tempdir().unwrap();
        for step in 1..=4 {
            write_split(dir.path(), &Snapshot { step, ..snap() }, &pieces(), 2);
        }
        // a piece whose manifest was never written
        write_piece(&path_of(dir.path(), 9), 0, &pieces()[0]).unwrap();
        write(dir.path(), &Snapshot { step: 5, ..snap() }, 2).unwrap();
        let mut names: Vec<String> = fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name().into_string().unwrap())
            .collect();
        names.sort();
        let want: Vec<String> = ["step_0000000004.ckpt"]
            .iter()
            .map(|s| s.to_string())
            .chain((0..3).map(|k| format!("step_0000000004.ckpt.rank{k}")))
            .chain(["step_0000000005.ckpt".to_string()])
            .collect();
        assert_eq!(names, want);
        remove(&path_of(dir.path(), 4)).unwrap();
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
