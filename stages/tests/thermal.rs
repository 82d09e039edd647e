//! Validation of `thermal_step` and `shrinkage_update`.

mod common;

use common::*;
use mpscast_pipeline::Kind;

fn lattice_case(dim: usize) -> String {
    let (min, max) = if dim == 2 {
        ("[0, 0]", "[0.08, 0.06]")
    } else {
        ("[0, 0, 0]", "[0.05, 0.04, 0.03]")
    };
    format!(
        r#"
dimension: {dim}
r0: 0.01
kernel: {{weight: mps, re_pnd: 1.2, re_laplacian: 1.2}}
materials:
  m: {{density: 1000, conductivity: 2, specific_heat: 500}}
regions:
  - {{material: m, kind: mold, temperature: 300, shape: {{box: {{min: {min}, max: {max}}}}}}}
time: {{end: 1, dt_max: 1}}
output: {{every: 1}}
stages:
  - thermal_step: {{}}
"#
    )
}

/// Reference: c_k = 1.2 and the `mps` weight make eq. (8) the explicit 5-point
/// (7-point) finite-difference step, T' = T + Δt k/(ρ c r0²) Σ_nb (T_j − T_i), with
/// missing neighbours at the edges (insulated). Tolerance 1e-12 relative.
#[test]
fn one_step_equals_finite_differences_on_the_lattice() {
    for dim in [2, 3] {
        let (setup, mut s) = setup(&lattice_case(dim));
        let t = &mut s.table;
        let n = t.len();
        for i in 0..n {
            let p = t.pos(i).to_vec();
            let temp = 300.0
                + 40.0 * (p[0] * 37.0).sin() * (p[1] * 23.0).cos()
                + if dim == 3 { 10.0 * p[2] * 50.0 } else { 0.0 };
            t.temperature[i] = temp;
            t.enthalpy[i] = 500.0 * temp;
        }
        let before = s.table.clone();
        advance(&setup, &mut s, 1);
        assert_eq!(
            figures(&setup, &s, "thermal_step")["substeps"],
            1,
            "the test needs one sub-step"
        );
        let (k, rho, c, r0, dt) = (2.0, 1000.0, 500.0, 0.01, 1.0);
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        for i in 0..n {
            let pi = before.pos(i);
            let mut sum = 0.0;
            for j in 0..n {
                let r2: f64 = (0..dim).map(|a| (before.pos(j)[a] - pi[a]).powi(2)).sum();
                if (r2.sqrt() - r0).abs() < 1e-9 {
                    sum += before.temperature[j] - before.temperature[i];
                }
            }
            let fd = dt * k / (rho * c * r0 * r0) * sum;
            let mps = s.table.temperature[i] - before.temperature[i];
            worst = worst.max((mps - fd).abs());
            scale = scale.max(fd.abs());
        }
        assert!(scale > 0.1, "the test field must change");
        assert!(
            worst <= 1e-12 * scale,
            "{dim}-D: largest difference {worst:e} K against changes up to {scale:e} K"
        );
    }
}

/// Sn and sand with their interface resistance (the article's first case).
const TIN_SAND: &str = r#"
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
interfaces:
  - {between: [tin, sand], resistance: 1.0e-3}
"#;

fn two_materials() -> String {
    format!(
        r#"
dimension: 2
r0: 0.002
{TIN_SAND}
regions:
  - {{material: sand, kind: mold, temperature: 300, shape: {{box_shell: {{min: [0, 0], max: [0.02, 0.02], thickness: 0.008}}}}}}
  - {{material: tin, kind: liquid, temperature: 520, shape: {{box: {{min: [0, 0], max: [0.02, 0.02]}}}}}}
time: {{end: 100, dt_max: 0.05}}
output: {{every: 1}}
stages:
  - thermal_step: {{}}
  - shrinkage_update: {{}}
"#
    )
}

/// Reference: an adiabatic box (nothing outside the particles) conserves Σ m h;
/// tolerance 1e-12 relative over 1000 steps, with freezing under way.
#[test]
fn adiabatic_box_conserves_energy_to_round_off() {
    let (setup, mut s) = setup(&two_materials());
    let e0 = s.table.total_energy();
    let m0 = s.table.metal_mass();
    advance(&setup, &mut s, 1000);
    assert_eq!(s.step, 1000);
    let e1 = s.table.total_energy();
    let rel = ((e1 - e0) / e0).abs();
    assert!(rel < 1e-12, "Σ m h changed by {rel:e} relative");
    assert_eq!(
        s.table.metal_mass().to_bits(),
        m0.to_bits(),
        "metal mass changed"
    );
    let solid = s.table.kind.iter().filter(|k| **k == Kind::Solid).count();
    assert!(
        solid > 0,
        "nothing froze: the test must exercise latent heat"
    );
}

