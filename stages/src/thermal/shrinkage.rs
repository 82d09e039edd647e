//! `shrinkage_update` (design §4–5, eq. 13): density of every metal particle from its
//! temperature and solid fraction, 1/ρ = f_s/ρ_s(T) + (1 − f_s)/ρ_l(T); particle size
//! r0_i = (m_i/ρ_i)^(1/d) with the mass fixed; a liquid particle whose solid fraction
//! reaches the threshold becomes `solid` (fixed in space, a wall for the flow), and
//! its freezing record is written: time, G = |∇T| and Ṫ = −(dh/dt)/c_s at that moment.
//!
//! With `skin`, a liquid particle with an air particle within `skin.reach` × r0
//! becomes solid at the lower solid fraction `skin.threshold`: the solid that forms
//! first on a particle's air side makes the particle a rigid skin before its bulk
//! has frozen (the free surface's counterpart of the casting codes' critical solid
//! fraction, which SOLIDCast sets at 20–50 % by alloy: casting_facts.md §6.1). Only
//! the kind changes, so mass and enthalpy stay exact; what it does to the report
//! over 0.3–1.0 is in docs/notes.md (2026-12-24).
//!
//! Ṫ uses c_s: at the moment f_s reaches 1 a pure metal's temperature is still T_m,
//! and −ḣ/c_s is the rate at which it falls from then on. A solid particle stays
//! solid (no remelting), as in the article.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use mpscast_pipeline::config::KernelConfig;
use mpscast_pipeline::stage::{BuildContext, Figures, ParamError};
use mpscast_pipeline::table::particle_volume;
use mpscast_pipeline::{Field, Kind, ParticleTable, Stage, StageError, StepContext};

