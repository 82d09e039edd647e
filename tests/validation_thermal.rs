//! The thermal validation cases of configs/validation/, run through the CLI at the
//! resolutions stated below; each reads its error from summary.json.

mod common;

use common::*;

/// erfc solution: at 100 particles over the heated depth (r0 = 0.5 mm) the largest
/// error is below 1 % of the temperature step; halving r0 lowers it (order > 0.8).
#[test]
fn conduction_1d_against_erfc() {
    let mut errors = vec![];
    for r0 in [0.002, 0.001, 0.0005] {
        let s = run_case(
            "configs/validation/conduction_1d.yaml",
            &[
                format!("r0={r0}"),
                format!("stages[1].probe_erfc.wall={}", -r0 / 2.0),
            ],
        );
        let p = &s["stages"]["probe_erfc"];
        let depth = p["heated_depth"].as_f64().unwrap();
        let e = p["max_error_relative"].as_f64().unwrap();
        eprintln!(
            "conduction_1d: r0 = {r0} m, {:.0} particles over the heated depth, error {:.4} %",
            depth / r0,
            100.0 * e
        );
        errors.push(e);
    }
    assert!(
        errors[2] < 0.01,
        "error {} at 100 particles over the heated depth",
        errors[2]
    );
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        eprintln!("conduction_1d: observed order {order:.2}");
        assert!(order > 0.8, "error does not fall with r0: {errors:?}");
    }
}

/// Neumann solution for Sn: X(10 s) = 2 λ √(α_s t) = 15.8 mm within 3 %, at r0 = 0.5 mm
/// (the case file runs r0 = 0.25 mm).
#[test]
fn stefan_sn_front() {
    let s = run_case(
        "configs/validation/stefan_sn.yaml",
        &["r0=0.0005", "stages[1].probe_stefan.wall=-0.00025"],
    );
    let p = &s["stages"]["probe_stefan"];
    let (x, want, e) = (
        p["front"].as_f64().unwrap(),
        p["front_exact"].as_f64().unwrap(),
        p["error_relative"].as_f64().unwrap(),
    );
    eprintln!(
        "stefan_sn: X(10 s) = {:.3} mm, exact {:.3} mm, error {:.2} %",
        1e3 * x,
        1e3 * want,
        100.0 * e
    );
    assert!((want - 0.01584).abs() < 5e-5, "reference front {want}");
    assert!(e.abs() < 0.03, "front {x} against {want}");
}

/// The explicit limit of a case (summary.json's `explicit_limit`, s), from a run of
/// two steps.
fn explicit_limit(case: &str, set: &[&str]) -> f64 {
    let mut set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    set.push("time.max_steps=2".into());
    let s = run_case(case, &set);
    s["stages"]["thermal_step"]["explicit_limit"]
        .as_f64()
        .unwrap()
}

/// A run of `case` with the implicit heat step at `factor` times its explicit limit;
/// returns the summary after checking that no step was split and that the Newton
/// iteration met its tolerance.
fn implicit_at(case: &str, set: &[&str], factor: f64) -> serde_json::Value {
    let limit = explicit_limit(case, set);
    let mut set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    set.push("stages[0].thermal_step.scheme=implicit".into());
    set.push(format!("time.dt_max={}", factor * limit));
    let s = run_case(case, &set);
    let th = &s["stages"]["thermal_step"];
    assert_eq!(th["steps"], th["substeps"], "a step was split: {th}");
    let residual = th["residual_kelvin"].as_f64().unwrap();
    assert!(residual <= 1e-6, "Newton residual {residual} K");
    eprintln!(
        "{case} at {factor}× the explicit limit ({:.3e} s): {:.2} Newton and {:.1} PCG iterations a step, residual {residual:.1e} K, energy balance {:.1e}",
        factor * limit,
        th["newton_iterations_per_step"].as_f64().unwrap(),
        th["solver_iterations_per_step"].as_f64().unwrap(),
        th["energy_balance_relative"].as_f64().unwrap(),
    );
    s
}

/// Backward Euler at 10 and 50 times the explicit limit keeps the erfc case within
/// its tolerance (1 % of the step at t_end).
#[test]
fn conduction_1d_implicit_at_large_steps() {
    for factor in [10.0, 50.0] {
        let s = implicit_at("configs/validation/conduction_1d.yaml", &[], factor);
        let e = s["stages"]["probe_erfc"]["max_error_relative"]
            .as_f64()
            .unwrap();
        eprintln!("conduction_1d implicit {factor}×: error {:.3} %", 100.0 * e);
        assert!(e < 0.01, "{factor}×: error {e}");
    }
}

