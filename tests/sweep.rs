//! `mpscast sweep` (issue 24, item 7): a 2 × 2 sweep of the fast Al pour (pour speed
//! × pour temperature) run here two at a time and gathered into one CSV table; the
//! same sweep written as a Slurm job array whose task runs its point; and sweep files
//! that are refused before anything is written.

mod common;

use std::path::Path;

use common::*;

/// The sweep file of the tests: the 2-D fast pour for 0.3 s.
fn sweep_file(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("pour.yaml");
    let text = format!(
        r#"base: {}
set:
  time.end: 0.3
  output.every: 0.1
grid:
  stages[0].fill_inflow.velocity: [0.2, 0.3]
  stages[0].fill_inflow.temperature: [973.15, 1023.15]
"#,
        repo().join("configs/al_pour_fast_2d.yaml").display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// The test sweep written for Slurm into `dir/name` (nothing run): the sweep file's
/// path and the folder.
fn slurm_dry_run(dir: &Path, name: &str) -> (String, std::path::PathBuf) {
    let f = sweep_file(dir).display().to_string();
    let out = dir.join(name);
    let o = out.display().to_string();
    run_ok(&[
        "sweep",
        &f,
        "--out",
        &o,
        "--scheduler",
        "slurm",
        "--dry-run",
    ]);
    (f, out)
}

/// The table as rows of (column → text).
fn table(path: &Path) -> Vec<Vec<(String, String)>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            head.iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn get<'a>(row: &'a [(String, String)], k: &str) -> &'a str {
    &row.iter().find(|(c, _)| c == k).unwrap().1
}

const SPEED: &str = "stages[0].fill_inflow.velocity";
const HEAT: &str = "stages[0].fill_inflow.temperature";

/// Reference: every combination, the last key varying fastest (0.2/973.15,
/// 0.2/1023.15, 0.3/973.15, 0.3/1023.15); each point's case holds its values and runs;
/// the table has one row per point with its values and its report. The metal poured
/// in 0.3 s is the inlet's area × speed × time in whole layers (the inlet is two
/// particles wide): 0.3 m/s pours 1.5 times the layers of 0.2 m/s to one layer
/// (2 particles). A point's case, run by itself, gives the report the base case
/// gives with the point's `--set` values.
#[test]
fn a_2x2_sweep_of_the_al_pour_runs_here_and_is_tabulated() {
    let tmp = tempfile::tempdir().unwrap();
    let file = sweep_file(tmp.path());
    let out = tmp.path().join("out");
    let (f, o) = (file.display().to_string(), out.display().to_string());
    run_ok(&["--threads", "1", "sweep", &f, "--out", &o, "--jobs", "2"]);
    let rows = table(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 4);
    let want = [
        ("0.2", "973.15"),
        ("0.2", "1023.15"),
        ("0.3", "973.15"),
        ("0.3", "1023.15"),
    ];
    for (n, (row, (v, t))) in rows.iter().zip(want).enumerate() {
        assert_eq!(get(row, "point"), n.to_string());
        assert_eq!(get(row, "status"), "ok");
        assert_eq!((get(row, SPEED), get(row, HEAT)), (v, t));
        let case = std::fs::read_to_string(out.join(format!("point_{n:03}/case.yaml"))).unwrap();
        let tree: serde_json::Value = serde_saphyr::from_str(&case).unwrap();
        let inflow = &tree["stages"][0]["fill_inflow"];
        assert_eq!(inflow["velocity"].to_string(), v);
        assert_eq!(inflow["temperature"].to_string(), t);
        assert_eq!(tree["time"]["end"], 0.3);
    }
    let metal = |r: &[(String, String)]| get(r, "metal_particles").parse::<f64>().unwrap();
    for (slow, fast) in [(0, 2), (1, 3)] {
        let (a, b) = (metal(&rows[slow]), metal(&rows[fast]));
        eprintln!("metal poured in 0.3 s: {a} particles at 0.2 m/s, {b} at 0.3 m/s");
        assert!((b - 1.5 * a).abs() <= 2.0, "{a} and {b}");
    }
    // point 3's case by itself against the base case with its values
    let alone = tmp.path().join("alone");
    let base = repo().join("configs/al_pour_fast_2d.yaml");
    let sets = [
        "time.end=0.3",
        "output.every=0.1",
        "stages[0].fill_inflow.velocity=0.3",
        "stages[0].fill_inflow.temperature=1023.15",
    ];
    let mut args = vec![
        "--threads".to_string(),
        "1".into(),
        "run".into(),
        base.display().to_string(),
        "--out".into(),
        alone.display().to_string(),
    ];
    for s in sets {
        args.push("--set".into());
        args.push(s.into());
    }
    run_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let report = |p: &Path| {
        let o = run_ok(&[
            "report",
            &p.join("result.nc").display().to_string(),
            "--json",
        ]);
        let mut r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        r["result"] = serde_json::Value::Null;
        r
    };
    assert_eq!(report(&alone), report(&out.join("point_003/run")));
}

