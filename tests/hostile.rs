//! Hostile and careless input (issue: refuse what cannot run before it takes the
//! machine): each case here once ran, hung, panicked or was silently accepted. Each
//! is refused before anything is written, with the key and the numbers.

mod common;

use std::time::{Duration, Instant};

use common::*;

const GOOD: &str = include_str!("../configs/default.yaml");

/// `mpscast run` of `yaml` with `args` (`--set`s and flags): refused, within
/// `seconds`, with no output folder; the error text.
fn refused_within(yaml: &str, args: &[&str], seconds: u64) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("case.yaml");
    std::fs::write(&case, yaml).unwrap();
    let out = tmp.path().join("out");
    let mut cmd = bin();
    cmd.args([
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    for a in args {
        if a.starts_with("--") {
            cmd.args(a.split(' '));
        } else {
            cmd.args(["--set", a]);
        }
    }
    let t = Instant::now();
    let o = cmd.output().unwrap();
    let took = t.elapsed();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(
        took < Duration::from_secs(seconds),
        "{args:?} took {took:?}"
    );
    assert!(!out.exists(), "{args:?}: the output folder was created");
    err
}

fn refused(yaml: &str, args: &[&str]) -> String {
    refused_within(yaml, args, 20)
}

fn edit(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    GOOD.replacen(from, to, 1)
}

/// r0 = 1 nm gave 3.6e15 lattice points (the check grew 400 MB/s); r0 = 10 µm passed
/// with 27 GB of memory on a 23 GB machine. Both are refused within seconds, with
/// the estimate and the flag that raises the limit.
#[test]
fn absurd_sizes_are_refused_before_anything_is_allocated() {
    let e = refused_within(GOOD, &["r0=1e-9"], 5);
    assert!(
        e.contains("key `r0`")
            && e.contains("3.6000e15 particles")
            && e.contains("--max-particles"),
        "{e}"
    );
    let e = refused_within(GOOD, &["r0=1e-5", "--max-memory 20000"], 5);
    assert!(
        e.contains("3.6000e7 particles") && e.contains("--max-memory"),
        "{e}"
    );
    // and an output limit below the default case's 3 MiB of result and checkpoints
    let e = refused(GOOD, &["--max-output 1"]);
    assert!(
        e.contains("key `output.every`") && e.contains("--max-output"),
        "{e}"
    );
}

/// `--threads 100000` spawned threads for over a minute; it is capped with a warning.
#[test]
fn an_absurd_thread_count_is_capped() {
    let o = bin()
        .args(["--threads", "100000", "check", "configs/default.yaml"])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("more than 4 × the"), "{}", stderr(&o));
}

/// A domain smaller than the regions passed `check`; the run wrote a result and a
/// checkpoint of a state that failed at step 1.
#[test]
fn regions_and_inlets_outside_the_domain_are_refused() {
    let e = refused(GOOD, &["domain={min: [0.0, 0.0], max: [0.03, 0.03]}"]);
    assert!(
        e.contains("key `regions[0].shape`: reaches outside the domain")
            && e.contains("key `regions[1].shape`"),
        "{e}"
    );
    let pour = include_str!("../configs/al_pour_fast_2d.yaml");
    let case = mpscast_pipeline::config::load_str(pour, "al", &[]).unwrap();
    let inlet = case.config.stage_list()[0].1["centre"].clone();
    let x = inlet[0].as_f64().unwrap();
    let e = refused(pour, &[&format!("stages[0].fill_inflow.centre=[{x}, 5.0]")]);
    assert!(
        e.contains("key `stages[0].fill_inflow.centre`: puts particles at"),
        "{e}"
    );
}

