//! Each stage's output on a small fixed table, snapshot-tested: one step of the
//! stage alone from a fixed initial state, printed as a table.

use std::fmt::Write;

use mpscast_pipeline::config::load_str;
use mpscast_pipeline::{ParticleTable, RunSetup};

/// A 2-D scene: 3 × 2 liquid tin particles above a row of sand, 40 K apart.
const SCENE: &str = r#"
dimension: 2
r0: 0.002
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08, viscosity: 1.9e-3}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
regions:
  - {material: sand, kind: mold, temperature: 300, shape: {box: {min: [0, 0], max: [0.006, 0.002]}}}
  - {material: tin, kind: liquid, temperature: 540, velocity: [0.1, 0], shape: {box: {min: [0, 0.002], max: [0.006, 0.006]}}}
time: {end: 1, dt_max: 0.001}
output: {every: 1}
stages:
"#;

/// Runs one step of the chain items `stage_yaml` on the scene, with `set` overrides,
/// and prints the table.
fn one_step_with(stage_yaml: &str, set: &[&str]) -> String {
    let text = format!("{SCENE}  - {stage_yaml}\n");
    let set: Vec<_> = set
        .iter()
        .map(|s| mpscast_pipeline::config::parse_override(s).unwrap())
        .collect();
    let case = load_str(&text, "snapshot", &set).unwrap();
    let (setup, table) = RunSetup::prepare(case, &mpscast_stages::registry()).unwrap();
    let s0 = setup.initial_state(table);
    let mut s1 = setup.initial_state(ParticleTable::new(2));
    let dt = setup.step(&s0, &mut s1, &mut setup.workspace()).unwrap();
    format!("dt = {dt:e}\n{}", print(&s1.table))
}

fn one_step(stage_yaml: &str) -> String {
    one_step_with(stage_yaml, &[])
}

fn print(t: &ParticleTable) -> String {
    let mut s = String::from(
        "id kind   x          y          u          v          p          T          fs     r0\n",
    );
    for i in 0..t.len() {
        let _ = writeln!(
            s,
            "{:<2} {:<6} {:<10.4e} {:<10.4e} {:<10.3e} {:<10.3e} {:<10.3e} {:<10.5} {:<6.4} {:.5e}",
            t.id[i],
            t.kind[i].name(),
            t.position[2 * i],
            t.position[2 * i + 1],
            t.velocity[2 * i],
            t.velocity[2 * i + 1],
            t.pressure[i],
            t.temperature[i],
            t.solid_fraction[i],
            t.r0[i]
        );
    }
    s
}

#[test]
fn ballistic_motion() {
    insta::assert_snapshot!(one_step("ballistic_motion: {}"));
}

#[test]
fn thermal_step() {
    insta::assert_snapshot!(one_step("thermal_step: {}"));
}

/// Tin at its melting point over cold sand for 1 s; the threshold is set low so that
/// the bottom row freezes and records its freezing data.
#[test]
fn thermal_step_then_shrinkage_update() {
    let out = one_step_with(
        "thermal_step: {}\n  - shrinkage_update: {solid_threshold: 0.05}",
        &[
            "time.dt_max=1",
            "regions[1].temperature=505.08",
            "regions[1].velocity=[0, 0]",
        ],
    );
    assert!(out.contains(" solid "), "nothing froze:\n{out}");
    insta::assert_snapshot!(out);
}

/// A tank of sand (four rows thick, so that every wall particle has its full
/// neighbourhood) holding a 5 × 8 block of tin at rest: one semi-implicit step, after
/// which the block's interior carries pressure.
const TANK: &str = r#"
dimension: 2
r0: 0.002
kernel: {re_laplacian: 2.1}
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08, viscosity: 1.9e-3}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
regions:
  - {material: sand, kind: mold, temperature: 300, shape: {box_shell: {min: [0, 0], max: [0.01, 0.016], thickness: 0.008, open_top: true}}}
  - {material: tin, kind: liquid, temperature: 540, shape: {box: {min: [0, 0], max: [0.01, 0.016]}}}
domain: {min: [-0.01, -0.01], max: [0.02, 0.03]}
time: {end: 1, dt_max: 0.001}
output: {every: 1}
stages:
  - flow_step: {}
"#;

fn tank_step(set: &[&str]) -> ParticleTable {
    let set: Vec<_> = set
        .iter()
        .map(|s| mpscast_pipeline::config::parse_override(s).unwrap())
        .collect();
    let case = load_str(TANK, "snapshot", &set).unwrap();
    let (setup, table) = RunSetup::prepare(case, &mpscast_stages::registry()).unwrap();
    let s0 = setup.initial_state(table);
    let mut s1 = setup.initial_state(ParticleTable::new(2));
    setup.step(&s0, &mut s1, &mut setup.workspace()).unwrap();
    s1.table
}

/// One semi-implicit step of the tank. Besides the snapshot: the liquid below the
/// surface row carries pressure, and the pressure follows the PPE's source (with
/// `source_scale` 7 every pressure is 7 times as large, to the solver's tolerance),
/// so the snapshot fails if the source or the matrix changes.
#[test]
fn flow_step() {
    let t = tank_step(&[]);
    let liquid: Vec<usize> = (0..t.len())
        .filter(|&i| t.kind[i] == mpscast_pipeline::Kind::Liquid)
        .collect();
    let interior = liquid
        .iter()
        .filter(|&&i| t.position[2 * i + 1] < 0.012 && t.pressure[i] > 0.0)
        .count();
    assert!(
        interior >= 25,
        "{interior} liquid particles in the bottom six rows carry pressure"
    );
    let t7 = tank_step(&["stages[0].flow_step.source_scale=7"]);
    for &i in &liquid {
        let (p, p7) = (t.pressure[i], t7.pressure[i]);
        assert!(
            (p7 - 7.0 * p).abs() <= 1e-6 * (7.0 * p).abs().max(1.0),
            "particle {i}: p = {p}, with the source ×7 {p7}"
        );
    }
    // the liquid and the walls that carry pressure (the dummy mold does not)
    let mut shown = t.clone();
    let keep: Vec<bool> = (0..t.len())
        .map(|i| t.kind[i] == mpscast_pipeline::Kind::Liquid || t.pressure[i] != 0.0)
        .collect();
    shown.retain(&keep);
    insta::assert_snapshot!(print(&shown));
}
