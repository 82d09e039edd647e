//! Regions of several particle spacings (`regions[*].r0`, issue 19): conduction
//! through a jump in spacing, energy in an adiabatic box of mixed sizes, an interface
//! resistance across a jump, and a still liquid in a tank with coarse walls. Each
//! compares a case with coarse regions against the same case at one fine spacing.

mod common;

use std::path::Path;

use common::*;

/// Each probe's temperature in the last row of probes.csv, by name.
fn last_temperatures(dir: &Path) -> Vec<(String, f64)> {
    let text = std::fs::read_to_string(dir.join("r/probes.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let last: Vec<&str> = lines.last().unwrap().split(',').collect();
    header
        .iter()
        .zip(&last)
        .filter(|(h, _)| h.ends_with(" temperature [K]"))
        .map(|(h, v)| (h.split(' ').next().unwrap().to_string(), v.parse().unwrap()))
        .collect()
}

const JUMP: &str = "configs/validation/conduction_jump.yaml";

/// A jump of 1:2 and of 1:4 (two of 1:2) in one material, 12.19 s after the wall
/// went to 400 K: on the far side of the jump the temperature is that of the slab
/// at one spacing within 1 % of the temperature drop from the wall there, and the
/// largest error against erfc stays below 1 % of the step, as at one spacing
/// (configs/validation/conduction_jump.yaml).
#[test]
fn a_spacing_jump_conducts_as_the_fine_lattice() {
    let (uniform, ud) = run_case_kept(JUMP, &["regions[2].r0=0.0005"]);
    let reference = last_temperatures(ud.path());
    let e_uniform = uniform["stages"]["probe_erfc"]["max_error_relative"]
        .as_f64()
        .unwrap();
    for (ratio, coarse) in [(2, 0.001), (4, 0.002)] {
        let (s, dir) = run_case_kept(JUMP, &[format!("regions[2].r0={coarse}")]);
        let e = s["stages"]["probe_erfc"]["max_error_relative"]
            .as_f64()
            .unwrap();
        eprintln!(
            "1:{ratio}: largest error against erfc {:.3} % (one spacing {:.3} %)",
            100.0 * e,
            100.0 * e_uniform
        );
        assert!(e < 0.01, "1:{ratio}: error {e} against erfc");
        for ((name, t), (_, t_ref)) in last_temperatures(dir.path()).iter().zip(&reference) {
            let drop = 400.0 - t_ref;
            let off = (t - t_ref) / drop;
            eprintln!(
                "1:{ratio}: {name}: {t:.3} K against {t_ref:.3} K at one spacing, {:+.3} % of the drop",
                100.0 * off
            );
            assert!(
                off.abs() <= 0.01,
                "1:{ratio}: {name} is {t} K, {t_ref} K at one spacing"
            );
        }
    }
}

/// With nothing held the heat only moves between particles: Σ m h stays to 1e-12
/// relative through jumps of 1:2, 1:4 and 1:8 (pairwise flows, symmetric to the bit
/// with the moment correction).
#[test]
fn mixed_sizes_keep_the_energy_of_an_adiabatic_box() {
    for coarse in [0.001, 0.002, 0.004] {
        let s = run_case(
            JUMP,
            &[
                format!("regions[2].r0={coarse}"),
                "stages[0].thermal_step.held=[]".into(),
                "time.end=3".into(),
            ],
        );
        let e = s["stages"]["thermal_step"]["energy_balance_relative"]
            .as_f64()
            .unwrap();
        eprintln!("adiabatic, coarse r0 {coarse}: energy balance {e:.2e}");
        assert!(e.abs() < 1e-12, "coarse r0 {coarse}: balance {e}");
    }
}

/// Two materials with an interface resistance, the coarse one at 4 r0
/// (configs/validation/interface_jump.yaml): at steady state the heat flow through
/// them is within 2 % of the series conductance q = ΔT / (L_a/k_a + R + L_b/k_b),
/// at the case's R = 1e-3 m²K/W and at 1e-2, where R carries most of the drop, and
/// within 2 % of the flow at one spacing.
#[test]
fn an_interface_resistance_across_a_jump_passes_the_series_conductance() {
    let case = "configs/validation/interface_jump.yaml";
    let flow = |s: &serde_json::Value| {
        s["stages"]["thermal_step"]["held_power"]["cold"]
            .as_f64()
            .unwrap()
            / 0.012
    };
    for r in [1e-3, 1e-2] {
        let contact = format!("interfaces=[{{between: [a, b], resistance: {r}}}]");
        let jump = flow(&run_case(case, &[contact.as_str()]));
        let uniform = flow(&run_case(case, &[contact.as_str(), "regions[2].r0=0.0005"]));
        let series = 100.0 / (4.25e-3 / 50.0 + r + 12.25e-3 / 20.0);
        eprintln!(
            "R {r}: {jump:.1} W/m² across the jump, {uniform:.1} at one spacing, {series:.1} by the series conductance"
        );
        let off = jump / series - 1.0;
        assert!(
            off.abs() <= 0.02,
            "R {r}: the flow is {off} off the series conductance"
        );
        let off = jump / uniform - 1.0;
        assert!(
            off.abs() <= 0.02,
            "R {r}: the jump changes the flow by {off}"
        );
    }
}

/// Runs the tank `case` with 16 cm walls at the water's spacing (0.01 m) and at 2 and
/// 4 times it, with `set` besides; for each coarse wall: the bottom pressure within 1 %
/// of the probe's reference, no particle out of the column, and the bottom pressure and
/// the farthest move the fine walls' to 1e-9. Returns the fine walls' probe figures.
fn coarse_walls_match_fine_walls(case: &str, set: &[&str], what: &str) -> serde_json::Value {
    let run = |r0: f64| {
        let mut s: Vec<String> = set.iter().map(|x| x.to_string()).collect();
        s.push("regions[0].shape.box_shell.thickness=0.16".into());
        s.push(format!("regions[0].r0={r0}"));
        run_case(case, &s)["stages"]["probe_hydrostatic"].clone()
    };
    let fine = run(0.01);
    let f = |p: &serde_json::Value, k: &str| p[k].as_f64().unwrap();
    for r0 in [0.02, 0.04] {
        let p = run(r0);
        eprintln!(
            "{what}, walls at {r0} m: bottom pressure {:.3} % from the reference, farthest move {:.4} r0 (fine walls {:.4} r0)",
            100.0 * f(&p, "error_relative"),
            f(&p, "max_displacement_r0"),
            f(&fine, "max_displacement_r0")
        );
        assert!(f(&p, "error_relative").abs() < 0.01, "{p}");
        assert_eq!(p["particles_left_column"], 0);
        for k in ["bottom_pressure_mean", "max_displacement_r0"] {
            let same = (f(&p, k) - f(&fine, k)).abs() <= 1e-9 * f(&fine, k).abs().max(1.0);
            assert!(same, "{k}: {p} against {fine}");
        }
    }
    fine
}

/// Still water in a tank whose walls are 16 cm thick, at 2 and 4 times the water's
/// spacing: the wall layer next to the water keeps the water's spacing, and the
/// bottom pressure is ρ g H within 1 % and the same as with fine walls (1e-9), as
/// is the farthest a particle moves once the column has settled.
#[test]
fn a_tank_with_coarse_walls_holds_still_water_as_one_with_fine_walls() {
    coarse_walls_match_fine_walls(
        "configs/validation/hydrostatic_2d.yaml",
        &[
            "time.end=1.5",
            "stages[1].probe_hydrostatic.average=[1.0,1.5]",
        ],
        "2-D tank",
    );
}

/// Issue 19's still tank: water 0.5 m deep in a tank whose 16 cm walls are at 4 times
/// the water's spacing, 10 s of creep flow with particle shifting (A = 0.01 at the
/// default radius): the bottom pressure is ρ g H within 1 % over 1–10 s, and no
/// particle moves 0.1 r0 from where it was at 1 s. (Walls at 2 times and at the
/// water's spacing give the same figures: the test above. Without shifting the
/// lattice shears from the surface's corners past 0.1 r0: docs/notes.md.)
#[test]
fn a_tank_with_coarse_walls_holds_still_water_for_10_s_with_shifting() {
    let case = "configs/validation/hydrostatic_2d.yaml";
    let r0 = 0.04;
    let set = [
        "regions[0].shape.box_shell.thickness=0.16".to_string(),
        format!("regions[0].r0={r0}"),
        "time.end=10".into(),
        "stages[1].probe_hydrostatic.average=[1.0,10.0]".into(),
        "stages[0].flow_step.shifting={coefficient: 0.01}".into(),
        "output.every=1".into(),
    ];
    let p = run_case(case, &set)["stages"]["probe_hydrostatic"].clone();
    let f = |k: &str| p[k].as_f64().unwrap();
    eprintln!(
        "tank walls at {r0} m, 10 s with shifting: bottom pressure {:.3} % from ρgH, farthest move {:.3} r0",
        100.0 * f("error_relative"),
        f("max_displacement_r0")
    );
    assert!(f("error_relative").abs() < 0.01, "{p}");
    assert!(f("max_displacement_r0") < 0.1, "{p}");
    assert_eq!(p["particles_left_column"], 0);
}

/// Issue 19's still tank in 3-D, at the castings' creep flow (Δt 0.04 s, the creep
/// step held at 0.0015 r0, as configs/sn_bridging_3d.yaml): water 0.2 m deep in a
/// tank whose 16 cm walls are at 2 and 4 times the water's spacing, 10 s. The bottom
/// pressure is ρ κ g H within 1 % (κ the share of gravity the creep step applies), no
/// particle moves 0.1 r0 from where it was at 1 s, and walls at the water's spacing
/// give the same figures (1e-9). At Δt 1 ms and full gravity the same tank is not
/// still (docs/notes.md).
#[test]
fn a_3d_tank_with_coarse_walls_holds_still_water_at_the_castings_creep_step() {
    let fine = coarse_walls_match_fine_walls(
        "configs/validation/hydrostatic_3d.yaml",
        &[
            "time.end=10",
            "time.dt_max=0.04",
            "stages[0].flow_step.creep_displacement=0.0015",
            "stages[1].probe_hydrostatic.average=[1.0,10.0]",
            "output.every=5",
        ],
        "3-D tank, 10 s at the castings' creep step",
    );
    let moved = fine["max_displacement_r0"].as_f64().unwrap();
    assert!(moved < 0.1, "{fine}");
}
