//! The parameters of `flow_step` (its YAML map), each with its default beside it, and
//! their validation.

use serde::Deserialize;

use mpscast_pipeline::stage::ParamError;

use crate::solver::Preconditioner;

/// The source term of the pressure Poisson equation (eq. 10; `ppe::ppe_source`).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PpeSource {
    /// (ρ/Δt²)(n* − n0)/n0: the number-density error.
    #[default]
    Pnd,
    /// −(ρ/Δt) ∇·u* + γ (ρ/Δt²)(n* − n0)/n0 (Tanaka & Masunaga 2010).
    Mixed,
}

/// How a particle is found to be on the free surface (`surface::free_surface`).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceTest {
    /// n*/n0 < β only.
    #[default]
    Density,
    /// Also require an asymmetric neighbourhood: |Σ r_ij w_ij| / n0 > `asymmetry` r0.
    NeighbourDistribution,
}

/// Particle shifting of the liquid (`shifting::shift`).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShiftingParams {
    /// A: the fraction of a particle's displacement from a regular arrangement
    /// removed each step, in (0, 1].
    pub coefficient: f64,
    /// c_s: the shifting kernel's radius in r0. Default 2.3 in 2-D and 2.5 in 3-D,
    /// where the mps weight's shifting resists a zig-zag shear of the square
    /// (cubic) lattice (`shifting`).
    #[serde(default)]
    pub radius: Option<f64>,
}

