//! `probe_surge_front`: the dam break's surge front (Martin & Moyce 1952, Table 2):
//! Z = x_front / a against T = t √(2g/a), x_front = largest x of a liquid particle
//! plus r0/2. Error measure: max over the reference points with T ≥ `from` of
//! |Z(T) − Z_ref| / Z_ref, Z(T) interpolated linearly between steps.

use serde::{Deserialize, Serialize};

use mpscast_pipeline::stage::{BuildContext, Figures, ParamError};
use mpscast_pipeline::{Field, Kind, ParticleTable, Probe, StageError, StepContext};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurgeParams {
    /// Column width a, m.
    pub a: f64,
    /// Position of the closed end wall, m (x is measured from it).
    #[serde(default)]
    pub wall: f64,
    /// Reference points [T, Z].
    pub reference: Vec<[f64; 2]>,
    /// Compare the points with T ≥ this.
    #[serde(default = "one")]
    pub from: f64,
}

fn one() -> f64 {
    1.0
}

pub struct ProbeSurge {
    p: SurgeParams,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SurgeState {
    /// (T, Z) after every step.
    pub samples: Vec<[f64; 2]>,
}

impl ProbeSurge {
    pub fn build(p: SurgeParams, _ctx: &BuildContext) -> Result<Self, ParamError> {
        if !(p.a > 0.0) {
            return Err(("a".into(), "must be positive".into()));
        }
        Ok(ProbeSurge { p })
    }

    /// (T_ref, Z_ref, Z_sim, relative error) for the reference points reached.
    pub fn compare(&self, s: &SurgeState) -> Vec<[f64; 4]> {
        self.compare_offset(s, 0.0)
    }

    /// As `compare`, with the simulated front read at T_ref − `offset`.
    fn compare_offset(&self, s: &SurgeState, offset: f64) -> Vec<[f64; 4]> {
        let mut out = vec![];
        for &[tr, zr] in self.p.reference.iter().filter(|r| r[0] >= self.p.from) {
            let tr_sim = tr - offset;
            let Some(k) = s.samples.iter().position(|x| x[0] >= tr_sim) else {
                continue;
            };
            let z = if k == 0 {
                s.samples[0][1]
            } else {
                let ([t0, z0], [t1, z1]) = (s.samples[k - 1], s.samples[k]);
                z0 + (z1 - z0) * (tr_sim - t0) / (t1 - t0)
            };
            out.push([tr, zr, z, (z - zr) / zr]);
        }
        out
    }

    /// The clock offset ΔT in [0, 0.5] (steps of 0.001) for which the simulated front
    /// read at T − ΔT fits the reference best in the measure the validation uses, the
    /// largest relative error over the points (a minimax fit; the smaller ΔT on a
    /// tie), with that error. The experiment's clock started with its gate still in
    /// the way, which a solver that releases the column at once does not model: Lethe
    /// shifts its curve by 0.175 for it, and the reference MPS code (MPS-Basic) leads
    /// the table by 0.267 on its own dam break.
    pub fn clock_offset(&self, s: &SurgeState) -> Option<(f64, f64)> {
        let n = self.compare(s).len();
        (0..=500)
            .map(|k| k as f64 * 1e-3)
            .filter_map(|dt| {
                let c = self.compare_offset(s, dt);
                (n > 0 && c.len() == n).then(|| {
                    let worst = c.iter().map(|x| x[3].abs()).fold(0.0, f64::max);
                    (worst, dt)
                })
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)))
            .map(|(worst, dt)| (dt, worst))
    }
}

impl Probe for ProbeSurge {
    type State = SurgeState;
    fn name(&self) -> &'static str {
        "probe_surge_front"
    }
    fn reads(&self) -> &'static [Field] {
        &[Field::Kind, Field::Position, Field::R0]
    }
    fn initial_state(&self, t: &ParticleTable, ctx: &StepContext) -> SurgeState {
        let mut s = SurgeState::default();
        s.samples.push([0.0, self.front(t) / self.p.a]);
        let _ = ctx;
        s
    }
    fn observe(
        &self,
        t: &ParticleTable,
        s: &mut SurgeState,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let g = ctx.gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
        let tt = (ctx.time + ctx.dt) * (2.0 * g / self.p.a).sqrt();
        s.samples.push([tt, self.front(t) / self.p.a]);
        Ok(())
    }
    fn figures(&self, s: &SurgeState) -> Figures {
        let cmp = self.compare(s);
        let worst = cmp.iter().map(|c| c[3].abs()).fold(0.0, f64::max);
        let mut f = Figures::new();
        f.insert(
            "error_measure".into(),
            "max |Z - Z_ref| / Z_ref over T >= from".into(),
        );
        f.insert("max_error_relative".into(), worst.into());
        f.insert("points_compared".into(), cmp.len().into());
        if let Some((dt, worst)) = self.clock_offset(s) {
            f.insert(
                "clock_offset".into(),
                serde_json::json!({"offset_T": dt, "max_error_relative": worst}),
            );
        }
        f.insert(
            "comparison".into(),
            serde_json::to_value(&cmp).unwrap_or_default(),
        );
        f
    }
}

impl ProbeSurge {
    fn front(&self, t: &ParticleTable) -> f64 {
        let d = t.dim;
        (0..t.len())
            .filter(|&i| t.kind[i] == Kind::Liquid)
            .map(|i| t.position[i * d] + 0.5 * t.r0[i] - self.p.wall)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}