use crate::neighbour::step_grid;
use crate::operators::{gradient, separation, MixedKernel};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShrinkageParams {
    /// Solid fraction at which a liquid particle becomes solid (default 1.0).
    #[serde(default = "default_threshold")]
    pub solid_threshold: f64,
    /// A skin at the free surface: a liquid particle with air within `reach` × r0
    /// becomes solid at this (lower) solid fraction.
    #[serde(default)]
    pub skin: Option<SkinParams>,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SkinParams {
    /// Solid fraction at which a liquid particle next to air becomes solid.
    pub threshold: f64,
    /// How near an air particle must be, in the particle's r0 (default 1.5: the
    /// nearest and diagonal lattice neighbours).
    #[serde(default = "default_skin_reach")]
    pub reach: f64,
}

fn default_skin_reach() -> f64 {
    1.5
}

fn default_threshold() -> f64 {
    1.0
}

/// The solid fraction at which a particle freezes is taken `threshold − this`: f_s
/// comes from the enthalpy as 1 − (h − c_s T_m)/L, which at the end of the plateau
/// rounds to a few ulps below 1 (1 − 1e-16), and a particle held there would never
/// freeze at the default threshold 1. The margin is far above the rounding and far
/// below any change of f_s in a step.
const THRESHOLD_ROUNDING: f64 = 1e-12;

pub struct ShrinkageUpdate {
    threshold: f64,
    skin: Option<SkinParams>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ShrinkageState {
    pub metal_particles: u64,
    pub solid_particles: u64,
    pub metal_volume: f64,
    pub metal_volume_initial: f64,
    pub metal_mass: f64,
    pub metal_mass_initial: f64,
    /// Time the last liquid metal particle froze, s.
    pub all_solid_at: Option<f64>,
}

impl ShrinkageUpdate {
    pub fn build(p: ShrinkageParams, _ctx: &BuildContext) -> Result<Self, ParamError> {
        if !(p.solid_threshold > 0.0 && p.solid_threshold <= 1.0) {
            return Err((
                "solid_threshold".into(),
                format!("must lie in (0, 1], not {}", p.solid_threshold),
            ));
        }
        if let Some(k) = p.skin {
            if !(k.threshold > 0.0 && k.threshold <= p.solid_threshold) {
                return Err((
                    "skin.threshold".into(),
                    format!(
                        "must lie in (0, solid_threshold = {}], not {}",
                        p.solid_threshold, k.threshold
                    ),
                ));
            }
            if !(k.reach > 0.0 && k.reach <= 3.0) {
                return Err((
                    "skin.reach".into(),
                    format!("must lie in (0, 3] (in r0), not {}", k.reach),
                ));
            }
        }
        Ok(ShrinkageUpdate {
            threshold: p.solid_threshold,
            skin: p.skin,
        })
    }
}

/// |∇T_i| by the MPS gradient over neighbours of the same material, design §2 (with
/// T_j − T_i; no minimum correction, which is for pressure).
/// `kernel` is the PND kernel and `radius` its reach for the table's largest r0.
fn gradient_magnitude(
    t: &ParticleTable,
    ctx: &StepContext,
    kernel: &MixedKernel,
    radius: f64,
    rows: &[usize],
) -> Vec<f64> {
    let d = t.dim;
    let n0 = kernel.lattice(ctx.r0).n0;
    // the thermal step's grid of this step; the material test keeps metal only
    let cl = step_grid(t, ctx, radius);
    rows.par_iter()
        .map(|&i| {
            let mut same = Vec::new();
            cl.for_candidates(&t.position[i * d..(i + 1) * d], |j| {
                if j != i && t.material[j] == t.material[i] {
                    same.push(j);
                }
            });
            // row order: the sum then does not depend on which stage binned the grid
            same.sort_unstable();
            let vi = particle_volume(t.r0[i], d);
            let w = |j: usize, r: f64| {
                kernel.weight(r, t.r0[i], t.r0[j], vi, particle_volume(t.r0[j], d))
            };
            let g = gradient(
                &t.position,
                d,
                i,
                same,
                w,
                |j| t.temperature[j],
                t.temperature[i],
                n0,
                false,
            );
            g.iter().map(|x| x * x).sum::<f64>().sqrt()
        })
        .collect()
}

/// Whether an air particle lies within `reach` × r0_i of particle i, over the step's
/// shared grid `cl`.
fn air_within(t: &ParticleTable, cl: &crate::neighbour::CellList, i: usize, reach: f64) -> bool {
    let d = t.dim;
    let reach2 = (reach * t.r0[i]).powi(2);
    let mut near = false;
    cl.for_candidates(&t.position[i * d..(i + 1) * d], |j| {
        near = near || (t.kind[j] == Kind::Air && separation(&t.position, d, i, j).1 <= reach2);
    });
    near
}

impl Stage for ShrinkageUpdate {
    type State = ShrinkageState;
    type Scratch = ();

    fn name(&self) -> &'static str {
        "shrinkage_update"
    }
    fn reads(&self) -> &'static [Field] {
        &[
            Field::Kind,
            Field::Material,
            Field::Position,
            Field::Mass,
            Field::Temperature,
            Field::SolidFraction,
            Field::EnthalpyRate,
            Field::R0,
        ]
    }
    fn reach(&self, kernel: &KernelConfig) -> f64 {
        // the temperature gradient over the PND pairs, and the skin's air test
        kernel.re_pnd.max(self.skin.map_or(0.0, |k| k.reach))
    }
    fn writes(&self) -> &'static [Field] {
        &[
            Field::Kind,
            Field::Velocity,
            Field::Density,
            Field::R0,
            Field::FreezeRecord,
        ]
    }

    fn initial_state(&self, t: &ParticleTable, _ctx: &StepContext) -> ShrinkageState {
        let counts = t.count_by_kind();
        ShrinkageState {
            metal_particles: (counts[Kind::Liquid as usize] + counts[Kind::Solid as usize]) as u64,
            solid_particles: counts[Kind::Solid as usize] as u64,
            metal_volume: t.metal_volume(),
            metal_volume_initial: t.metal_volume(),
            metal_mass: t.metal_mass(),
            metal_mass_initial: t.metal_mass(),
            all_solid_at: None,
        }
    }

    fn apply(
        &self,
        t: &mut ParticleTable,
        s: &mut ShrinkageState,
        _scratch: &mut (),
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let d = t.dim;
        let mats = ctx.materials;
        {
            let (kind, mat, temp, fs, mass) = (
                &t.kind,
                &t.material,
                &t.temperature,
                &t.solid_fraction,
                &t.mass,
            );
            t.density
                .par_iter_mut()
                .zip(t.r0.par_iter_mut())
                .enumerate()
                .filter(|(i, _)| kind[*i].is_metal())
                .for_each(|(i, (rho, r0))| {
                    (*rho, *r0) = mats.get(mat[i]).shrunk(temp[i], fs[i], mass[i], d);
                });
        }
        // liquid at or past the lowest threshold that applies; under the bulk one only
        // the skin's, for a particle next to air
        let bulk = self.threshold - THRESHOLD_ROUNDING;
        let least = self.skin.map_or(bulk, |k| k.threshold - THRESHOLD_ROUNDING);
        let mut freezing: Vec<usize> = (0..t.len())
            .filter(|&i| t.kind[i] == Kind::Liquid && t.solid_fraction[i] >= least)
            .collect();
        let max_r0 = t.r0.iter().cloned().fold(0.0, f64::max);
        let kernel = MixedKernel::new(ctx.kernel.weight, ctx.kernel.re_pnd, d);
        let radius = kernel.search_radius(max_r0);
        if let Some(k) = self.skin {
            if freezing.iter().any(|&i| t.solid_fraction[i] < bulk) {
                // the step's shared grid: the one the gradient below uses, unless the
                // skin reaches farther than the PND kernel
                let cl = step_grid(t, ctx, radius.max(k.reach * max_r0));
                let tb: &ParticleTable = t;
                freezing = freezing
                    .into_par_iter()
                    .filter(|&i| tb.solid_fraction[i] >= bulk || air_within(tb, &cl, i, k.reach))
                    .collect();
            }
        }
        if !freezing.is_empty() {
            let g = gradient_magnitude(t, ctx, &kernel, radius, &freezing);
            let when = ctx.time + ctx.dt;
            for (&i, gi) in freezing.iter().zip(g) {
                t.kind[i] = Kind::Solid;
                for a in 0..d {
                    t.velocity[i * d + a] = 0.0;
                }
                t.freeze_time[i] = when;
                t.freeze_gradient[i] = gi;
                t.freeze_cooling_rate[i] =
                    -t.enthalpy_rate[i] / mats.get(t.material[i]).specific_heat_solid;
            }
        }
        // over ranks, of every rank's own rows
        let own = ctx.owned(t.len());
        let mut sums = [0.0; 4];
        for k in &t.kind[..own] {
            match k {
                Kind::Liquid => sums[0] += 1.0,
                Kind::Solid => sums[1] += 1.0,
                _ => {}
            }
        }
        sums[2] = t.metal_volume_of(own);
        sums[3] = t.metal_mass_of(own);
        ctx.sums(&mut sums);
        let (liquid, solid) = (sums[0] as u64, sums[1] as u64);
        s.metal_particles = liquid + solid;
        s.solid_particles = solid;
        s.metal_volume = sums[2];
        s.metal_mass = sums[3];
        if s.all_solid_at.is_none() && liquid == 0 && s.metal_particles > 0 {
            s.all_solid_at = Some(ctx.time + ctx.dt);
        }
        Ok(())
    }

    fn over_ranks(&self) -> bool {
        true
    }

    fn figures(&self, s: &ShrinkageState, _scratch: &()) -> Figures {
        let mut f = Figures::new();
        f.insert("metal_particles".into(), s.metal_particles.into());
        f.insert("solid_particles".into(), s.solid_particles.into());
        let frac = if s.metal_particles > 0 {
            s.solid_particles as f64 / s.metal_particles as f64
        } else {
            0.0
        };
        f.insert("frozen_fraction".into(), frac.into());
        f.insert("metal_volume".into(), s.metal_volume.into());
        f.insert("metal_volume_initial".into(), s.metal_volume_initial.into());
        f.insert(
            "volume_change_relative".into(),
            (s.metal_volume / s.metal_volume_initial - 1.0).into(),
        );
        f.insert("metal_mass".into(), s.metal_mass.into());
        f.insert(
            "metal_mass_change_relative".into(),
            (s.metal_mass / s.metal_mass_initial - 1.0).into(),
        );
        f.insert("all_solid_at".into(), s.all_solid_at.into());
        f
    }
}