/// re_pnd 0.5 gave n0 = 0 and a run that failed later with non-finite values;
/// time.end 1e30 printed 18446744073709551615 steps.
#[test]
fn kernel_radii_and_counts_are_checked_for_sense() {
    let e = refused(GOOD, &["kernel.re_pnd=0.5"]);
    assert!(e.contains("key `kernel.re_pnd`: must lie in (1, 8]"), "{e}");
    let e = refused(GOOD, &["kernel.re_laplacian=1000"]);
    assert!(e.contains("key `kernel.re_laplacian`"), "{e}");
    let e = refused(GOOD, &["time.end=1e30"]);
    assert!(
        e.contains("key `time.end`") && e.contains("steps, more than a run can take"),
        "{e}"
    );
    let e = refused(GOOD, &["output.every=1e-9"]);
    assert!(
        e.contains("key `output.every`") && e.contains("frames"),
        "{e}"
    );
}

/// Each was accepted without a word.
#[test]
fn silently_accepted_chains_and_regions_are_refused() {
    let e = refused(
        &edit(
            "  - thermal_step: {}",
            "  - thermal_step: {}\n  - thermal_step: {}",
        ),
        &[],
    );
    assert!(
        e.contains("key `stages[1].thermal_step`: stage `thermal_step` is already stages[0]"),
        "{e}"
    );
    let e = refused(GOOD, &["stages=[]"]);
    assert!(e.contains("key `stages`: the chain is empty"), "{e}");
    let e = refused(&edit("  - name: melt", "  - name: mold"), &[]);
    assert!(
        e.contains("key `regions[1].name`: `mold` is already the name of regions[0]"),
        "{e}"
    );
    let e = refused(&edit("between: [tin, sand]", "between: [tin, tin]"), &[]);
    assert!(
        e.contains("key `interfaces[0].between`: names `tin` twice"),
        "{e}"
    );
    // a second melt region over the first at another temperature
    let e = refused(
        &edit(
            "    shape: {box: {min: [0.0, 0.0], max: [0.036, 0.036]}}",
            "    shape: {box: {min: [0.0, 0.0], max: [0.036, 0.036]}}\n  - material: tin\n    kind: liquid\n    temperature: 600.0\n    shape: {box: {min: [0.0, 0.0], max: [0.01, 0.01]}}",
        ),
        &[],
    );
    assert!(
        e.contains(
            "key `regions[2]`: overlaps regions[1] (`melt`) of another temperature or velocity"
        ),
        "{e}"
    );
}

