//! The chain's audit of the stages' declarations (pipeline/src/audit.rs, debug builds):
//! a stage that writes or reads a column it does not declare stops the run with the
//! column named; every stage of this crate passes it (the casting and validation
//! tests run with it).

use mpscast_pipeline::config::load_str;
use mpscast_pipeline::stage::factory;
use mpscast_pipeline::{
    Field, Kind, ParticleTable, RunSetup, Stage, StageError, StageRegistry, StepContext,
};

/// What the test stage does besides its declared work (scaling the velocity).
#[derive(Clone, Copy, serde::Deserialize, Default)]
#[serde(rename_all = "snake_case")]
enum Lie {
    #[default]
    None,
    /// Also sets the temperature, which it does not declare in writes().
    WritesTemperature,
    /// Scales the velocity by the mass, which it does not declare in reads().
    ReadsMass,
}

#[derive(serde::Deserialize)]
struct Params {
    #[serde(default)]
    lie: Lie,
}

struct Damp {
    lie: Lie,
}

impl Stage for Damp {
    type State = ();
    type Scratch = ();
    fn name(&self) -> &'static str {
        "damp"
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Kind, Field::Velocity]
    }
    fn writes(&self) -> &'static [Field] {
        &[Field::Velocity]
    }
    fn apply(
        &self,
        t: &mut ParticleTable,
        _s: &mut (),
        _sc: &mut (),
        _ctx: &StepContext,
    ) -> Result<(), StageError> {
        let d = t.dim;
        for i in 0..t.len() {
            if t.kind[i] != Kind::Liquid {
                continue;
            }
            let f = match self.lie {
                Lie::ReadsMass => 0.5 + 1e-3 * t.mass[i],
                _ => 0.5,
            };
            for a in 0..d {
                t.velocity[i * d + a] *= f;
            }
            if let Lie::WritesTemperature = self.lie {
                t.temperature[i] += 1.0;
            }
        }
        Ok(())
    }
}

fn run(lie: &str) -> Result<(), String> {
    let yaml = format!(
        r#"
dimension: 2
r0: 0.01
materials:
  m: {{density: 1000, conductivity: 1, specific_heat: 1000, solidus: 200, liquidus: 200}}
regions:
  - {{material: m, kind: liquid, temperature: 300, velocity: [0.1, 0], shape: {{box: {{min: [0, 0], max: [0.04, 0.04]}}}}}}
domain: {{min: [-1, -1], max: [1, 1]}}
time: {{end: 1, dt_max: 0.01}}
output: {{every: 1}}
stages:
  - damp: {{lie: {lie}}}
"#
    );
    let mut registry = StageRegistry::new();
    registry.register("damp", factory(|p: Params, _| Ok(Damp { lie: p.lie })));
    let case = load_str(&yaml, "test", &[]).map_err(|e| e.to_string())?;
    let (setup, table) = RunSetup::prepare(case, &registry).map_err(|e| e.to_string())?;
    let mut s = setup.initial_state(table);
    let mut next = setup.initial_state(ParticleTable::new(2));
    let mut ws = setup.workspace();
    for _ in 0..3 {
        setup
            .step(&s, &mut next, &mut ws)
            .map_err(|e| e.to_string())?;
        std::mem::swap(&mut s, &mut next);
    }
    Ok(())
}

#[test]
#[cfg_attr(not(debug_assertions), ignore = "the audit runs in debug builds")]
fn a_stage_that_keeps_to_its_declarations_runs() {
    run("none").unwrap();
}

#[test]
#[cfg_attr(not(debug_assertions), ignore = "the audit runs in debug builds")]
fn an_undeclared_write_stops_the_run_naming_the_column() {
    let e = run("writes_temperature").unwrap_err();
    assert!(
        e.contains(
            "stage `damp` failed: changed `temperature`, which it does not declare in writes()"
        ),
        "{e}"
    );
}

#[test]
#[cfg_attr(not(debug_assertions), ignore = "the audit runs in debug builds")]
fn an_undeclared_read_stops_the_run_naming_the_columns_it_may_read() {
    let e = run("reads_mass").unwrap_err();
    assert!(e.contains("stage `damp` failed"), "{e}");
    assert!(e.contains("it wrote other `velocity`"), "{e}");
    assert!(e.contains("`mass`"), "{e}");
}
