//! Particle shifting of the liquid (`flow_step.shifting`), after the corrector and
//! before the collision guard: each liquid particle moves a fraction A of the way
//! back from where its neighbourhood says it stands off a regular arrangement,
//!
//! ```text
//! a_i = Σ_j w_s(r_ij) r_ij/|r_ij| / n0_s,    δr_i = −A r0_i a_i / G,
//! ```
//!
//! w_s the case's weight at the shifting's own radius c_s r0 (mixed sizes as eq. 14),
//! n0_s its lattice number density and G the gain of a_i for a particle moved off its
//! lattice site (`kernel::displacement_gain`: a_i ≈ G ε/r0), so that A is the
//! fraction of a lone displacement a step removes. This is Fickian shifting (Lind,
//! Xu, Stansby & Rogers, J. Comput. Phys. 231 (2012) 1499: δr = −D ∇C) with the
//! number density as the concentration.
//!
//! The radius is the shifting's own because the sign of its shear stiffness depends
//! on it. Koshizuka's p̂ pressure gradient acts as a sum of central repulsions, and on
//! the square lattice every such sum meets a zig-zag shear (rows moving left and
//! right in turn) with a negative stiffness: the still melt's lattice slowly shears
//! from the free surface's corners. The shifting's vector with the mps weight has a
//! positive one just past the radius where a shell of neighbours enters: c_s in
//! 2.25–2.45 in 2-D and 2.45–2.70 in 3-D, for the shear of one row against its
//! neighbours (the values by radius are in docs/notes.md, 2026-12-23). At the default
//! c_s (2.3, 2.5) the shifting resists that shear, which the pressure gradient
//! drives, as well as evening out crowding. It does not reach the particles where the
//! free surface meets a wall, whose stencils both cut.
//!
//! At the free surface a_i points into the liquid because the liquid ends there, not
//! because the particles are crowded: a surface particle (p = 0) does not shift, and
//! a particle with surface neighbours shifts only across the surface's normal n_i,
//! δr_i − (δr_i·n_i) n_i, n_i the direction of Σ_{j on the surface} w_s r_ij/|r_ij|
//! (as Lind et al. restrict it near the surface). Fixed particles count as neighbours
//! and do not move, so the liquid neither presses into a wall nor leaves it.
//!
//! Mass and enthalpy move with the particle, so mass and energy stay exact; the
//! velocity is left as it is (a shift is a small fraction of a spacing a step and, in
//! creep flow, the velocity is rebuilt every step).

use rayon::prelude::*;

use mpscast_pipeline::ParticleTable;

use crate::kernel::{displacement_gain, Weight};
use crate::neighbour::NeighbourList;
use crate::operators::{separation, MixedKernel};

/// The largest shift of one step, in the particle's r0: a pair much closer than the
/// lattice's (before the collision guard parts it) would otherwise throw a particle
/// by its 1/r weight.
pub const MAX_SHIFT_R0: f64 = 0.1;

/// The shifting's kernel and its lattice constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftKernel {
    pub kernel: MixedKernel,
    pub n0: f64,
    /// G: a_i ≈ G ε/r0 for a particle moved ε off its lattice site.
    pub gain: f64,
}

impl ShiftKernel {
    pub fn new(kind: mpscast_pipeline::config::WeightKind, ratio: f64, d: usize) -> Self {
        let kernel = MixedKernel::new(kind, ratio, d);
        let w = Weight::new(kind, ratio, d);
        ShiftKernel {
            kernel,
            n0: kernel.lattice(1.0).n0,
            gain: displacement_gain(&w, 1.0),
        }
    }
}