/// A short run of the default case (2-D, 900 particles): its folder.
fn small_result(tmp: &std::path::Path) -> std::path::PathBuf {
    let out = tmp.join("r");
    let o = bin()
        .args([
            "run",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "time.max_steps=20",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

/// A copy of the result with `edit` applied to it.
fn damaged(
    src: &std::path::Path,
    name: &str,
    edit: impl FnOnce(&mut netcdf::FileMut),
) -> std::path::PathBuf {
    let p = src.with_file_name(format!("{name}.nc"));
    std::fs::copy(src, &p).unwrap();
    let mut f = netcdf::append(&p).unwrap();
    edit(&mut f);
    f.close().unwrap();
    p
}

/// `mpscast ARGS`: exit code 1 (not a panic's 101 or an abort's 134) and the error.
fn fails(args: &[&str]) -> String {
    let o = bin().args(args).output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

/// `report` and `render` panicked (index out of bounds, slice out of range, capacity
/// overflow), aborted on 11 GB to 270 GB allocations or printed NaN figures with rc
/// 0. Each input is refused with exit code 1 and a reason.
#[test]
fn report_and_render_refuse_bad_results_and_options() {
    let tmp = tempfile::tempdir().unwrap();
    let out = small_result(tmp.path());
    let good = out.join("result.nc");
    let g = good.to_str().unwrap();
    for v in ["0", "1e-4", "nan", "-1"] {
        let e = fails(&["report", g, &format!("--voxel={v}")]);
        assert!(e.contains("voxel size"), "--voxel {v}: {e}");
    }
    let e = fails(&["render", g, "--time", "nan"]);
    assert!(e.contains("not a time"), "{e}");
    // a time far past the last frame took the last frame without a word
    let e = fails(&["render", g, "--time", "9999"]);
    assert!(
        e.contains("--time 9999: the result's frames run from t = 0 to"),
        "{e}"
    );
    // `-o x.jpg` wrote PNG bytes under a JPEG name
    let jpg = out.join("m.jpg");
    let e = fails(&["render", g, "-o", jpg.to_str().unwrap()]);
    assert!(e.contains("written as PNG"), "{e}");
    assert!(!jpg.exists());
    let last = |f: &netcdf::FileMut| f.dimension_len("time").unwrap() - 1;
    let cap = |f: &netcdf::FileMut| f.dimension_len("particle").unwrap();
    let far = damaged(&good, "far", |f| {
        let (t, n) = (last(f), cap(f));
        let mut x = vec![1e6; n * 2];
        x[0] = 0.01;
        f.variable_mut("position")
            .unwrap()
            .put_values(&x, [t..t + 1, 0..n, 0..2])
            .unwrap();
    });
    let nan = damaged(&good, "nan", |f| {
        let (t, n) = (last(f), cap(f));
        let x = vec![f64::NAN; n * 2];
        f.variable_mut("position")
            .unwrap()
            .put_values(&x, [t..t + 1, 0..n, 0..2])
            .unwrap();
    });
    let r0 = damaged(&good, "r0", |f| {
        let (t, n) = (last(f), cap(f));
        let x = vec![-0.002; n];
        f.variable_mut("r0")
            .unwrap()
            .put_values(&x, [t..t + 1, 0..n])
            .unwrap();
    });
    // a 3-D case in a 2-D file
    let dim = damaged(&good, "dim", |f| {
        f.add_attribute(
            "config_yaml",
            include_str!("../configs/sn_bridging_3d.yaml"),
        )
        .unwrap();
    });
    for (p, why) in [
        (&far, "outside the run's domain"),
        (&nan, "outside the run's domain"),
        (&r0, "has r0 = -0.002 m"),
        (
            &dim,
            "`spatial` dimension has length Some(2), its case is 3-D",
        ),
    ] {
        let p = p.to_str().unwrap();
        for args in [
            vec!["report", p],
            vec!["render", p, "-o", &format!("{p}.png")],
        ] {
            let e = fails(&args);
            assert!(e.contains(why), "{args:?}: {e}");
        }
    }
    // a case stored as an NC_STRING attribute is still the case
    let strs = damaged(&good, "strs", |f| {
        let text = include_str!("../configs/default.yaml").to_string();
        f.add_attribute("config_yaml", netcdf::AttributeValue::Strs(vec![text]))
            .unwrap();
    });
    let o = bin()
        .args(["report", strs.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A checkpoint whose embedded case was edited (its checksum made valid again)
/// resumed into a different scene than its result file tells of; it is refused
/// and the result is left as it was.
#[test]
fn a_checkpoint_whose_case_was_edited_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = small_result(tmp.path());
    let ck = newest_checkpoint(&out);
    let mut snap = mpscast_pipeline::checkpoint::read(&ck).unwrap();
    snap.config_text = snap
        .config_text
        .replace("temperature: 535.0", "temperature: 600.0");
    let edited = out.join("checkpoints").join("step_0000000001.ckpt");
    std::fs::write(&edited, mpscast_pipeline::checkpoint::encode(&snap)).unwrap();
    let before = std::fs::read(out.join("result.nc")).unwrap();
    let e = fails(&["resume", edited.to_str().unwrap()]);
    assert!(
        e.contains("its case (`config_yaml`) differs from the case in the checkpoint"),
        "{e}"
    );
    assert_eq!(before, std::fs::read(out.join("result.nc")).unwrap());
}

/// A second run with `--force` into a folder a run was writing succeeded and the
/// first run's result was gone; a concurrent resume failed with "NetCDF: HDF error".
/// Both are refused while the first run lives; a lock left by a killed run is taken
/// over.
#[test]
fn a_folder_a_live_run_writes_is_locked() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let o = out.to_str().unwrap();
    let mut child = bin()
        .args([
            "run",
            "--out",
            o,
            "--set",
            "time.dt_max=1e-7",
            "--set",
            "time.dt_min=1e-9",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..400 {
        if out.join("checkpoints").exists() && !checkpoints(&out).is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    let ck = newest_checkpoint(&out);
    let pid = child.id().to_string();
    let e = fails(&["run", "--out", o, "--force"]);
    assert!(
        e.contains(&format!(
            "another mpscast run (process {pid}) is writing this folder"
        )),
        "{e}"
    );
    let e = fails(&["resume", ck.to_str().unwrap()]);
    assert!(e.contains("is writing this folder"), "{e}");
    std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap();
    child.wait().unwrap();
    assert!(
        !out.join(".mpscast.lock").exists(),
        "the lock outlived its run"
    );
    // a lock whose process is gone
    std::fs::write(out.join(".mpscast.lock"), "4194000").unwrap();
    let r = bin()
        .args(["run", "--out", o, "--force", "--set", "time.max_steps=5"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
}

/// A folder holding only another program's summary.json was overwritten without
/// `--force`.
#[test]
fn a_foreign_summary_is_not_overwritten_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("summary.json"), "{\"mine\": true}").unwrap();
    let e = fails(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "time.max_steps=5",
    ]);
    assert!(
        e.contains("holds the result of another run (summary.json)"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "{\"mine\": true}"
    );
}

/// `check /dev/zero` read 4.2 GB before failing; a 50 MB case was copied into the
/// result and every checkpoint.
#[test]
fn input_files_are_bounded_before_they_are_read() {
    let e = fails(&["check", "/dev/zero"]);
    assert!(e.contains("/dev/zero: not a regular file"), "{e}");
    let e = fails(&["resume", "/dev/zero"]);
    assert!(e.contains("not a regular file"), "{e}");
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.yaml");
    let mut text = GOOD.to_string();
    text.push_str(&"# padding\n".repeat(1_100_000));
    std::fs::write(&big, text).unwrap();
    let e = fails(&["check", big.to_str().unwrap()]);
    assert!(e.contains("larger than 10 MiB"), "{e}");
}

/// Messages that did not name their cause.
#[test]
fn messages_name_their_argument() {
    let e = fails(&["check", "configs/default.yaml", "--set", "foo.bar=1"]);
    assert!(e.contains("(--set foo.bar=1): key `foo`"), "{e}");
    let e = fails(&[
        "check",
        "configs/default.yaml",
        "--set",
        "materials.lead.density=5",
    ]);
    assert!(
        e.contains("(--set materials.lead.density=5): key `materials.lead`"),
        "{e}"
    );
    let e = fails(&["bench", "configs/default.yaml", "--steps", "0"]);
    assert!(e.contains("--steps 0") && !e.contains("max_steps"), "{e}");
    // a resume's validation error is printed once
    let tmp = tempfile::tempdir().unwrap();
    let out = small_result(tmp.path());
    let ck = newest_checkpoint(&out);
    let e = fails(&["resume", ck.to_str().unwrap(), "--set", "time.dt_max=-1"]);
    assert_eq!(e.matches("must be a positive number").count(), 1, "{e}");
}

/// Found by the fuzzer: a specific heat of 1e-300 made the explicit heat step's
/// sub-step count overflow, and the step never ended (nor did `timeout` stop it).
/// The step fails with a diagnosis and the last good step is saved.
#[test]
fn a_heat_step_that_cannot_end_fails_with_a_diagnosis() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let o = bin()
        .args([
            "run",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "materials.tin.specific_heat.liquid=1e-300",
        ])
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("stage `thermal_step` failed: the explicit heat step needs")
            && e.contains("the last good step is saved in"),
        "{e}"
    );
}

/// The limits hold for a resume too (they were read and ignored).
#[test]
fn a_resume_is_held_to_the_limits() {
    let tmp = tempfile::tempdir().unwrap();
    let out = small_result(tmp.path());
    let ck = newest_checkpoint(&out);
    let e = fails(&["resume", ck.to_str().unwrap(), "--max-memory", "1"]);
    assert!(e.contains("key `r0`") && e.contains("--max-memory"), "{e}");
}
