//! `probe_stefan`: one-phase Neumann problem (casting_facts.md §4.1): liquid at T_m,
//! wall held below T_m from t = 0; front X(t) = 2 λ √(α_s t) from the wall. The
//! simulated front is the frozen volume per cross-section: X = (x_start − wall) +
//! Σ f_s V / A, A = Σ V / length, over the particles of `material`. Error measure:
//! (X − X_exact) / X_exact at the times `at`.

use serde::{Deserialize, Serialize};

use mpscast_pipeline::stage::{BuildContext, Figures, ParamError};
use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::{Field, ParticleTable, Probe, StageError, StepContext};

use super::{due, in_band, ProbeRecord};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StefanParams {
    pub material: String,
    /// Where the wall temperature is imposed, m (along axis 0).
    pub wall: f64,
    /// Where the metal starts and how long it is along axis 0, m.
    pub metal_start: f64,
    pub length: f64,
    /// λ of λ e^{λ²} erf λ = St/√π.
    pub lambda: f64,
    /// α_s, m²/s (default k_s/(ρ_s c_s)).
    #[serde(default)]
    pub diffusivity: Option<f64>,
    /// Only particles whose other coordinates lie in [min, max] (see `probe_erfc`).
    #[serde(default)]
    pub lateral: Option<Vec<[f64; 2]>>,
    pub at: Vec<f64>,
}

pub struct ProbeStefan {
    p: StefanParams,
    material: u8,
    alpha: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct StefanState {
    pub records: Vec<ProbeRecord>,
}

impl ProbeStefan {
    pub fn build(p: StefanParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        let (material, alpha) = super::material_and_diffusivity(&p.material, p.diffusivity, ctx)?;
        Ok(ProbeStefan { p, material, alpha })
    }
}

impl Probe for ProbeStefan {
    type State = StefanState;
    fn name(&self) -> &'static str {
        "probe_stefan"
    }
    fn reads(&self) -> &'static [Field] {
        &[
            Field::Position,
            Field::Material,
            Field::SolidFraction,
            Field::R0,
        ]
    }
    fn observe(
        &self,
        t: &ParticleTable,
        s: &mut StefanState,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let now = ctx.time + ctx.dt;
        for _ in due(&self.p.at, s.records.len(), now) {
            let (mut frozen, mut total) = (0.0, 0.0);
            for i in 0..t.len() {
                if t.material[i] == self.material && in_band(t, i, 0, self.p.lateral.as_deref()) {
                    let v = particle_volume(t.r0[i], t.dim);
                    frozen += t.solid_fraction[i] * v;
                    total += v;
                }
            }
            let x = (self.p.metal_start - self.p.wall) + frozen / (total / self.p.length);
            let exact = 2.0 * self.p.lambda * (self.alpha * now).sqrt();
            s.records.push(ProbeRecord {
                time: now,
                error: (x - exact) / exact,
                measured: x,
                expected: exact,
            });
        }
        Ok(())
    }
    fn figures(&self, s: &StefanState) -> Figures {
        let mut f = Figures::new();
        f.insert("error_measure".into(), "(X - X_exact) / X_exact".into());
        f.insert("diffusivity".into(), self.alpha.into());
        f.insert(
            "records".into(),
            serde_json::to_value(&s.records).unwrap_or_default(),
        );
        if let Some(last) = s.records.last() {
            f.insert("front".into(), last.measured.into());
            f.insert("front_exact".into(), last.expected.into());
            f.insert("error_relative".into(), last.error.into());
        }
        f
    }
}
