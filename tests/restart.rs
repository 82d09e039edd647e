//! Exact restart and determinism, checkpoint refusal, Ctrl-C.

mod common;

use std::path::Path;
use std::time::Duration;

use common::*;

/// `case` is a config path, optionally followed by `|KEY=VALUE` overrides.
fn run_steps(out: &Path, steps: u64, threads: &str, case: &str) {
    let mut parts = case.split('|');
    let mut cmd = bin();
    cmd.env("RAYON_NUM_THREADS", threads).args([
        "run",
        parts.next().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        &format!("time.max_steps={steps}"),
    ]);
    for kv in parts {
        cmd.args(["--set", kv]);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The cases whose restart is checked: every chain the project ships a test case for.
fn cases() -> Vec<String> {
    [
        "configs/default.yaml",
        "configs/validation/dam_break_2d.yaml",
        // inflow, flow, heat, shrinkage and air together
        "configs/al_pour_fast_2d.yaml",
        // the multigrid-preconditioned pressure solve
        "configs/validation/dam_break_2d.yaml|stages[0].flow_step.preconditioner=multigrid",
    ]
    .iter()
    .map(|c| match c.split_once('|') {
        Some((path, sets)) => format!("{}|{sets}", repo().join(path).display()),
        None => repo().join(c).display().to_string(),
    })
    .collect()
}

#[test]
fn resume_equals_uninterrupted_run_bit_for_bit() {
    for case in cases() {
        let tmp = tempfile::tempdir().unwrap();
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        run_steps(&a, 40, "2", &case);
        run_steps(&b, 20, "2", &case);
        let ck = newest_checkpoint(&b);
        assert!(ck.ends_with("step_0000000020.ckpt"), "{}", ck.display());
        let o = bin()
            .args(["resume", ck.to_str().unwrap(), "--set", "time.max_steps=40"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        assert_last_frames_identical(&a.join("result.nc"), &b.join("result.nc"));
        // frames continue in the same file: the same times, none twice, none missing
        let (ta, tb) = (times(&a.join("result.nc")), times(&b.join("result.nc")));
        assert_eq!(ta, tb, "{case}");
        assert!(
            tb.windows(2).all(|w| w[1] > w[0]),
            "times not increasing: {tb:?}"
        );
    }
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    for case in cases() {
        let tmp = tempfile::tempdir().unwrap();
        let (a, b) = (tmp.path().join("t1"), tmp.path().join("t2"));
        run_steps(&a, 30, "1", &case);
        run_steps(&b, 30, "2", &case);
        assert_last_frames_identical(&a.join("result.nc"), &b.join("result.nc"));
    }
}

#[test]
fn damaged_checkpoints_are_refused_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    run_steps(&out, 10, "2", &cases()[0]);
    let ck = newest_checkpoint(&out);
    let bytes = std::fs::read(&ck).unwrap();
    let before = std::fs::read(out.join("result.nc")).unwrap();
    let try_resume = |b: &[u8], name: &str| {
        let p = out.join("checkpoints").join(name);
        std::fs::write(&p, b).unwrap();
        let o = bin()
            .args(["resume", p.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        std::fs::remove_file(&p).unwrap();
        redact(&stderr(&o), tmp.path()).trim().to_string()
    };
    let truncated = try_resume(&bytes[..bytes.len() / 2], "cut.ckpt");
    assert!(truncated.contains("truncated checkpoint"), "{truncated}");
    let mut flipped = bytes.clone();
    let n = flipped.len() - 10;
    flipped[n] ^= 1;
    let corrupted = try_resume(&flipped, "flip.ckpt");
    assert!(corrupted.contains("corrupted checkpoint"), "{corrupted}");
    let mut other = bytes.clone();
    other[8..12].copy_from_slice(&99u32.to_le_bytes());
    let version = try_resume(&other, "v99.ckpt");
    assert!(version.contains("format version 99"), "{version}");
    let foreign = try_resume(b"P6 not a checkpoint at all", "x.ckpt");
    assert!(foreign.contains("not an mpscast checkpoint"), "{foreign}");
    // nothing already written was touched
    assert_eq!(before, std::fs::read(out.join("result.nc")).unwrap());
}

#[test]
fn existing_result_is_not_overwritten_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    run_steps(&out, 5, "2", &cases()[0]);
    let before = std::fs::read(out.join("result.nc")).unwrap();
    let o = bin()
        .args(["run", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("holds the result of another run"),
        "{}",
        stderr(&o)
    );
    assert_eq!(before, std::fs::read(out.join("result.nc")).unwrap());
    run_ok(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--force",
        "--set",
        "time.end=5",
    ]);
}

#[test]
fn unwritable_output_folder_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let o = bin()
        .args(["run", "--out", file.join("sub").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("cannot create the output folder"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn ctrl_c_writes_a_checkpoint_and_the_run_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    // long enough to be interrupted: a million tiny steps
    let child = bin()
        .args([
            "run",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "time.dt_max=1e-7",
            "--set",
            "time.dt_min=1e-9",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let ckdir = out.join("checkpoints");
    // wait for the run to be under way (its first checkpoint)
    for _ in 0..200 {
        if ckdir.exists() && std::fs::read_dir(&ckdir).unwrap().count() > 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    let st = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted at step") && err.contains("mpscast resume"),
        "{err}"
    );
    let ck = newest_checkpoint(&out);
    assert!(err.contains(&ck.display().to_string()), "{err}");
    // the result file is closed and readable
    let t = times(&out.join("result.nc"));
    assert!(!t.is_empty());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted");
    // and it continues
    let o = bin()
        .args(["resume", ck.to_str().unwrap(), "--set", "time.end=1e-4"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}