/// Moves the liquid rows of `pos` by their shifts with coefficient `a`, computed from
/// `pos` over the pairs of `nl` (which must hold every pair within the shifting's
/// radius); `surface` flags the rows held at p = 0.
#[allow(clippy::too_many_arguments)]
pub fn shift(
    t: &ParticleTable,
    liquid: &[bool],
    surface: &[bool],
    nl: &NeighbourList,
    k: &ShiftKernel,
    vol: &[f64],
    a: f64,
    pos: &mut [f64],
) {
    let d = t.dim;
    let at: &[f64] = pos;
    let deltas: Vec<[f64; 3]> = (0..t.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            if !liquid[i] || surface[i] {
                return [0.0; 3];
            }
            let (mut v, mut s) = ([0.0; 3], [0.0; 3]);
            for &j in nl.of(i) {
                let j = j as usize;
                let (rij, r2) = separation(at, d, i, j);
                let r = r2.sqrt();
                let w = k.kernel.weight(r, t.r0[i], t.r0[j], vol[i], vol[j]);
                if w > 0.0 {
                    for c in 0..d {
                        v[c] += w * rij[c] / r;
                        if liquid[j] && surface[j] {
                            s[c] += w * rij[c] / r;
                        }
                    }
                }
            }
            let scale = -a * t.r0[i] / (k.gain * k.n0);
            let mut dr = [0.0; 3];
            for c in 0..d {
                dr[c] = scale * v[c];
            }
            let sn = s.iter().map(|x| x * x).sum::<f64>().sqrt();
            if sn > 0.0 {
                let along = (0..d).map(|c| dr[c] * s[c] / sn).sum::<f64>();
                for c in 0..d {
                    dr[c] -= along * s[c] / sn;
                }
            }
            let len = dr.iter().map(|x| x * x).sum::<f64>().sqrt();
            let cap = MAX_SHIFT_R0 * t.r0[i];
            if len > cap {
                for x in dr.iter_mut() {
                    *x *= cap / len;
                }
            }
            dr
        })
        .collect();
    for (i, dr) in deltas.iter().enumerate().filter(|(i, _)| liquid[*i]) {
        for c in 0..d {
            pos[i * d + c] += dr[c];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::ppe::tests::block;
    use crate::neighbour::CellList;
    use mpscast_pipeline::config::WeightKind;

    fn lists(t: &ParticleTable, radius: f64) -> NeighbourList {
        let grid = CellList::build(&t.position, t.dim, radius, None);
        grid.neighbours(&t.position, radius, None)
    }

    /// Reference: a particle moved ε = 0.02 r0 off its site in the middle of a block
    /// on the lattice moves back by A ε (A = 0.5) to 2 % of ε (the gain is the
    /// small-ε slope); the block's other particles, which see it, move less than
    /// 0.6 as far. 2-D and 3-D, at the default radius 2.3.
    #[test]
    fn a_particle_off_its_site_moves_back_by_the_fraction() {
        let (r0, a) = (0.01, 0.5);
        for d in [2usize, 3] {
            let m = 9;
            let mut t = block(d, m, r0, 1.0, 0.0, 1000.0);
            let centre = (0..d).map(|c| (m / 2) * m.pow(c as u32)).sum::<usize>();
            let eps = [0.02 * r0 * 0.6, 0.02 * r0 * 0.8, 0.0];
            for (x, e) in t.position[centre * d..(centre + 1) * d].iter_mut().zip(eps) {
                *x += e;
            }
            let k = ShiftKernel::new(WeightKind::Mps, 2.3, d);
            let n = t.len();
            let nl = lists(&t, 2.3 * r0);
            let before = t.position.clone();
            let mut pos = t.position.clone();
            let (liquid, vol) = (vec![true; n], t.volumes());
            shift(&t, &liquid, &vec![false; n], &nl, &k, &vol, a, &mut pos);
            let moved = |i: usize| -> Vec<f64> {
                (0..d).map(|c| pos[i * d + c] - before[i * d + c]).collect()
            };
            let back = moved(centre);
            for c in 0..d {
                assert!(
                    (back[c] + a * eps[c]).abs() <= 0.02 * 0.02 * r0,
                    "d = {d}: moved {back:?} for {eps:?}"
                );
            }
            // the others that see it move too (the shifting is a diffusion of the
            // arrangement), each less far than it
            let back_len = back.iter().map(|x| x * x).sum::<f64>().sqrt();
            for i in (0..n).filter(|&i| i != centre) {
                let near_edge = (0..d).any(|c| {
                    let j = (i / m.pow(c as u32)) % m;
                    j < 3 || j + 3 >= m
                });
                if near_edge {
                    // the block's own edge shifts it: not this test's concern
                    continue;
                }
                let len = moved(i).iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!(
                    len < 0.6 * back_len,
                    "d = {d}: {i} moved {len} against {back_len}"
                );
            }
        }
    }
}