/// A bar of two materials in series between two held ends. Reference: the steady
/// flux ΔT / (L1/k1 + R + L2/k2); tolerance 2 %. The imposed temperatures sit at the
/// centres of the held particles, so L is measured from the held layer next to the
/// bar, half a spacing outside the bar's region, to the interface. Laplacian radius
/// c_k = 1.2: with longer radii the rows along the bar's insulated sides lose the
/// neighbours outside and conduct less (measured: −4 % at c_k = 4, 40 rows).
#[test]
fn series_bar_with_interface_resistance_has_the_series_flux() {
    let (r0, n1, n2, rows) = (0.001, 24.0, 24.0, 10.0);
    let (k1, k2, res) = (50.0, 10.0, 2.0e-4);
    let relap = 1.2;
    let (l1, l2) = (n1 * r0, n2 * r0);
    let h = rows * r0;
    let yaml = format!(
        r#"
dimension: 2
r0: {r0}
kernel: {{re_laplacian: {relap}}}
materials:
  a: {{density: 1000, conductivity: {k1}, specific_heat: 100}}
  b: {{density: 1000, conductivity: {k2}, specific_heat: 100}}
  hot: {{density: 1000, conductivity: {k1}, specific_heat: 100}}
  cold: {{density: 1000, conductivity: {k2}, specific_heat: 100}}
interfaces:
  - {{between: [a, b], resistance: {res}}}
regions:
  - {{material: hot, kind: mold, temperature: 400, shape: {{box: {{min: [-0.006, 0], max: [0, {h}]}}}}}}
  - {{material: a, kind: mold, temperature: 350, shape: {{box: {{min: [0, 0], max: [{l1}, {h}]}}}}}}
  - {{material: b, kind: mold, temperature: 350, shape: {{box: {{min: [{l1}, 0], max: [{l12}, {h}]}}}}}}
  - {{material: cold, kind: mold, temperature: 300, shape: {{box: {{min: [{l12}, 0], max: [{l12e}, {h}]}}}}}}
time: {{end: 200, dt_max: 0.5}}
output: {{every: 10}}
stages:
  - thermal_step: {{held: [hot, cold]}}
"#,
        l12 = l1 + l2,
        l12e = l1 + l2 + 0.006
    );
    let (setup, mut s) = setup(&yaml);
    advance(&setup, &mut s, 400);
    let f = figures(&setup, &s, "thermal_step");
    let p_hot = f["held_power"]["hot"].as_f64().unwrap();
    let p_cold = f["held_power"]["cold"].as_f64().unwrap();
    assert!(
        ((p_hot + p_cold) / p_cold).abs() < 1e-4,
        "not steady: {p_hot} W/m in, {p_cold} W/m out"
    );
    let q = p_cold / h; // W/m² through the bar
    let want = 100.0 / ((l1 + 0.5 * r0) / k1 + res + (l2 + 0.5 * r0) / k2);
    let err = (q - want) / want;
    eprintln!(
        "series bar: flux {q:.2} W/m², expected {want:.2} W/m², error {:.3} %",
        100.0 * err
    );
    assert!(
        err.abs() < 0.02,
        "flux {q} W/m² against {want} W/m² ({:.2} %)",
        100.0 * err
    );
}

