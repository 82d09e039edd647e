//! The MPS gradient of design §2, written with φ_j − φ_ref:
//!
//! ```text
//! ∇φ_i = d/n0 Σ_j (φ_j − φ_ref) r_ij / |r_ij|² w_ij
//! ```
//!
//! φ_ref = φ_i for a plain gradient (temperature), or p̂_i, the minimum over i and its
//! neighbours, for the pressure gradient that keeps the pressure force repulsive.
//!
//! With `corrected`, [`gradient`] multiplies the gradient by the inverse of the
//! stencil's moment matrix (Khayyer & Gotoh 2011, the flow step's `corrected_gradient`
//! option). The plain
//! operator assumes a full neighbourhood: at a free surface, where the neighbours
//! above are missing, it gives half the hydrostatic gradient, so the surface layer
//! falls onto the one below every step and the noise grows from there.

use super::pair::separation;

/// ∇φ_i over `neighbours`, with `weight(j, r)` the pair weight w_ij and `n0` the
/// lattice number density of that weight. With `corrected`, multiplied by the inverse
/// of the moment matrix C_i = d/n0 Σ_j r_ij ⊗ r_ij / |r_ij|² w_ij (the identity on a
/// full lattice), summed in the same pass: exact for a linear field on a stencil cut
/// by a free surface; a stencil too thin to invert (|det C| < `MIN_MOMENT_DET`) keeps the plain
/// gradient.
#[allow(clippy::too_many_arguments)]
pub fn gradient(
    pos: &[f64],
    d: usize,
    i: usize,
    neighbours: impl IntoIterator<Item = usize>,
    weight: impl Fn(usize, f64) -> f64,
    phi: impl Fn(usize) -> f64,
    phi_ref: f64,
    n0: f64,
    corrected: bool,
) -> [f64; 3] {
    let pairs = neighbours
        .into_iter()
        .map(|j| (j, weight(j, separation(pos, d, i, j).1.sqrt())));
    gradient_weighted(pos, d, i, pairs, phi, phi_ref, n0, corrected)
}

/// [`gradient`] with each neighbour's weight w_ij given (the flow step keeps them
/// from its number-density pass instead of evaluating the kernel again).
#[allow(clippy::too_many_arguments)]
pub fn gradient_weighted(
    pos: &[f64],
    d: usize,
    i: usize,
    pairs: impl IntoIterator<Item = (usize, f64)>,
    phi: impl Fn(usize) -> f64,
    phi_ref: f64,
    n0: f64,
    corrected: bool,
) -> [f64; 3] {
    let mut g = [0.0; 3];
    let mut c = [[0.0; 3]; 3];
    for (j, w) in pairs {
        if w > 0.0 {
            let (rij, r2) = separation(pos, d, i, j);
            let f = (phi(j) - phi_ref) / r2 * w;
            for a in 0..d {
                g[a] += f * rij[a];
            }
            if corrected {
                for a in 0..d {
                    for b in 0..d {
                        c[a][b] += rij[a] * rij[b] / r2 * w;
                    }
                }
            }
        }
    }
    let s = d as f64 / n0;
    let g = [s * g[0], s * g[1], s * g[2]];
    if !corrected {
        return g;
    }
    for row in c.iter_mut() {
        for x in row.iter_mut() {
            *x *= s;
        }
    }
    solve_moment(d, &c, g)
}

/// The least |det C| that the corrected gradient inverts. C is the identity on a full
/// lattice (det 1) and about ½ I on a flat free surface, where half the neighbours
/// are missing (det ¼ in 2-D, ⅛ in 3-D); a stencil whose neighbours lie nearly on one
/// line (a particle on an edge or a corner of the liquid, or nearly alone) has
/// det C → 0, and its inverse would multiply the gradient by up to 1/det in the
/// direction it has no neighbours to measure. Below a tenth of the full lattice's
/// value, under what a surface particle has, the plain gradient is kept.
const MIN_MOMENT_DET: f64 = 0.1;