impl ShiftingParams {
    /// c_s in dimension `d`.
    pub fn radius_in(&self, d: usize) -> f64 {
        self.radius.unwrap_or(if d == 3 { 2.5 } else { 2.3 })
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowParams {
    /// β: a particle with n*/n0 below β is on the free surface (p = 0). Default 0.97
    /// (Koshizuka & Oka 1996).
    #[serde(default = "default::beta")]
    pub beta: f64,
    /// With `neighbour_distribution`: n*/n0 below this is free surface whatever the
    /// neighbourhood (an isolated particle has no asymmetry to show). Default 0.8.
    #[serde(default = "default::beta_low")]
    pub beta_low: f64,
    /// Which free-surface test. Default `density`.
    #[serde(default)]
    pub surface_test: SurfaceTest,
    /// With `neighbour_distribution`: the asymmetry |Σ r_ij w_ij|/n0 above which a
    /// particle with n* < β n0 is free surface, in r0. Default 0.2.
    #[serde(default = "default::asymmetry")]
    pub asymmetry: f64,
    /// The PPE source while the flow has inertia. Default `pnd`.
    #[serde(default)]
    pub ppe_source: PpeSource,
    /// The PPE source while the flow is creep flow. Default `pnd`: with the mixed
    /// source the creeping melt's number-density error, restored by only γ of itself
    /// a step, settles at about 1/γ times what each step's gravity predictor adds;
    /// the number-density source restores all of it every step.
    #[serde(default)]
    pub creep_source: PpeSource,
    /// Multiply the pressure gradient by the inverse of its moment matrix (Khayyer &
    /// Gotoh 2011's corrective matrix): exact for a linear pressure on a stencil cut
    /// by the free surface or by the dummy particles, which the plain operator is not.
    /// Default off.
    #[serde(default)]
    pub corrected_gradient: bool,
    /// γ of the mixed source. Default 0.01 (Tanaka & Masunaga's). Each step restores
    /// γ of the number-density error, so it settles at ~1/γ times what a step's
    /// predictor adds, and metal that freezes meanwhile keeps it.
    #[serde(default = "default::relaxation")]
    pub relaxation: f64,
    /// Coefficient on the PPE source (Hirata & Anzai 2017's adjusting coefficient).
    /// Default 1.
    #[serde(default = "default::one")]
    pub source_scale: f64,
    /// Pressure corrections per step (1: the plain method). Default 1.
    #[serde(default = "default::one_count")]
    pub corrections: usize,
    /// Relative residual ‖r‖/‖b‖ at which the PCG stops. Default 1e-8.
    #[serde(default = "default::tolerance")]
    pub tolerance: f64,
    /// The volume error at which the PCG stops as well: when no row's residual r_i
    /// leaves more than this fraction of its volume uncorrected,
    /// Δt² |r_i| / (ρ_i V_i) ≤ volume_tolerance (the number-density error eq. (10)'s
    /// row would still remove). Default none: `tolerance` alone.
    #[serde(default)]
    pub volume_tolerance: Option<f64>,
    /// PCG iterations before a solve counts as failed. Default 2000.
    #[serde(default = "default::max_iterations")]
    pub max_iterations: usize,
    /// The PCG's preconditioner. Default IC(0) (`incomplete_cholesky`).
    #[serde(default)]
    pub preconditioner: Preconditioner,
    /// N: the preconditioner is built on the matrix with the couplings between N
    /// blocks of rows dropped, the blocks a recursive coordinate bisection of the
    /// rows' positions gives (the CG itself uses the whole matrix): the iterations a
    /// run over N ranks with a preconditioner local to each rank takes. The pressure
    /// is the same to the solve's tolerance. Default none (one block).
    #[serde(default)]
    pub preconditioner_blocks: Option<usize>,
    /// α: collision distance as a fraction of the pair's mean r0. Default 0.5.
    #[serde(default = "default::collision_distance")]
    pub collision_distance: f64,
    /// e: restitution of the collision guard. Default 0.2.
    #[serde(default = "default::restitution")]
    pub restitution: f64,
    /// Creep flow (no inertia term), Hirata & Anzai 2011. Default off.
    #[serde(default)]
    pub creep: bool,
    /// Switch to creep flow from this time on, s (a pour with inertia, then the slow
    /// melt of the freezing casting as creep flow). Default none.
    #[serde(default)]
    pub creep_after: Option<f64>,
    /// κ, the gravity adjustment coefficient, applied while the flow is creep flow.
    /// Default 1.
    #[serde(default = "default::one")]
    pub gravity_scale: f64,
    /// The creep predictor's step κ |g| Δt², as a fraction of r0: κ follows Δt so
    /// that the step stays this (κ at most 1), in place of `gravity_scale`. The
    /// creeping melt is moved by this step and pushed back by the PPE every step, and
    /// its packing, hence its volume, follows the step, not Δt (docs/notes.md,
    /// 2026-12-24 (afternoon)). Default none (κ is `gravity_scale`).
    #[serde(default)]
    pub creep_displacement: Option<f64>,
    /// Artificial compressibility α, 1/Pa (Ikeda et al. 2001): the PPE gains the term
    /// (ρ α / Δt²) p on its diagonal side, ∇²p − (ρα/Δt²) p = source. Default 0, the
    /// plain incompressible equation.
    #[serde(default)]
    pub compressibility: f64,
    /// δ/r0: the neighbours are filtered from candidates within reach + δ kept from
    /// step to step, built again once a particle has moved δ/2 (Verlet lists). 0
    /// searches the step's own grid at each pass. The lists hold the same pairs
    /// either way; with a skin they are in ascending row order. Default 0.
    #[serde(default)]
    pub neighbour_skin: f64,
    /// Particle shifting of the liquid after the corrector. Default none.
    #[serde(default)]
    pub shifting: Option<ShiftingParams>,
    /// Viscous limit Δt ≤ viscous_number r0²/ν. Default 0.2.
    #[serde(default = "default::viscous_number")]
    pub viscous_number: f64,
}

mod default {
    pub fn beta() -> f64 {
        0.97
    }
    pub fn beta_low() -> f64 {
        0.8
    }
    pub fn asymmetry() -> f64 {
        0.2
    }
    pub fn relaxation() -> f64 {
        0.01
    }
    pub fn one() -> f64 {
        1.0
    }
    pub fn one_count() -> usize {
        1
    }
    pub fn tolerance() -> f64 {
        1e-8
    }
    pub fn max_iterations() -> usize {
        2000
    }
    pub fn collision_distance() -> f64 {
        0.5
    }
    pub fn restitution() -> f64 {
        0.2
    }
    pub fn viscous_number() -> f64 {
        0.2
    }
}

impl FlowParams {
    /// Whether the step starting at `time` is a creep step (`creep`, or `creep_after`
    /// passed).
    pub fn creeps_at(&self, time: f64) -> bool {
        self.creep || self.creep_after.is_some_and(|t| time >= t)
    }

    /// The share of gravity the step starting at `time` applies: κ in creep flow, 1
    /// with inertia.
    pub fn gravity_share(&self, time: f64, dt: f64, gravity: &[f64], r0: f64) -> f64 {
        if self.creeps_at(time) {
            self.creep_gravity_scale(dt, gravity, r0)
        } else {
            1.0
        }
    }

    /// κ of a creep step of `dt` under `gravity` at spacing `r0`.
    pub fn creep_gravity_scale(&self, dt: f64, gravity: &[f64], r0: f64) -> f64 {
        let g = gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
        match self.creep_displacement {
            Some(c) if g > 0.0 && dt > 0.0 => (c * r0 / (g * dt * dt)).min(1.0),
            _ => self.gravity_scale,
        }
    }

    /// The parameters as given, or the first key out of its range.
    pub fn validate(self) -> Result<Self, ParamError> {
        let p = self;
        let bad = |k: &str, m: String| Err((k.to_string(), m));
        if !(p.beta > 0.0 && p.beta < 1.0) {
            return bad("beta", format!("must lie in (0, 1), not {}", p.beta));
        }
        if !(p.tolerance > 0.0 && p.tolerance < 1.0) {
            return bad(
                "tolerance",
                format!("must lie in (0, 1), not {}", p.tolerance),
            );
        }
        if p.preconditioner_blocks
            .is_some_and(|n| !(1..=1 << 16).contains(&n))
        {
            return bad(
                "preconditioner_blocks",
                format!("must lie in [1, 65536], not {:?}", p.preconditioner_blocks),
            );
        }
        if p.volume_tolerance.is_some_and(|v| !(v > 0.0 && v < 1.0)) {
            return bad(
                "volume_tolerance",
                format!("must lie in (0, 1), not {:?}", p.volume_tolerance),
            );
        }
        if p.max_iterations == 0 || p.corrections == 0 {
            return bad(
                "max_iterations",
                "max_iterations and corrections must be at least 1".into(),
            );
        }
        if !(p.collision_distance >= 0.0 && p.collision_distance < 1.0) {
            return bad(
                "collision_distance",
                format!("must lie in [0, 1), not {}", p.collision_distance),
            );
        }
        if !(0.0..=2.0).contains(&p.neighbour_skin) {
            return bad(
                "neighbour_skin",
                format!("must lie in [0, 2] (r0), not {}", p.neighbour_skin),
            );
        }
        if let Some(s) = p.shifting {
            if !(s.coefficient > 0.0 && s.coefficient <= 1.0) {
                return bad(
                    "shifting.coefficient",
                    format!("must lie in (0, 1], not {}", s.coefficient),
                );
            }
            if s.radius.is_some_and(|r| !(1.0..=4.0).contains(&r)) {
                return bad(
                    "shifting.radius",
                    format!("must lie in [1, 4] (r0), not {:?}", s.radius),
                );
            }
        }
        if let Some(c) = p.creep_displacement {
            if !(c > 0.0 && c <= 0.2) {
                return bad(
                    "creep_displacement",
                    format!("must lie in (0, 0.2] (r0), not {c}"),
                );
            }
            if p.gravity_scale != 1.0 {
                return bad(
                    "creep_displacement",
                    "sets κ from Δt: give it or gravity_scale, not both".into(),
                );
            }
        }
        if !(0.0..=1.0).contains(&p.restitution) {
            return bad(
                "restitution",
                format!("must lie in [0, 1], not {}", p.restitution),
            );
        }
        if !(p.relaxation >= 0.0 && p.relaxation <= 1.0) {
            return bad(
                "relaxation",
                format!("must lie in [0, 1], not {}", p.relaxation),
            );
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(v: serde_json::Value) -> Result<FlowParams, ParamError> {
        serde_json::from_value::<FlowParams>(v).unwrap().validate()
    }

    /// κ keeps κ |g| Δt² at the step asked for (0.049 r0 at r0 = 2 mm: the Sn 2-D
    /// section's κ 0.025 at Δt 0.02 s), is at most 1, and is `gravity_scale` without it.
    #[test]
    fn a_creep_displacement_sets_kappa_from_the_step() {
        let p = params(serde_json::json!({"creep": true, "creep_displacement": 0.049})).unwrap();
        let (gravity, g, r0) = ([0.0, -9.81], 9.81, 0.002);
        for dt in [0.01, 0.02, 0.04] {
            let k = p.creep_gravity_scale(dt, &gravity, r0);
            assert!((k * g * dt * dt / r0 - 0.049).abs() < 1e-15, "{dt}: {k}");
        }
        assert!((p.creep_gravity_scale(0.02, &gravity, r0) - 0.02497).abs() < 1e-5);
        assert_eq!(p.creep_gravity_scale(1e-4, &gravity, r0), 1.0);
        let q = params(serde_json::json!({"creep": true, "gravity_scale": 0.025})).unwrap();
        assert_eq!(q.creep_gravity_scale(0.04, &gravity, r0), 0.025);
        // the share of gravity a step applies: κ once creep flow has begun, 1 before
        let a = params(serde_json::json!({"creep_after": 2.0, "gravity_scale": 0.1})).unwrap();
        assert_eq!(a.gravity_share(1.9, 0.01, &gravity, r0), 1.0);
        assert_eq!(a.gravity_share(2.0, 0.01, &gravity, r0), 0.1);
        assert_eq!(
            p.gravity_share(0.0, 0.04, &gravity, r0),
            p.creep_gravity_scale(0.04, &gravity, r0)
        );
        // out of range, or with gravity_scale as well
        let e = params(serde_json::json!({"creep_displacement": 0.5})).unwrap_err();
        assert_eq!(e.0, "creep_displacement");
        let e = params(serde_json::json!({"creep_displacement": 0.01, "gravity_scale": 0.5}))
            .unwrap_err();
        assert!(e.1.contains("not both"), "{}", e.1);
    }
}
