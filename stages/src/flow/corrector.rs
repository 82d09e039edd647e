//! Step 5 of the flow step (design §3, eq. 11): the pressure corrector
//!
//! ```text
//! u = u* − (Δt/ρ) ∇p,   r = r* + Δt (u − u*),
//! ```
//!
//! with the minimum-pressure gradient ∇p_i = d/n0 Σ_j (p_j − p̂_i) r_ij/|r_ij|² w_ij,
//! p̂_i the least pressure of i and its neighbours (it keeps the pressure force
//! repulsive), over the PND radius; with `corrected_gradient` multiplied by the
//! inverse of its moment matrix (Khayyer & Gotoh 2011), so that a particle at the
//! free surface or by the dummy layer feels the whole hydrostatic gradient.

use rayon::prelude::*;

use mpscast_pipeline::ParticleTable;

use crate::neighbour::NeighbourList;
use crate::operators::gradient_weighted;

/// Adds the correction to the velocity `vel` and position `pos` of the liquid rows,
/// from the pressure of the rows of the equation (`row_of`) and the PND pair volumes
/// `s_pnd` of the lists `nl`.
#[allow(clippy::too_many_arguments)]
pub fn correct(
    t: &ParticleTable,
    liquid: &[bool],
    row_of: impl Fn(usize) -> bool + Sync,
    nl: &NeighbourList,
    s_pnd: &[f64],
    vol: &[f64],
    pressure: &[f64],
    n0_pnd: f64,
    corrected: bool,
    dt: f64,
    pos: &mut [f64],
    vel: &mut [f64],
) {
    let d = t.dim;
    let at: &[f64] = pos;
    let du: Vec<[f64; 3]> = (0..t.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            if !liquid[i] {
                return [0.0; 3];
            }
            let (e0, vi) = (nl.start[i], vol[i]);
            let near = || {
                nl.of(i)
                    .iter()
                    .enumerate()
                    .map(move |(e, &j)| (j as usize, s_pnd[e0 + e] / vi))
                    .filter(|&(j, _)| row_of(j))
            };
            let mut pmin = pressure[i];
            for (j, w) in near() {
                if w > 0.0 {
                    pmin = pmin.min(pressure[j]);
                }
            }
            let grad =
                gradient_weighted(at, d, i, near(), |j| pressure[j], pmin, n0_pnd, corrected);
            let c = -dt / t.density[i];
            [c * grad[0], c * grad[1], c * grad[2]]
        })
        .collect();
    for i in 0..t.len() {
        if liquid[i] {
            for a in 0..d {
                vel[i * d + a] += du[i][a];
                pos[i * d + a] += dt * du[i][a];
            }
        }
    }
}