/// A slab of liquid Sn freezing in a closed insulated box cooled from one side.
/// References: metal volume Σ r0^d falls by 1 − ρ_l/ρ_s = 2.79 % (tolerance 10 % of
/// that figure); mass constant to round-off; heat out through the cooled wall equals
/// the fall of Σ m h within 1e-9 relative.
#[test]
fn freezing_slab_shrinks_by_the_density_deficit_and_closes_the_energy_balance() {
    let yaml = r#"
dimension: 2
r0: 0.001
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  chill: {density: 7157, conductivity: 60, specific_heat: 240}
  insulation: {density: 1000, conductivity: 0, specific_heat: 1000}
regions:
  - {material: chill, kind: mold, temperature: 405.08, shape: {box: {min: [-0.004, 0], max: [0, 0.01]}}}
  - {material: tin, kind: liquid, temperature: 510, shape: {box: {min: [0, 0], max: [0.012, 0.01]}}}
  - {material: insulation, kind: mold, temperature: 300, shape: {box_shell: {min: [-0.004, 0], max: [0.012, 0.01], thickness: 0.004}}}
time: {end: 30, dt_max: 0.05}
output: {every: 1}
stages:
  - thermal_step: {held: [chill]}
  - shrinkage_update: {}
"#;
    let (setup, mut s) = setup(yaml);
    let e0 = s.table.total_energy();
    let m0 = s.table.metal_mass();
    let v0 = s.table.metal_volume();
    advance(&setup, &mut s, 100_000);
    let sh = figures(&setup, &s, "shrinkage_update");
    assert_eq!(sh["frozen_fraction"], 1.0, "not all frozen: {sh:?}");
    let drop = 1.0 - s.table.metal_volume() / v0;
    let want = 1.0 - 6957.0 / 7157.0;
    eprintln!(
        "freezing slab: volume fell {:.4} %, expected {:.4} %",
        100.0 * drop,
        100.0 * want
    );
    assert!(
        ((drop - want) / want).abs() < 0.10,
        "volume fell {drop}, expected {want}"
    );
    assert_eq!(s.table.metal_mass(), m0);
    let th = figures(&setup, &s, "thermal_step");
    let out = th["held_heat"]["chill"].as_f64().unwrap();
    let fall = e0 - s.table.total_energy();
    let rel = ((out - fall) / fall).abs();
    eprintln!(
        "freezing slab: heat out {out:.6e} J/m, fall of Σ m h {fall:.6e} J/m, mismatch {rel:e}"
    );
    assert!(rel < 1e-9, "heat out {out} against fall {fall}: {rel:e}");
}

/// The thermal step keeps the pairs of mold rows with only mold in reach from one
/// step to the next in its scratch. Reference: the same steps taken with a fresh
/// workspace every step (nothing kept), bit for bit, while liquid falls through the mold
/// (ballistic, so it enters the reach of kept rows and leaves it again).
#[test]
fn kept_mold_pairs_give_the_bits_of_a_fresh_search() {
    let yaml = &format!(
        r#"
dimension: 2
r0: 0.002
{TIN_SAND}
regions:
  - {{material: sand, kind: mold, temperature: 300, shape: {{box: {{min: [0, 0], max: [0.03, 0.02]}}}}}}
  - {{material: tin, kind: liquid, temperature: 600, shape: {{box: {{min: [0.008, 0.026], max: [0.016, 0.034]}}}}}}
domain: {{min: [-0.01, -0.2], max: [0.04, 0.05]}}
time: {{end: 1, dt_max: 0.002}}
output: {{every: 1}}
stages:
  - ballistic_motion: {{}}
  - thermal_step: {{}}
"#
    );
    let (kept, mut a) = setup(yaml);
    let (_, mut b) = setup(yaml);
    let mut next = kept.initial_state(mpscast_pipeline::ParticleTable::new(2));
    let mut ws = kept.workspace();
    for step in 0..60 {
        kept.step(&a, &mut next, &mut ws)
            .unwrap_or_else(|e| panic!("{e}"));
        std::mem::swap(&mut a, &mut next);
        let (fresh, _) = setup(yaml);
        fresh
            .step(&b, &mut next, &mut fresh.workspace())
            .unwrap_or_else(|e| panic!("{e}"));
        std::mem::swap(&mut b, &mut next);
        let same = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(
            same(&a.table.enthalpy, &b.table.enthalpy)
                && same(&a.table.position, &b.table.position),
            "step {step}: kept pairs differ from a fresh search"
        );
    }
    // the liquid passed through the mold: rows were kept, then touched
    let lowest = (0..a.table.len())
        .filter(|&i| a.table.kind[i] != Kind::Mold)
        .map(|i| a.table.pos(i)[1])
        .fold(f64::INFINITY, f64::min);
    assert!(
        lowest < 0.01,
        "the liquid must reach into the mold (lowest {lowest})"
    );
    let warmed = (0..a.table.len())
        .filter(|&i| a.table.kind[i] == Kind::Mold && a.table.temperature[i] > 300.0 + 1e-9)
        .count();
    assert!(
        warmed > 10,
        "the mold must take heat ({warmed} rows warmed)"
    );
}
