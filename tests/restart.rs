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
        // the implicit heat step's Newton iteration and PCG, through a pour
        "configs/al_pour_fast_2d.yaml|stages[3].thermal_step.scheme=implicit",
        // regions of several spacings: the grids per spacing class, the moment
        // correction (found again on resume) and the flow beside coarse walls
        "configs/validation/conduction_jump.yaml|regions[2].r0=0.002",
        "configs/validation/hydrostatic_2d.yaml|regions[0].shape.box_shell.thickness=0.16|regions[0].r0=0.04",
        // neighbour candidates kept between steps (rebuilt on resume): a pour, and
        // walls of a coarser spacing
        "configs/al_pour_fast_2d.yaml|stages[1].flow_step.neighbour_skin=0.3",
        "configs/validation/hydrostatic_2d.yaml|regions[0].shape.box_shell.thickness=0.16|regions[0].r0=0.04|stages[0].flow_step.neighbour_skin=0.3",
        // and in the thermal step: air, flow and heat; and over several spacings
        "configs/sn_bridging_2d.yaml|stages[0].flow_step.neighbour_skin=0.3|stages[2].thermal_step.neighbour_skin=0.3",
        "configs/validation/conduction_jump.yaml|regions[2].r0=0.002|stages[0].thermal_step.neighbour_skin=0.3",
        // particle shifting, beside coarse walls
        "configs/validation/hydrostatic_2d.yaml|regions[0].shape.box_shell.thickness=0.16|regions[0].r0=0.04|stages[0].flow_step.shifting={coefficient: 0.01}",
        // the air and the heat every 3rd step: the checkpoint at step 20 holds 2 steps'
        // pending time
        "configs/sn_bridging_2d.yaml|stages[1].air_coupling.every_steps=3|stages[2].thermal_step.every_steps=3",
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
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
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
    // a cut header was said to "announce 0 payload bytes"
    let header = try_resume(&bytes[..20], "head.ckpt");
    assert!(
        header.contains("its header is cut off (20 of 32 bytes)"),
        "{header}"
    );
    // bytes after the payload were called "truncated"
    let mut longer = bytes.clone();
    longer.extend_from_slice(b"appended");
    let trailing = try_resume(&longer, "long.ckpt");
    assert!(trailing.contains("has 8 bytes after the"), "{trailing}");
    // a payload whose first string (the case text) claims 2^62 bytes, under a valid
    // checksum, aborted on the allocation; it is a decode error now
    let mut payload = vec![0xfd];
    payload.extend_from_slice(&(1u64 << 62).to_le_bytes());
    payload.extend_from_slice(&bytes[32..]);
    let mut forged = bytes[..20].to_vec();
    forged.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    forged.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    forged.extend_from_slice(&payload);
    let huge = try_resume(&forged, "huge.ckpt");
    assert!(
        huge.contains("payload does not decode") && huge.contains("claims more memory"),
        "{huge}"
    );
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
    interrupted_by("INT");
}

/// What `timeout`, batch schedulers and a closed terminal send: handled as Ctrl-C.
#[test]
fn sigterm_and_sighup_write_a_checkpoint_and_the_run_resumes() {
    interrupted_by("TERM");
    interrupted_by("HUP");
}

