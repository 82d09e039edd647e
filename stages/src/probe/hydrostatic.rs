//! `probe_hydrostatic`: a still liquid column of initial height H on a floor at
//! `floor`. Measures, over the time window `average`, the mean pressure of the liquid
//! particles of the bottom layer (y < floor + r0) inside the `middle` x-range (the
//! middle half of the tank), against ρ κ g (H − y) at their mean height (κ the share
//! of gravity the chain's `flow_step` applies at each step: its creep flow's
//! `gravity_scale` or `creep_displacement`, 1 with inertia); also the
//! largest speed at the end of the run, how many particles left the column's box
//! (`column`, plus r0 of slack on every side), and the farthest a liquid particle
//! has moved within the window (after the column has settled), in its r0.

use serde::{Deserialize, Serialize};

use mpscast_pipeline::stage::{BuildContext, Figures, ParamError};
use mpscast_pipeline::{Field, Kind, ParticleTable, Probe, StageError, StepContext};

use crate::flow::params::FlowParams;
use crate::flow::pour_defaults::with_pour_defaults;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydrostaticParams {
    /// Initial column height H, m.
    pub height: f64,
    #[serde(default)]
    pub floor: f64,
    /// [min, max] per horizontal axis of the measured bottom particles.
    pub middle: Vec<[f64; 2]>,
    /// [t0, t1] of the time average, s.
    pub average: [f64; 2],
    /// The column's box (min, max per axis); a liquid particle outside it (by more
    /// than r0) has left the column.
    pub column: Vec<[f64; 2]>,
}

pub struct ProbeHydrostatic {
    p: HydrostaticParams,
    /// The chain's flow step, whose share of gravity the pressure stands in.
    flow: Option<FlowParams>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct HydrostaticState {
    /// Σ over steps in the window of Δt × (mean measured pressure, expected pressure).
    pub weighted: [f64; 2],
    pub window: f64,
    pub max_speed: f64,
    pub left_column: u64,
    pub steps_in_window: u64,
    /// Ids of the liquid particles when the window starts, ascending, and their
    /// positions.
    pub origin_ids: Vec<u32>,
    pub origin: Vec<f64>,
    /// The largest distance a liquid particle has moved in the window from where it
    /// stood when it started, in units of its r0.
    pub max_displacement: f64,
}

impl ProbeHydrostatic {
    pub fn build(p: HydrostaticParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        let d = ctx.config.dimension;
        if p.middle.len() != d - 1 || p.column.len() != d {
            return Err((
                "middle".into(),
                format!("middle needs {} ranges and column {d}", d - 1),
            ));
        }
        let flow = match ctx.config.stage_params("flow_step").next() {
            Some(v) => Some(
                serde_json::from_value::<FlowParams>(with_pour_defaults(v, ctx.config))
                    .map_err(|e| ("flow_step".to_string(), e.to_string()))?,
            ),
            None => None,
        };
        Ok(ProbeHydrostatic { p, flow })
    }
}

impl Probe for ProbeHydrostatic {
    type State = HydrostaticState;
    fn name(&self) -> &'static str {
        "probe_hydrostatic"
    }
    fn reads(&self) -> &'static [Field] {
        &[
            Field::Kind,
            Field::Position,
            Field::Velocity,
            Field::Pressure,
            Field::Density,
            Field::R0,
        ]
    }
    fn observe(
        &self,
        t: &ParticleTable,
        s: &mut HydrostaticState,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let d = t.dim;
        let now = ctx.time + ctx.dt;
        let share = self.flow.as_ref().map_or(1.0, |f| {
            f.gravity_share(ctx.time, ctx.dt, ctx.gravity, ctx.r0)
        });
        let g = share * ctx.gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
        let in_window = now > self.p.average[0] && ctx.time < self.p.average[1];
        if in_window && s.origin_ids.is_empty() {
            // where the liquid stands once the window starts
            let mut liquid: Vec<usize> = (0..t.len())
                .filter(|&i| t.kind[i] == Kind::Liquid)
                .collect();
            liquid.sort_by_key(|&i| t.id[i]);
            s.origin_ids = liquid.iter().map(|&i| t.id[i]).collect();
            s.origin = liquid
                .iter()
                .flat_map(|&i| t.position[i * d..(i + 1) * d].iter().copied())
                .collect();
        }
        let (mut psum, mut esum, mut count) = (0.0, 0.0, 0.0);
        let mut vmax = 0.0f64;
        let mut left = 0u64;
        for i in 0..t.len() {
            if t.kind[i] != Kind::Liquid {
                continue;
            }
            let x = &t.position[i * d..(i + 1) * d];
            let v: f64 = t.velocity[i * d..(i + 1) * d]
                .iter()
                .map(|u| u * u)
                .sum::<f64>()
                .sqrt();
            vmax = vmax.max(v);
            if let (true, Ok(k)) = (in_window, s.origin_ids.binary_search(&t.id[i])) {
                let moved: f64 = (0..d)
                    .map(|a| (x[a] - s.origin[k * d + a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                s.max_displacement = s.max_displacement.max(moved / t.r0[i]);
            }
            if (0..d).any(|a| {
                x[a] < self.p.column[a][0] - t.r0[i] || x[a] > self.p.column[a][1] + t.r0[i]
            }) {
                left += 1;
            }
            let y = x[d - 1];
            let inside =
                (0..d - 1).all(|a| self.p.middle[a][0] <= x[a] && x[a] <= self.p.middle[a][1]);
            if inside && y < self.p.floor + t.r0[i] {
                psum += t.pressure[i];
                esum += t.density[i] * g * (self.p.height - y);
                count += 1.0;
            }
        }
        s.max_speed = vmax;
        s.left_column = s.left_column.max(left);
        if in_window && count > 0.0 {
            let w = now.min(self.p.average[1]) - ctx.time.max(self.p.average[0]);
            s.weighted[0] += w * psum / count;
            s.weighted[1] += w * esum / count;
            s.window += w;
            s.steps_in_window += 1;
        }
        Ok(())
    }
    fn figures(&self, s: &HydrostaticState) -> Figures {
        let mut f = Figures::new();
        if s.window > 0.0 {
            let (p, e) = (s.weighted[0] / s.window, s.weighted[1] / s.window);
            f.insert("bottom_pressure_mean".into(), p.into());
            f.insert("bottom_pressure_expected".into(), e.into());
            f.insert("error_relative".into(), ((p - e) / e).into());
        }
        f.insert("steps_averaged".into(), s.steps_in_window.into());
        f.insert("max_speed_final".into(), s.max_speed.into());
        f.insert("particles_left_column".into(), s.left_column.into());
        f.insert("max_displacement_r0".into(), s.max_displacement.into());
        f
    }
}