/// C⁻¹ g, or g itself where |det C| < [`MIN_MOMENT_DET`].
fn solve_moment(d: usize, c: &[[f64; 3]; 3], g: [f64; 3]) -> [f64; 3] {
    if d == 2 {
        let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        if det.abs() < MIN_MOMENT_DET {
            return g;
        }
        [
            (c[1][1] * g[0] - c[0][1] * g[1]) / det,
            (-c[1][0] * g[0] + c[0][0] * g[1]) / det,
            0.0,
        ]
    } else {
        let det = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
            - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
            + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
        if det.abs() < MIN_MOMENT_DET {
            return g;
        }
        // (C⁻¹)_ab = cofactor_ba / det, the cofactor in its cyclic form
        let inv = |a: usize, b: usize| {
            let (r1, r2) = ((b + 1) % 3, (b + 2) % 3);
            let (c1, c2) = ((a + 1) % 3, (a + 2) % 3);
            (c[r1][c1] * c[r2][c2] - c[r1][c2] * c[r2][c1]) / det
        };
        let mut out = [0.0; 3];
        for a in 0..3 {
            for b in 0..3 {
                out[a] += inv(a, b) * g[b];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{lattice_constants, Weight, WeightFn};
    use mpscast_pipeline::config::WeightKind;

    /// Lattice points with x, y (and z) in -4..=4 and y ≤ 0 (a free surface at y = 0).
    fn half_lattice(d: usize, r0: f64) -> (Vec<f64>, usize) {
        let mut pos = vec![];
        let mut centre = 0;
        let zs: Vec<i32> = if d == 3 { (-4..=4).collect() } else { vec![0] };
        for z in zs {
            for y in -4..=0 {
                for x in -4..=4 {
                    if x == 0 && y == 0 && z == 0 {
                        centre = pos.len() / d;
                    }
                    pos.push(x as f64 * r0);
                    pos.push(y as f64 * r0);
                    if d == 3 {
                        pos.push(z as f64 * r0);
                    }
                }
            }
        }
        (pos, centre)
    }

    /// At a surface particle the plain operator gives about half of a linear field's
    /// gradient; the corrected one gives it exactly, in 2-D and 3-D.
    #[test]
    fn corrected_gradient_is_exact_on_a_cut_stencil() {
        let r0 = 0.1;
        for d in [2, 3] {
            let w = Weight::new(WeightKind::Mps, 2.1 * r0, d);
            let n0 = lattice_constants(&w, r0).n0;
            let (pos, centre) = half_lattice(d, r0);
            let n = pos.len() / d;
            let slope = [3.0, -2.0, 0.5];
            let phi = |j: usize| (0..d).map(|a| slope[a] * pos[j * d + a]).sum::<f64>();
            let near = || (0..n).filter(|&j| j != centre);
            let grad = |corrected| {
                gradient(
                    &pos,
                    d,
                    centre,
                    near(),
                    |_, r| w.w(r),
                    phi,
                    phi(centre),
                    n0,
                    corrected,
                )
            };
            let plain = grad(false);
            assert!(
                (plain[1] - slope[1] / 2.0).abs() < 0.1 * slope[1].abs(),
                "plain {plain:?}"
            );
            let g = grad(true);
            for a in 0..d {
                assert!((g[a] - slope[a]).abs() < 1e-12, "d = {d}: {g:?}");
            }
        }
    }

    /// On a full lattice the operator is exact for a linear field.
    #[test]
    fn exact_for_a_linear_field_on_the_lattice() {
        let r0 = 0.1;
        let w = Weight::new(WeightKind::Mps, 2.1 * r0, 2);
        let n0 = lattice_constants(&w, r0).n0;
        let mut pos = vec![];
        for y in -4..=4 {
            for x in -4..=4 {
                pos.push(x as f64 * r0);
                pos.push(y as f64 * r0);
            }
        }
        let n = pos.len() / 2;
        let centre = n / 2;
        let phi = |j: usize| 3.0 * pos[2 * j] - 2.0 * pos[2 * j + 1];
        let g = gradient(
            &pos,
            2,
            centre,
            (0..n).filter(|&j| j != centre),
            |_, r| w.w(r),
            phi,
            phi(centre),
            n0,
            false,
        );
        assert!(
            (g[0] - 3.0).abs() < 1e-12 && (g[1] + 2.0).abs() < 1e-12,
            "{g:?}"
        );
    }
}
