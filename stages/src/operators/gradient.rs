//! The MPS gradient of DESIGN §2, written with φ_j − φ_ref:
//!
//! ```text
//! ∇φ_i = d/n0 Σ_j (φ_j − φ_ref) r_ij / |r_ij|² w_ij
//! ```
//!
//! φ_ref = φ_i for a plain gradient (temperature), or p̂_i, the minimum over i and its
//! neighbours, for the pressure gradient that keeps the pressure force repulsive.

use super::pair::separation;

/// ∇φ_i over `neighbours`, with `weight(j, r)` the pair weight w_ij and `n0` the
/// lattice number density of that weight.
pub fn gradient(
    pos: &[f64],
    d: usize,
    i: usize,
    neighbours: impl IntoIterator<Item = usize>,
    weight: impl Fn(usize, f64) -> f64,
    phi: impl Fn(usize) -> f64,
    phi_ref: f64,
    n0: f64,
) -> [f64; 3] {
    let mut g = [0.0; 3];
    for j in neighbours {
        let (rij, r2) = separation(pos, d, i, j);
        let w = weight(j, r2.sqrt());
        if w > 0.0 {
            let f = (phi(j) - phi_ref) / r2 * w;
            for a in 0..d {
                g[a] += f * rij[a];
            }
        }
    }
    let c = d as f64 / n0;
    [c * g[0], c * g[1], c * g[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{lattice_constants, Weight, WeightFn};
    use mpscast_pipeline::config::WeightKind;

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
        );
        assert!(
            (g[0] - 3.0).abs() < 1e-12 && (g[1] + 2.0).abs() < 1e-12,
            "{g:?}"
        );
    }
}
