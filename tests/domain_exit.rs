//! `domain.on_exit`: a particle that leaves the domain stops the run (`stop`, the
//! default) or is deleted and counted (`remove`), and the count survives a restart.

use std::path::Path;

mod common;
use common::{assert_last_frames_identical, bin, frame_f64, newest_checkpoint, run_ok, stderr};

/// A water drop of 5 × 5 particles (0.1 kg/m each) moving right at 0.5 m/s over the
/// end of a steel ledge: most of it falls past the ledge and out of the domain's
/// bottom by t ≈ 0.3 s, the rest stays on the ledge.
const DROP: &str = r#"
name: a drop that falls out of the domain
dimension: 2
r0: 0.01
materials:
  water: {density: 1000, conductivity: 0.6, specific_heat: 4180, solidus: 273.15, liquidus: 273.15, viscosity: 1.0e-3}
  steel: {density: 7800, conductivity: 40, specific_heat: 500}
regions:
  - {name: ledge, material: steel, kind: mold, temperature: 293.15, shape: {box: {min: [0, 0.06], max: [0.1, 0.1]}}}
  - {name: drop, material: water, kind: liquid, temperature: 293.15, velocity: [0.5, 0], shape: {box: {min: [0.0, 0.1], max: [0.05, 0.15]}}}
domain: {min: [-0.05, -0.05], max: [0.3, 0.3], on_exit: ON_EXIT}
time: {end: 0.4, dt_max: 1.0e-3}
stages:
  - flow_step: {collision_distance: 0.8}
output: {every: 0.05}
checkpoint: {every_steps: 100}
"#;

const DROP_MASS: f64 = 25.0 * 0.1;

fn case(dir: &Path, on_exit: &str) -> std::path::PathBuf {
    let p = dir.join(format!("drop_{on_exit}.yaml"));
    std::fs::write(&p, DROP.replace("ON_EXIT", on_exit)).unwrap();
    p
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

/// Reference: mass conservation, exact up to the summation's rounding (1e-12
/// relative): the metal left plus the mass removed is the drop's 2.5 kg/m, and the
/// count removed plus the liquid left is its 25 particles. A removed particle's slot
/// holds NetCDF's fill value in the last frame, the others a position in the domain.
#[test]
fn particles_that_leave_are_removed_and_counted() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let p = case(tmp.path(), "remove");
    let o = run_ok(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let err = stderr(&o);
    let s = summary(&out);
    assert_eq!(s["status"], "finished");
    let removed = s["removed"]["particles"].as_u64().unwrap();
    let liquid = s["particles"]["liquid"].as_u64().unwrap();
    assert!(
        (10..25).contains(&removed),
        "{removed} removed: the drop should fall past the ledge in part"
    );
    assert_eq!(removed + liquid, 25);
    let mass = s["removed"]["mass"].as_f64().unwrap() + s["total_mass"].as_f64().unwrap();
    assert!(
        (mass / DROP_MASS - 1.0).abs() < 1e-12,
        "metal and removed mass {mass} against {DROP_MASS}"
    );
    assert!(
        err.contains(&format!("{removed} particles")) && err.contains("were removed"),
        "the end of the run says what was removed: {err}"
    );
    let last = common::times(&out.join("result.nc")).len() - 1;
    let x = frame_f64(&out.join("result.nc"), "position", last);
    let filled = x.chunks(2).filter(|p| p[0] > 1e30).count();
    assert_eq!(
        filled as u64, removed,
        "removed particles' slots hold the fill value"
    );
}

/// The default stops at the first particle outside, names the domain and the key that
/// would let it go, and leaves the checkpoint of the last good step.
#[test]
fn by_default_a_particle_that_leaves_stops_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let p = case(tmp.path(), "stop");
    let o = bin()
        .args(["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("particles left the domain") && err.contains("on_exit: remove"),
        "{err}"
    );
    assert_eq!(summary(&out)["status"], "failed");
    // the same case without the key: `stop` is the default
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace(", on_exit: stop", "");
    std::fs::write(&p, text).unwrap();
    let o = bin()
        .args([
            "run",
            p.to_str().unwrap(),
            "--out",
            tmp.path().join("d").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success() && stderr(&o).contains("particles left the domain"));
}

/// A run resumed after particles were removed continues with the same count and the
/// same bits as the run that was not interrupted.
#[test]
fn the_removed_count_survives_a_restart() {
    let tmp = tempfile::tempdir().unwrap();
    let p = case(tmp.path(), "remove");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let (p, a_out, b_out) = (
        p.to_str().unwrap(),
        a.to_str().unwrap(),
        b.to_str().unwrap(),
    );
    run_ok(&["run", p, "--out", a_out]);
    run_ok(&["run", p, "--out", b_out, "--set", "time.max_steps=300"]);
    let part = summary(&b)["removed"]["particles"].as_u64().unwrap();
    assert!(part > 0, "some particles are gone by step 300");
    let ck = newest_checkpoint(&b);
    run_ok(&[
        "resume",
        ck.to_str().unwrap(),
        "--set",
        "time.max_steps=1000",
    ]);
    assert_eq!(summary(&a)["removed"], summary(&b)["removed"]);
    assert_last_frames_identical(&a.join("result.nc"), &b.join("result.nc"));
}
