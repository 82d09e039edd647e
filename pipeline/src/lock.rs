//! The lock a run holds on its output folder while it writes there: a file
//! `.mpscast.lock` with the process id. A second run or resume into the folder (with
//! `--force` too) is refused while that process lives; a lock left by a process that
//! is gone (killed) is taken over.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Held while it lives; dropping it removes the lock file.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

/// Why a folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{dir}: another mpscast run (process {pid}) is writing this folder; wait for it to end or stop it (Ctrl-C writes a checkpoint)")]
    Held { dir: PathBuf, pid: u32 },
    #[error("{path}: cannot write the run lock: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

const NAME: &str = ".mpscast.lock";

/// Whether process `pid` is alive and is an mpscast (its command name), so that a
/// process id reused by another program does not hold the folder.
fn live_run(pid: u32) -> bool {
    if let Ok(comm) = fs::read_to_string(format!("/proc/{pid}/comm")) {
        return comm.trim().starts_with("mpscast");
    }
    if Path::new("/proc/self").exists() {
        // a /proc without the process: it is gone
        return false;
    }
    // SAFETY: signal 0 sends nothing; it only asks whether the process exists.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

impl RunLock {
    /// The process holding `dir`'s lock, if it is a live run other than this one.
    fn holder(dir: &Path) -> Option<u32> {
        let pid: u32 = fs::read_to_string(dir.join(NAME))
            .ok()?
            .trim()
            .parse()
            .ok()?;
        (pid != std::process::id() && live_run(pid)).then_some(pid)
    }

    /// Locks `dir` (which must exist) for this process; a lock whose process is
    /// gone is taken over.
    pub fn acquire(dir: &Path) -> Result<RunLock, LockError> {
        let path = dir.join(NAME);
        let io = |cause| LockError::Io {
            path: path.clone(),
            cause,
        };
        let create = || {
            fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
        };
        let mut file = match create() {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                if let Some(pid) = Self::holder(dir) {
                    return Err(LockError::Held {
                        dir: dir.to_path_buf(),
                        pid,
                    });
                }
                fs::remove_file(&path).map_err(io)?;
                create()
            }
            other => other,
        }
        .map_err(io)?;
        write!(file, "{}", std::process::id()).map_err(io)?;
        Ok(RunLock { path })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}