fn interrupted_by(signal: &str) {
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
        .args([&format!("-{signal}"), &child.id().to_string()])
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
    summary_agrees(&out, "interrupted");
    // and it continues, for 100 more steps (however far the run got before the
    // signal arrived)
    let end = summary["simulated_time"].as_f64().unwrap() + 1e-5;
    let o = bin()
        .args([
            "resume",
            ck.to_str().unwrap(),
            "--set",
            &format!("time.end={end}"),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A result another program has open cannot be reopened (HDF5 locks it): the resume
/// says so and changes nothing, and goes on once the file is closed. A reader of a
/// result being written is told the same.
#[test]
fn a_result_open_elsewhere_is_named_and_left_as_it_is() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    run_ok(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.max_steps=3",
        "--set",
        "checkpoint.every_steps=1",
    ]);
    let nc = out.join("result.nc");
    let before = std::fs::read(&nc).unwrap();
    let ck = checkpoints(&out)[0].clone();
    let n_ck = checkpoints(&out).len();
    {
        // as xarray holds it: a shared lock
        let held = std::fs::File::open(&nc).unwrap();
        held.lock_shared().unwrap();
        let o = bin()
            .args(["resume", ck.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = stderr(&o);
        assert!(
            err.contains("another program has it open") && err.contains("result.nc"),
            "{err}"
        );
        assert_eq!(std::fs::read(&nc).unwrap(), before, "the result changed");
        assert_eq!(checkpoints(&out).len(), n_ck, "checkpoints were removed");
    }
    {
        // as a run writing it holds it: an exclusive lock
        let held = std::fs::File::open(&nc).unwrap();
        held.lock().unwrap();
        let o = bin()
            .args(["report", nc.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = stderr(&o);
        assert!(
            err.contains("it is being written") && err.contains("HDF5_USE_FILE_LOCKING"),
            "{err}"
        );
    }
    run_ok(&["resume", ck.to_str().unwrap()]);
    summary_agrees(&out, "max_steps");
}

/// The summary's status, frame count and end time, checked against the result file:
/// as many frames as the summary says, the last at the summary's time when the run
/// reached its end, at or before it when it stopped early.
fn summary_agrees(out: &Path, status: &str) {
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], status, "{s}");
    let t = times(&out.join("result.nc"));
    assert_eq!(t.len() as u64, s["frames"].as_u64().unwrap(), "{s}");
    let end = s["simulated_time"].as_f64().unwrap();
    let last = *t.last().unwrap();
    if matches!(status, "finished" | "solidified" | "max_steps") {
        assert_eq!(last, end, "{status}: last frame at {last}, summary {end}");
    } else {
        assert!(last <= end, "{status}: last frame at {last}, summary {end}");
    }
    assert!(t.windows(2).all(|w| w[0] < w[1]), "{t:?}");
}

/// Each way a run ends leaves a summary that tells what the result file holds:
/// finished at time.end, stopped all solid, stopped at max_steps, failed (Δt below
/// dt_min at the first step), interrupted (checked in `interrupted_by`), and a
/// resume from an earlier checkpoint that ends earlier than the first run did (the
/// later frames and checkpoints go).
#[test]
fn summary_and_result_agree_however_the_run_ends() {
    let tmp = tempfile::tempdir().unwrap();
    let go = |name: &str, args: &[&str]| {
        let out = tmp.path().join(name);
        let mut cmd = bin();
        cmd.args(["run", "--out", out.to_str().unwrap()]);
        for a in args {
            cmd.args(["--set", a]);
        }
        let o = cmd.output().unwrap();
        (out, o)
    };
    // the end of the run says why it stopped and what to run next
    let told = |o: &std::process::Output, why: &str| {
        let e = stderr(o);
        assert!(e.contains(&format!("stopped because {why}")), "{e}");
        assert!(
            e.contains("next: mpscast report ") && e.contains("result.nc"),
            "{e}"
        );
    };
    let (out, o) = go("finished", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    summary_agrees(&out, "finished");
    told(&o, "it reached time.end = 400 s");
    let (out, o) = go("solid", &["time.until_solid=true"]);
    assert!(o.status.success(), "{}", stderr(&o));
    summary_agrees(&out, "solidified");
    told(&o, "every metal particle is solid (time.until_solid)");
    let (out, o) = go("steps", &["time.max_steps=25"]);
    assert!(o.status.success(), "{}", stderr(&o));
    summary_agrees(&out, "max_steps");
    told(&o, "it reached time.max_steps = 25");
    assert!(
        stderr(&o).contains("to go on: mpscast resume "),
        "{}",
        stderr(&o)
    );
    let (out, o) = go(
        "failed",
        &["regions[1].velocity=[0.0, -1000.0]", "time.dt_min=1e-3"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    summary_agrees(&out, "failed");

    // resumed from step 600 (t = 300 s) to an end at 320 s, before the first run's
    // 400 s: its frames after 300 s and its checkpoints of steps 700 and 800 go
    let first = tmp.path().join("finished");
    let ck = first.join("checkpoints/step_0000000600.ckpt");
    assert!(ck.exists(), "{:?}", common::checkpoints(&first));
    let o = bin()
        .args(["resume", ck.to_str().unwrap(), "--set", "time.end=320"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    summary_agrees(&first, "finished");
    let t = times(&first.join("result.nc"));
    assert_eq!(*t.last().unwrap(), 320.0, "{t:?}");
    for c in common::checkpoints(&first) {
        let step: u64 = c
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .trim_start_matches("step_")
            .trim_end_matches(".ckpt")
            .parse()
            .unwrap();
        assert!(step <= 640, "a later checkpoint is left: {c:?}");
    }
    // and `report` reads the resumed run's end, not the first run's
    let o = bin()
        .args([
            "report",
            "--json",
            first.join("result.nc").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["time"], 320.0, "{r}");
}
