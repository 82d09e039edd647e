//! Flow validation cases, through the CLI; errors from summary.json.

mod common;

use common::*;

/// Runs the hydrostatic column at r0 = 0.02 m (the case file runs 0.01 m) with `set`
/// besides. References: bottom-layer pressure averaged over t = 1–3 s within 2 % of
/// ρ g (H − y); no particle leaves the column; largest speed below 0.01 m/s at 3 s.
fn hydrostatic_2d_column_with(set: &[&str], what: &str) {
    let mut all = vec!["r0=0.02", "regions[0].shape.box_shell.thickness=0.08"];
    all.extend_from_slice(set);
    let s = run_case("configs/validation/hydrostatic_2d.yaml", &all);
    let p = &s["stages"]["probe_hydrostatic"];
    let e = p["error_relative"].as_f64().unwrap();
    let v = p["max_speed_final"].as_f64().unwrap();
    eprintln!(
        "{what}: bottom pressure error {:.3} %, max speed {v:.2e} m/s",
        100.0 * e
    );
    assert!(e.abs() < 0.02, "bottom pressure error {e}");
    assert!(v < 0.01, "max speed {v} m/s at t = 3 s");
    assert_eq!(p["particles_left_column"], 0);
}

/// The hydrostatic column with the creep-flow option.
#[test]
fn hydrostatic_2d_column() {
    hydrostatic_2d_column_with(&[], "hydrostatic_2d");
}

/// The same column with two pressure corrections a step: the step's pressure is the
/// sum of the passes' (the second pass alone holds only what the first left).
#[test]
fn a_column_corrected_twice_a_step_keeps_its_hydrostatic_pressure() {
    hydrostatic_2d_column_with(
        &["stages[0].flow_step.corrections=2"],
        "hydrostatic_2d, two corrections a step",
    );
}

/// The case file's copy of Martin & Moyce's Table 2 is the data file kept beside it
/// (configs/validation/data/, a copy of the project's reference data).
#[test]
fn dam_break_reference_is_the_shared_table() {
    let csv = std::fs::read_to_string(
        repo().join("configs/validation/data/martin_moyce_1952_surge_front.csv"),
    )
    .unwrap();
    let want: Vec<[f64; 2]> = csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('T') && !l.is_empty())
        .map(|l| {
            let mut it = l.split(',').map(|x| x.trim().parse::<f64>().unwrap());
            [it.next().unwrap(), it.next().unwrap()]
        })
        .collect();
    let yaml =
        std::fs::read_to_string(repo().join("configs/validation/dam_break_2d.yaml")).unwrap();
    let line = yaml
        .lines()
        .find(|l| l.trim_start().starts_with("reference:"))
        .unwrap();
    let inner = line.split_once('[').unwrap().1;
    let got: Vec<[f64; 2]> = inner
        .split("], [")
        .map(|p| {
            let p = p.trim_matches(|c| c == '[' || c == ']' || c == ' ');
            let mut it = p.split(',').map(|x| x.trim().parse::<f64>().unwrap());
            [it.next().unwrap(), it.next().unwrap()]
        })
        .collect();
    assert_eq!(got, want);
}

/// Martin & Moyce dam break, 20 particles across a. The experiment's clock ran from
/// before its gate was out of the way, which a solver that releases the column at
/// once does not model, so a gate-less solver is held to the course of the front
/// after a clock offset. Reference: the open-source MPS code MPS-Basic, on its own
/// dam break, leads Table 2 by ΔT = 0.267 (and +19 % unshifted at T = 1.19, as
/// mpscast does); Lethe's Navier–Stokes solver shifts by 0.175. Tolerances: the
/// best-fit offset (minimax over the tabulated T ≥ 1, fitted in [0, 0.5]) no larger
/// than MPS-Basic's 0.267, and every point within 3 % after it (measured: ΔT = 0.249,
/// 2.6 %). It fails if the front's speed is wrong at any time, whatever its start.
#[test]
fn dam_break_surge_front_after_the_clock_offset() {
    let s = run_case::<&str>("configs/validation/dam_break_2d.yaml", &[]);
    let p = &s["stages"]["probe_surge_front"];
    assert!(p["points_compared"].as_u64().unwrap() >= 12);
    let off = p["clock_offset"]["offset_T"].as_f64().unwrap();
    let e = p["clock_offset"]["max_error_relative"].as_f64().unwrap();
    eprintln!(
        "dam break: clock offset ΔT = {off}, largest error after it {:.2} % (unshifted {:.1} %)",
        100.0 * e,
        100.0 * p["max_error_relative"].as_f64().unwrap()
    );
    assert!(
        off <= 0.267,
        "clock offset ΔT = {off} above MPS-Basic's 0.267"
    );
    assert!(
        e < 0.03,
        "front error {e} after the offset ΔT = {off}: {}",
        p["comparison"]
    );
}

/// The pressure solve stopped at a volume error (`volume_tolerance`, here 1e-5 of a
/// particle's volume a step, with the multigrid preconditioner) instead of at a
/// relative residual keeps the dam break's front. References: Martin & Moyce's
/// table, held to the bounds of `dam_break_surge_front_after_the_clock_offset`
/// (best-fit clock offset ≤ 0.267, every point within 3 % after it); and the solve
/// to a relative residual of 1e-10, within 1 % for T ≤ 2.2, while the surge is
/// several particles thick. Later the front is a thin tongue whose leading particle
/// moves with round-off: the default 1e-8 differs from 1e-10 by up to 2 % there,
/// 1e-12 by 0.4 % (docs/notes.md, 2026-12-21), so no solver setting is held to it.
#[test]
fn a_solve_stopped_at_its_volume_error_keeps_the_front() {
    let z = |set: &[&str]| -> (Vec<[f64; 3]>, f64, f64) {
        let s = run_case("configs/validation/dam_break_2d.yaml", set);
        let p = &s["stages"]["probe_surge_front"];
        let off = p["clock_offset"]["offset_T"].as_f64().unwrap();
        let e = p["clock_offset"]["max_error_relative"].as_f64().unwrap();
        let z = p["comparison"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let p: Vec<f64> = p
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                [p[0], p[2], 0.0]
            })
            .collect();
        (z, off, e)
    };
    let a = z(&["stages[0].flow_step.tolerance=1e-10"]).0;
    let (b, off, e) = z(&[
        "stages[0].flow_step.volume_tolerance=1e-5",
        "stages[0].flow_step.preconditioner=multigrid",
    ]);
    assert!(
        off <= 0.267,
        "clock offset ΔT = {off} above MPS-Basic's 0.267"
    );
    assert!(e < 0.03, "front error {e} after the offset ΔT = {off}");
    assert_eq!(a.len(), b.len());
    assert!(a.iter().filter(|p| p[0] <= 2.2).count() >= 6);
    for (p, q) in a.iter().zip(&b).filter(|(p, _)| p[0] <= 2.2) {
        let e = (q[1] / p[1] - 1.0).abs();
        assert!(
            e < 0.01,
            "T = {}: Z {} against {} ({:.2} %)",
            p[0],
            q[1],
            p[1],
            100.0 * e
        );
    }
}
