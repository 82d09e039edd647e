//! A stage written outside mpscast, registered by name and used from YAML.
//!
//! `drip` adds one liquid particle at a fixed point every `every_steps` steps, up to
//! `count` particles: a toy source, just enough to show the three things a stage
//! needs: its parameters (deserialised from its YAML map), its declared reads and
//! writes, and its checkpointed state (the number already emitted).
//!
//! Run: `cargo run --example custom_stage -- OUT_DIR`

use mpscast_pipeline::config::load_str;
use mpscast_pipeline::stage::{factory, Figures};
use mpscast_pipeline::{
    Field, Kind, Particle, ParticleTable, RunSetup, Runner, Stage, StageError, StepContext,
};
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DripParams {
    pub at: Vec<f64>,
    pub every_steps: u64,
    pub count: u32,
    pub material: String,
    pub temperature: f64,
}

pub struct Drip {
    at: Vec<f64>,
    every_steps: u64,
    count: u32,
    material: u8,
    temperature: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DripState {
    pub emitted: u32,
}

impl Stage for Drip {
    type State = DripState;
    type Scratch = ();
    fn name(&self) -> &'static str {
        "drip"
    }
    fn reads(&self) -> &'static [Field] {
        &[]
    }
    fn writes(&self) -> &'static [Field] {
        &[
            Field::Kind,
            Field::Position,
            Field::Velocity,
            Field::Mass,
            Field::Enthalpy,
            Field::Temperature,
            Field::Density,
            Field::R0,
        ]
    }
    fn capacity(&self) -> usize {
        self.count as usize
    }
    fn apply(
        &self,
        t: &mut ParticleTable,
        s: &mut DripState,
        _scratch: &mut (),
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        if s.emitted < self.count && ctx.step % self.every_steps == 0 {
            let m = ctx.materials.get(self.material);
            let h = m.enthalpy(self.temperature, false);
            let (temperature, fs) = m.state(h);
            let density = m.density(temperature, fs);
            t.push(Particle {
                kind: Kind::Liquid,
                material: self.material,
                position: self.at.clone(),
                velocity: vec![0.0; ctx.dim],
                mass: density * mpscast_pipeline::table::particle_volume(ctx.r0, ctx.dim),
                enthalpy: h,
                temperature,
                solid_fraction: fs,
                density,
                r0: ctx.r0,
            });
            s.emitted += 1;
        }
        Ok(())
    }
    fn figures(&self, s: &DripState, _scratch: &()) -> Figures {
        [("emitted".to_string(), s.emitted.into())]
            .into_iter()
            .collect()
    }
}

/// The standard stages plus `drip`.
pub fn registry() -> mpscast_pipeline::StageRegistry {
    let mut r = mpscast_stages::registry();
    r.register(
        "drip",
        factory(|p: DripParams, ctx| {
            let material = ctx.config.material_index(&p.material).ok_or_else(|| {
                (
                    "material".to_string(),
                    format!("unknown material `{}`", p.material),
                )
            })?;
            if p.every_steps == 0 {
                return Err(("every_steps".to_string(), "must be at least 1".to_string()));
            }
            Ok(Drip {
                at: p.at,
                every_steps: p.every_steps,
                count: p.count,
                material,
                temperature: p.temperature,
            })
        }),
    );
    r
}

pub const CASE: &str = r#"
name: drip example
dimension: 2
r0: 0.002
materials:
  tin: {density: {liquid: 6957, solid: 7157}, conductivity: 30, specific_heat: 250, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  sand: {density: 1600, conductivity: 0.52, specific_heat: 1170}
regions:
  - {material: sand, kind: mold, temperature: 298.15, shape: {box_shell: {min: [0, 0], max: [0.04, 0.08], thickness: 0.004, open_top: true}}}
time: {end: 0.02, dt_max: 0.001}
stages:
  - drip: {at: [0.02, 0.07], every_steps: 4, count: 3, material: tin, temperature: 540}
  - ballistic_motion: {}
output: {every: 0.005}
"#;

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "runs/custom_stage".into());
    let case = load_str(CASE, "custom_stage.rs (embedded)", &[])?;
    let (setup, table) = RunSetup::prepare(case, &registry())?;
    let mut runner = Runner::start(setup, table, std::path::Path::new(&out), true)?;
    let summary = runner.run(&std::sync::atomic::AtomicBool::new(false), &mut |_| {})?;
    eprintln!(
        "{} steps, {} particles, results in {out}",
        summary.steps, summary.particles_total
    );
    Ok(())
}
