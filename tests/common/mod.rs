//! Helpers shared by the integration tests: running the binary, reading results.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary, with the test process's open files kept from it. The tests run in
/// threads of one process: a file another test has open at the moment of a spawn
/// (a result its HDF5 has locked, say) would otherwise stay open, and locked, in
/// the child for as long as that runs, and a third run reopening the file would be
/// refused.
pub fn bin() -> Command {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(env!("CARGO_BIN_EXE_mpscast"));
    c.env("MPSCAST_LOG", "warn");
    // SAFETY: between fork and exec this calls only fcntl, which is
    // async-signal-safe, and allocates nothing.
    unsafe {
        c.pre_exec(|| {
            for fd in 3..4096 {
                let flags = libc::fcntl(fd, libc::F_GETFD);
                if flags >= 0 {
                    libc::fcntl(fd, libc::F_SETFD, flags | libc::FD_CLOEXEC);
                }
            }
            Ok(())
        });
    }
    c
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The binary run with `args` from the repository's root (the cases' paths are
/// relative to it); its output, whatever its status.
pub fn in_repo(args: &[&str]) -> Output {
    bin()
        .current_dir(repo())
        .args(args)
        .output()
        .expect("binary runs")
}

pub fn run_ok(args: &[&str]) -> Output {
    let out = bin().args(args).output().expect("binary runs");
    assert!(
        out.status.success(),
        "mpscast {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Replaces a temporary folder's path by `[DIR]` so messages snapshot stably.
pub fn redact(s: &str, dir: &Path) -> String {
    s.replace(&dir.display().to_string(), "[DIR]")
}

/// All f64 values of a variable at one frame.
pub fn frame_f64(path: &Path, var: &str, frame: usize) -> Vec<f64> {
    let f = netcdf::open(path).unwrap();
    let v = f.variable(var).unwrap();
    let dims: Vec<usize> = v.dimensions().iter().map(|d| d.len()).collect();
    let mut ext: Vec<netcdf::Extent> = vec![(frame..frame + 1).into()];
    for _ in 1..dims.len() {
        ext.push((..).into());
    }
    v.get_values::<f64, _>(ext).unwrap()
}

/// The i8 values of a variable at one frame (of a record over `particle`, such as
/// `material`, all of them).
pub fn frame_i8(path: &Path, var: &str, frame: usize) -> Vec<i8> {
    let f = netcdf::open(path).unwrap();
    let v = f.variable(var).unwrap();
    if v.dimensions().len() == 1 {
        return v.get_values::<i8, _>(..).unwrap();
    }
    v.get_values::<i8, _>([(frame..frame + 1).into(), netcdf::Extent::from(..)])
        .unwrap()
}

pub fn times(path: &Path) -> Vec<f64> {
    let f = netcdf::open(path).unwrap();
    f.variable("time")
        .unwrap()
        .get_values::<f64, _>(..)
        .unwrap()
}

pub const FRAME_F64_VARS: &[&str] = &[
    "position",
    "velocity",
    "pressure",
    "temperature",
    "solid_fraction",
    "density",
    "enthalpy",
    "r0",
];

/// Asserts that the last frames of two results are equal bit for bit.
pub fn assert_last_frames_identical(a: &Path, b: &Path) {
    let (ta, tb) = (times(a), times(b));
    let (la, lb) = (ta.len() - 1, tb.len() - 1);
    assert_eq!(ta[la].to_bits(), tb[lb].to_bits(), "final times differ");
    for v in FRAME_F64_VARS {
        let (x, y) = (frame_f64(a, v, la), frame_f64(b, v, lb));
        assert_eq!(x.len(), y.len());
        for (i, (p, q)) in x.iter().zip(&y).enumerate() {
            assert_eq!(p.to_bits(), q.to_bits(), "{v}[{i}] differs: {p} vs {q}");
        }
    }
    for v in ["kind", "material"] {
        assert_eq!(frame_i8(a, v, la), frame_i8(b, v, lb), "{v} differs");
    }
}

/// The checkpoints of a run folder, oldest first.
pub fn checkpoints(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ckpt"))
        .collect();
    v.sort();
    v
}

pub fn newest_checkpoint(dir: &Path) -> PathBuf {
    checkpoints(dir).pop().expect("a checkpoint")
}

/// Runs a case of the repository with `--set` overrides into a temporary folder and
/// returns its summary.json.
pub fn run_case<S: AsRef<str>>(case: &str, set: &[S]) -> serde_json::Value {
    run_case_kept(case, set).0
}

/// [`run_case`], with the folder it wrote to (`r/` inside it), kept while it lives.
pub fn run_case_kept<S: AsRef<str>>(
    case: &str,
    set: &[S],
) -> (serde_json::Value, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let mut args = vec![
        "run".to_string(),
        repo().join(case).display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    for s in set {
        args.push("--set".into());
        args.push(s.as_ref().to_string());
    }
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    run_ok(&a);
    let summary =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    (summary, tmp)
}
