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

/// Runs one step of `stage_yaml` (a chain item) on the scene and prints the table.
fn one_step(stage_yaml: &str) -> String {
    let text = format!("{SCENE}  - {stage_yaml}\n");
    let case = load_str(&text, "snapshot", &[]).unwrap();
    let (setup, table) = RunSetup::prepare(case, &mpscast_stages::registry()).unwrap();
    let s0 = setup.initial_state(table);
    let mut s1 = setup.initial_state(ParticleTable::new(2));
    let dt = setup.step(&s0, &mut s1).unwrap();
    format!("dt = {dt:e}\n{}", print(&s1.table))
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