/// Backward Euler at 10 and 50 times the explicit limit keeps the Stefan front within
/// 3 % of Neumann's (the explicit test's resolution, r0 = 0.5 mm).
#[test]
fn stefan_sn_implicit_at_large_steps() {
    let set = ["r0=0.0005", "stages[1].probe_stefan.wall=-0.00025"];
    for factor in [10.0, 50.0] {
        let s = implicit_at("configs/validation/stefan_sn.yaml", &set, factor);
        let e = s["stages"]["probe_stefan"]["error_relative"]
            .as_f64()
            .unwrap();
        eprintln!(
            "stefan_sn implicit {factor}×: front error {:.2} %",
            100.0 * e
        );
        assert!(e.abs() < 0.03, "{factor}×: front error {e}");
    }
}

/// With nothing held, the implicit step keeps Σ m h to round-off (1e-12 relative):
/// it ends with the pairwise flows at the solved temperatures, so the PCG's
/// tolerance shows in the residual, not in the energy. The melt freezes against the
/// chill meanwhile, so latent heat moves too.
#[test]
fn implicit_heat_keeps_the_energy_of_an_adiabatic_box() {
    let set = [
        "r0=0.0005",
        "stages[1].probe_stefan.wall=-0.00025",
        "stages[0].thermal_step.held=[]",
    ];
    let s = implicit_at("configs/validation/stefan_sn.yaml", &set, 50.0);
    let e = s["stages"]["thermal_step"]["energy_balance_relative"]
        .as_f64()
        .unwrap();
    assert!(e.abs() < 1e-12, "energy balance {e}");
}

/// The Sn 2-D section (configs/sn_bridging_2d.yaml) freezes at the same time with
/// either heat scheme, and with the air and the explicit heat stepped on every 8th
/// step only (`every_steps`: a heat step of 0.32 s, as the 3-D case's 8 × 40 ms, the
/// flow moving on between), within 1 %, at the case's own steps.
#[test]
fn the_sn_section_freezes_at_the_same_time_with_either_scheme_and_every_eighth_step() {
    let case = "configs/sn_bridging_2d.yaml";
    let time = |set: &[&str]| {
        let s = run_case(case, set);
        assert_eq!(s["status"], "solidified");
        s["simulated_time"].as_f64().unwrap()
    };
    let explicit = time(&["stages[2].thermal_step.scheme=explicit"]);
    let implicit = time(&["stages[2].thermal_step.scheme=implicit"]);
    let every = time(&[
        "stages[1].air_coupling.every_steps=8",
        "stages[2].thermal_step.every_steps=8",
    ]);
    eprintln!(
        "sn_bridging_2d: solid at {explicit:.2} s explicit, {implicit:.2} s implicit, {every:.2} s every 8th step"
    );
    for (what, t) in [("implicit", implicit), ("every 8th step", every)] {
        assert!(
            (t / explicit - 1.0).abs() < 0.01,
            "solid at {explicit} s explicit, {t} s {what}"
        );
    }
}

/// The heat stepped on every 4th step over the time since it last was: the Stefan
/// front within the explicit test's 3 % (time lost or counted twice would move it by
/// half), and with nothing held Σ m h kept to round-off (1e-12 relative).
#[test]
fn heat_stepped_every_fourth_step_keeps_the_stefan_front_and_the_energy() {
    let base = [
        "r0=0.0005",
        "stages[1].probe_stefan.wall=-0.00025",
        "stages[0].thermal_step.every_steps=4",
    ];
    let s = run_case("configs/validation/stefan_sn.yaml", &base);
    let (th, steps) = (&s["stages"]["thermal_step"], s["steps"].as_u64().unwrap());
    assert_eq!(th["steps"], steps / 4, "of {steps} steps: {th}");
    let e = s["stages"]["probe_stefan"]["error_relative"]
        .as_f64()
        .unwrap();
    eprintln!("stefan_sn every 4th step: front error {:.2} %", 100.0 * e);
    assert!(e.abs() < 0.03, "front error {e}");
    let mut set = base.to_vec();
    set.push("stages[0].thermal_step.held=[]");
    let s = run_case("configs/validation/stefan_sn.yaml", &set);
    let e = s["stages"]["thermal_step"]["energy_balance_relative"]
        .as_f64()
        .unwrap();
    assert!(e.abs() < 1e-12, "energy balance {e}");
}
