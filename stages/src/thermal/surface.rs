//! The heat-transfer coefficient of a flat face between two materials on the scene's
//! lattice, from the pairwise conduction of eq. (8) (design §4). Per unit area of the
//! face,
//!
//! ```text
//! h = (1/r0^(d−1)) Σ_i Σ_j (2d/n0) k_ij S_ij / |r_ij|²,   k_ij = 1/(1/(2k_a) + 1/(2k_b) + R_ab/|Δz_ij|),
//! ```
//!
//! i running down one lattice column of material a, j over the half-space of b, Δz_ij
//! the pair's offset across the face, S_ij the pair volume of eq. (14) at equal sizes:
//! the stage's own pair geometry and conductance ([`super::pair`]), on the lattice.
//! Above a free surface, with held air standing for the convection and radiation,
//! this is the surface's coefficient: it scales with k_air/r0 where R is small, so a
//! case run at another r0 cools its top differently unless R (or the air's effective
//! conductivity) follows.

use super::pair::{pair_conductance, pair_geometry};
use crate::operators::MixedKernel;
use mpscast_pipeline::table::particle_volume;

/// h of a flat face, W/m²K (in 2-D per unit depth of the section, the same number),
/// between conductivities `ka` and `kb` with interface resistance `resistance`
/// (m²K/W), on the lattice of spacing `r0`.
pub fn flat_face_coefficient(
    kernel: &MixedKernel,
    r0: f64,
    ka: f64,
    kb: f64,
    resistance: f64,
) -> f64 {
    let d = kernel.dim;
    let c = 2.0 * d as f64 / kernel.lattice(r0).n0;
    let v = particle_volume(r0, d);
    let reach = kernel.search_radius(r0);
    let m = (reach / r0).ceil() as i64 + 1;
    let lateral: Vec<[i64; 2]> = if d == 3 {
        (-m..=m)
            .flat_map(|x| (-m..=m).map(move |y| [x, y]))
            .collect()
    } else {
        (-m..=m).map(|x| [x, 0]).collect()
    };
    let mut sum = 0.0;
    // i at depth (p + ½) r0 below the face, j at height (l + ½) r0 above it
    for p in 0..m {
        for l in 0..m {
            let dz = (p + l + 1) as f64 * r0;
            for q in &lateral {
                let r2 = ((q[0] * q[0] + q[1] * q[1]) as f64) * r0 * r0 + dz * dz;
                let r = r2.sqrt();
                let g = pair_geometry(kernel, c, r, r2, (r0, r0), (v, v));
                if g > 0.0 {
                    sum += g * pair_conductance(ka, kb, resistance, dz);
                }
            }
        }
    }
    sum / r0.powi(d as i32 - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mpscast_pipeline::config::WeightKind;

    /// At c_k = 1.2 only the face's nearest pair conducts, so h is the series
    /// conductance of two half spacings and the resistance: 1/(r0/(2k_a) + r0/(2k_b) + R)
    /// (the 5-/7-point difference across the face), in 2-D and 3-D.
    #[test]
    fn nearest_neighbour_face_is_the_series_conductance() {
        for d in [2usize, 3] {
            let kernel = MixedKernel::new(WeightKind::Mps, 1.2, d);
            let (r0, ka, kb, res) = (0.002, 30.0, 0.5, 0.01);
            let h = flat_face_coefficient(&kernel, r0, ka, kb, res);
            let want = 1.0 / (r0 / (2.0 * ka) + r0 / (2.0 * kb) + res);
            assert!(
                (h / want - 1.0).abs() < 1e-12,
                "d = {d}: {h} against {want}"
            );
        }
    }
}
