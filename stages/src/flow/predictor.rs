//! Step 1 of the flow step (design §3, eq. 9): the explicit viscosity and gravity,
//!
//! ```text
//! u* = u + Δt (ν ∇²u + g),   r* = r + Δt u*,
//! ```
//!
//! with the MPS Laplacian ∇²u_i = 2d/(λ n0) Σ_j (u_j − u_i) w_ij over the Laplacian
//! radius (fixed neighbours have u = 0: no slip). In creep flow (Hirata & Anzai 2011)
//! the inertia of the last step is dropped, u* = Δt (ν ∇²u + κ g), κ the gravity
//! adjustment coefficient.

use rayon::prelude::*;

use mpscast_pipeline::material::Materials;
use mpscast_pipeline::ParticleTable;

use super::surface::Kernels;
use crate::neighbour::RowPairs;

/// u* of every row (unchanged for the rows that are not liquid), from the pairs `nl`
/// of the liquid rows at the current positions (their lists, or the kept candidates
/// tested as the lists are); `g` is the gravity the step applies (κ g in creep flow).
#[allow(clippy::too_many_arguments)]
pub fn predict_velocity(
    t: &ParticleTable,
    liquid: &[bool],
    nl: &impl RowPairs,
    k: &Kernels,
    vol: &[f64],
    mats: &Materials,
    dt: f64,
    creep: bool,
    g: &[f64],
) -> Vec<f64> {
    let d = t.dim;
    let cvis = 2.0 * d as f64 / (k.lambda_lap * k.n0_lap);
    let mut ustar = t.velocity.clone();
    let pos = &t.position;
    ustar
        .par_chunks_mut(d)
        .with_min_len(256)
        .enumerate()
        .for_each(|(i, ui)| {
            if !liquid[i] {
                return;
            }
            let nu = mats.get(t.material[i]).kinematic_viscosity;
            let mut lapu = [0.0; 3];
            if nu > 0.0 {
                nl.for_each_pair(i, pos, &t.r0, |j, r2| {
                    let r = r2.sqrt();
                    let w = k.lap.weight(r, t.r0[i], t.r0[j], vol[i], vol[j]);
                    if w > 0.0 {
                        for a in 0..d {
                            let uj = if liquid[j] {
                                t.velocity[j * d + a]
                            } else {
                                0.0
                            };
                            lapu[a] += (uj - t.velocity[i * d + a]) * w;
                        }
                    }
                });
            }
            for a in 0..d {
                let base = if creep { 0.0 } else { ui[a] };
                ui[a] = base + dt * (nu * cvis * lapu[a] / k.lambda_scale(t.r0[i]) + g[a]);
            }
        });
    ustar
}

/// r* = r + Δt u* of the liquid rows.
pub fn predict_position(
    pos: &[f64],
    ustar: &[f64],
    liquid: &[bool],
    d: usize,
    dt: f64,
) -> Vec<f64> {
    let mut out = pos.to_vec();
    for (i, _) in liquid.iter().enumerate().filter(|(_, &l)| l) {
        for a in 0..d {
            out[i * d + a] += dt * ustar[i * d + a];
        }
    }
    out
}
