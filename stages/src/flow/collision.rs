//! Collision guard (design §3, step 6): a liquid particle closer than α r0 to another
//! particle that it approaches exchanges the approaching momentum, with restitution e.
//! Liquid–liquid pairs share it by mass (momentum is conserved pair by pair); a fixed
//! particle (solid, mold) is a wall of infinite mass. Each particle sums its own
//! changes over its neighbours (a Jacobi sweep), so the result does not depend on the
//! order of evaluation or the thread count.

use rayon::prelude::*;

use mpscast_pipeline::{Kind, ParticleTable};

use crate::neighbour::NeighbourList;
use crate::operators::separation;

/// Velocity changes of the liquid rows from `nl` (neighbours at `pos`), for distance
/// factor `alpha` (of the pair's mean r0) and restitution `e`. Returns how many of
/// the first `counted` rows (a rank's own) were changed.
pub fn guard(
    t: &ParticleTable,
    pos: &[f64],
    vel: &mut [f64],
    nl: &NeighbourList,
    alpha: f64,
    e: f64,
    dt: f64,
    new_pos: &mut [f64],
    counted: usize,
) -> usize {
    let d = t.dim;
    let deltas: Vec<Option<[f64; 3]>> = (0..t.len())
        .into_par_iter()
        .with_min_len(512)
        .map(|i| {
            if t.kind[i] != Kind::Liquid {
                return None;
            }
            let mut du = [0.0; 3];
            let mut hit = false;
            for &j in nl.of(i) {
                let j = j as usize;
                let fixed = t.kind[j].is_fixed();
                if !(fixed || t.kind[j] == Kind::Liquid) {
                    continue;
                }
                let rc = alpha * 0.5 * (t.r0[i] + t.r0[j]);
                let (rij, r2) = separation(pos, d, i, j);
                if r2 >= rc * rc || r2 == 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let mut vrel = 0.0;
                for a in 0..d {
                    let uj = if fixed { 0.0 } else { vel[j * d + a] };
                    vrel += (uj - vel[i * d + a]) * rij[a] / r;
                }
                if vrel >= 0.0 {
                    continue;
                }
                let share = if fixed {
                    1.0
                } else {
                    t.mass[j] / (t.mass[i] + t.mass[j])
                };
                for a in 0..d {
                    du[a] += (1.0 + e) * share * vrel * rij[a] / r;
                }
                hit = true;
            }
            hit.then_some(du)
        })
        .collect();
    let mut count = 0;
    for (i, du) in deltas.into_iter().enumerate() {
        if let Some(du) = du {
            count += (i < counted) as usize;
            for a in 0..d {
                vel[i * d + a] += du[a];
                new_pos[i * d + a] += dt * du[a];
            }
        }
    }
    count
}
