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