/// Reference: `--scheduler slurm --dry-run` writes the cases and a bash script with
/// one array task per point (`#SBATCH --array=0-3`, one CPU each) and submits
/// nothing; the script, run as Slurm would run array task 2, runs point 2 with the
/// program that wrote it and writes its report, and the table then shows point 2
/// done and the others without a report.
#[test]
fn a_sweep_for_slurm_is_a_job_array_whose_task_runs_its_point() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, out) = slurm_dry_run(tmp.path(), "out");
    let o = out.display().to_string();
    let script = out.join("sweep.slurm");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.starts_with("#!/bin/bash\n"));
    assert!(text.contains("\n#SBATCH --array=0-3\n"), "{text}");
    // one CPU a task unless --threads says otherwise
    assert!(text.contains("\n#SBATCH --cpus-per-task=1\n"), "{text}");
    assert!(!out.join("point_000/run").exists(), "a dry run ran a point");
    let syntax = std::process::Command::new("bash")
        .arg("-n")
        .arg(&script)
        .status()
        .unwrap();
    assert!(syntax.success());
    let task = std::process::Command::new("bash")
        .arg(&script)
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_CPUS_PER_TASK", "1")
        .env("MPSCAST_LOG", "warn")
        .output()
        .unwrap();
    assert!(task.status.success(), "{}", stderr(&task));
    assert!(out.join("point_002/report.json").exists());
    run_ok(&["sweep", "report", &o]);
    let rows = table(&out.join("sweep.csv"));
    let status: Vec<&str> = rows.iter().map(|r| get(r, "status")).collect();
    assert_eq!(status, ["no report", "no report", "ok", "no report"]);
    assert_eq!(get(&rows[2], SPEED), "0.3");
}

/// Bad sweeps stop before anything is written, with the file, line and key: a grid
/// key without a list, a point's key that the base case does not have (named by the
/// point and the base case's key), `grid` and `points` together; and a folder that
/// holds a sweep already is left as it is.
#[test]
fn bad_sweeps_are_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let base = repo()
        .join("configs/al_pour_fast_2d.yaml")
        .display()
        .to_string();
    let cases = [
        (
            format!("base: {base}\ngrid:\n  time.end: 0.3\n"),
            vec!["bad.yaml:3", "grid.time.end"],
        ),
        (
            format!("base: {base}\npoints:\n  - {{time.end: 0.3}}\n  - {{\"stages[1].flow_step.betta\": 0.9}}\n"),
            vec!["point 1", "betta"],
        ),
        (
            format!("base: {base}\ngrid: {{time.end: [1]}}\npoints:\n  - {{time.end: 2}}\n"),
            vec!["bad.yaml:3", "not both"],
        ),
    ];
    for (text, words) in cases {
        let file = tmp.path().join("bad.yaml");
        std::fs::write(&file, &text).unwrap();
        let out = tmp.path().join("out");
        let o = bin()
            .args([
                "sweep",
                &file.display().to_string(),
                "--out",
                &out.display().to_string(),
            ])
            .output()
            .unwrap();
        let e = stderr(&o);
        assert!(!o.status.success(), "{text}");
        for w in words {
            assert!(e.contains(w), "`{w}` not in: {e}");
        }
        assert!(!out.exists(), "{text}: something was written");
    }
    // a folder with a sweep in it
    let (f, out) = slurm_dry_run(tmp.path(), "kept");
    let o = out.display().to_string();
    let before = std::fs::read(out.join("sweep.json")).unwrap();
    std::fs::write(out.join("point_000/case.yaml"), "# mine\n").unwrap();
    let again = bin()
        .args(["sweep", &f, "--out", &o, "--dry-run"])
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(
        stderr(&again).contains("holds a sweep already"),
        "{}",
        stderr(&again)
    );
    assert_eq!(std::fs::read(out.join("sweep.json")).unwrap(), before);
    assert_eq!(
        std::fs::read_to_string(out.join("point_000/case.yaml")).unwrap(),
        "# mine\n"
    );
}
