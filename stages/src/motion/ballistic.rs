//! `ballistic_motion`: liquid particles fall freely under gravity (u += g Δt,
//! r += u Δt), nothing else. It is not a flow model: it exists so that a chain
//! without `flow_step` still moves particles (pipeline tests, restart checks).

use serde::{Deserialize, Serialize};

use mpscast_pipeline::{Field, Kind, ParticleTable, Stage, StageError, StepContext};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BallisticParams {}

#[derive(Clone, Debug, Default)]
pub struct BallisticMotion;

/// Counts the particle-steps moved (so a restart test sees state carried over).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct BallisticState {
    pub particle_steps: u64,
}

impl Stage for BallisticMotion {
    type State = BallisticState;
    type Scratch = ();

    fn name(&self) -> &'static str {
        "ballistic_motion"
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Kind, Field::Position, Field::Velocity]
    }
    fn writes(&self) -> &'static [Field] {
        &[Field::Position, Field::Velocity]
    }
    fn spoils(&self) -> &'static [Field] {
        &[Field::AirSites]
    }
    fn over_ranks(&self) -> bool {
        true
    }

    fn apply(
        &self,
        t: &mut ParticleTable,
        state: &mut BallisticState,
        _scratch: &mut (),
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let d = t.dim;
        let mut moved = 0;
        let owned = ctx.owned(t.len());
        for i in 0..t.len() {
            if t.kind[i] != Kind::Liquid {
                continue;
            }
            for a in 0..d {
                t.velocity[i * d + a] += ctx.gravity[a] * ctx.dt;
                t.position[i * d + a] += t.velocity[i * d + a] * ctx.dt;
            }
            if i < owned {
                moved += 1;
            }
        }
        state.particle_steps += ctx.sum(moved as f64) as u64;
        Ok(())
    }

    fn figures(&self, s: &BallisticState, _scratch: &()) -> mpscast_pipeline::stage::Figures {
        [("particle_steps".to_string(), s.particle_steps.into())]
            .into_iter()
            .collect()
    }
}
