//! `probe_erfc`: semi-infinite slab, initially at T_0, whose wall is held at T_w from
//! t = 0. Exact solution T = T_w + (T_0 − T_w) erf(ξ / (2√(α t))), ξ the distance from
//! the wall along `axis`. Error measure: max |T − T_exact| / |T_0 − T_w| over the
//! particles of `material` (within the lateral band, if given), at the times `at`.

use serde::{Deserialize, Serialize};

use mpscast_pipeline::stage::{BuildContext, Figures, ParamError};
use mpscast_pipeline::{Field, ParticleTable, Probe, StageError, StepContext};

use super::{due, erf, in_band, ProbeRecord};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErfcParams {
    pub material: String,
    #[serde(default)]
    pub axis: usize,
    /// Where the wall temperature is imposed along `axis`, m.
    pub wall: f64,
    pub wall_temperature: f64,
    pub initial_temperature: f64,
    /// Thermal diffusivity, m²/s (default: k/(ρ c) of the material's solid values).
    #[serde(default)]
    pub diffusivity: Option<f64>,
    /// Only particles whose other coordinates lie in [min, max] (a band along the
    /// slab's centre, away from its insulated sides), per other axis in order.
    #[serde(default)]
    pub lateral: Option<Vec<[f64; 2]>>,
    /// Times of the comparisons, s.
    pub at: Vec<f64>,
}

pub struct ProbeErfc {
    p: ErfcParams,
    material: u8,
    alpha: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ErfcState {
    pub records: Vec<ProbeRecord>,
}

impl ProbeErfc {
    pub fn build(p: ErfcParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        let (material, alpha) = super::material_and_diffusivity(&p.material, p.diffusivity, ctx)?;
        if p.axis >= ctx.config.dimension {
            return Err((
                "axis".into(),
                format!("must be below the dimension {}", ctx.config.dimension),
            ));
        }
        Ok(ProbeErfc { p, material, alpha })
    }

    fn in_band(&self, t: &ParticleTable, i: usize) -> bool {
        in_band(t, i, self.p.axis, self.p.lateral.as_deref())
    }
}

impl Probe for ProbeErfc {
    type State = ErfcState;
    fn name(&self) -> &'static str {
        "probe_erfc"
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Position, Field::Material, Field::Temperature]
    }
    fn observe(
        &self,
        t: &ParticleTable,
        s: &mut ErfcState,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let now = ctx.time + ctx.dt;
        for _ in due(&self.p.at, s.records.len(), now) {
            let step = self.p.initial_temperature - self.p.wall_temperature;
            let mut worst = 0.0f64;
            let mut at = (0.0, 0.0);
            for i in 0..t.len() {
                if t.material[i] != self.material || !self.in_band(t, i) {
                    continue;
                }
                let xi = t.position[i * t.dim + self.p.axis] - self.p.wall;
                let exact =
                    self.p.wall_temperature + step * erf(xi / (2.0 * (self.alpha * now).sqrt()));
                let e = (t.temperature[i] - exact).abs() / step.abs();
                if e > worst {
                    worst = e;
                    at = (t.temperature[i], exact);
                }
            }
            s.records.push(ProbeRecord {
                time: now,
                error: worst,
                measured: at.0,
                expected: at.1,
            });
        }
        Ok(())
    }
    fn figures(&self, s: &ErfcState) -> Figures {
        let mut f = Figures::new();
        f.insert(
            "error_measure".into(),
            "max |T - T_exact| / |T_0 - T_w|".into(),
        );
        f.insert("diffusivity".into(), self.alpha.into());
        f.insert(
            "records".into(),
            serde_json::to_value(&s.records).unwrap_or_default(),
        );
        if let Some(last) = s.records.last() {
            f.insert("max_error_relative".into(), last.error.into());
            f.insert(
                "heated_depth".into(),
                (4.0 * (self.alpha * last.time).sqrt()).into(),
            );
        }
        f
    }
}
