//! The pair terms of design eq. (8), the conduction between particles i and j:
//!
//! ```text
//! Q_ij = (2d/n0) k_ij (T_j − T_i) S_ij / |r_ij|²,
//! k_ij = 1 / ( 1/(2k_i) + 1/(2k_j) + R_ij/|r_ij · n_ij| ),
//! ```
//!
//! the heat flow into i (W, W/m in 2-D), with S_ij = r0_i^d w_ij the symmetric pair
//! volume of eq. (14) and R_ij the interface resistance of the material pair. Every
//! factor is symmetric in (i, j) to the bit and T_j − T_i changes sign exactly, so
//! Q_ij = −Q_ji and Σ m h is conserved to round-off.
//!
//! The interface term divides R by the pair's offset across the interface, r_ij · n_ij
//! with n_ij the interface's unit normal at the pair ([`interface_offset`]), not by the
//! pair's length: a pair carries heat as if the temperature changed along r_ij · n
//! only, so across a face with a jump R q in it, T_j − T_i = q (|r·n|/k + R), and the
//! pair sum passes exactly the series flux when each pair's resistance is R/|r·n|.
//! Divided by |r_ij| instead, every oblique pair would see too little of R.

use rayon::prelude::*;

use mpscast_pipeline::config::KernelConfig;
use mpscast_pipeline::material::Materials;
use mpscast_pipeline::ParticleTable;

use super::conduction::MIN_LEN;
use crate::operators::MixedKernel;

/// k_ij of eq. (8): the series conductance of half a pair's distance in each material
/// and the interface resistance `r_ij` (m²K/W) between them, for a pair whose offset
/// across the interface is `offset` (|r_ij · n_ij|).
#[inline]
pub fn pair_conductance(k_i: f64, k_j: f64, r_ij: f64, offset: f64) -> f64 {
    series(0.5 / k_i, 0.5 / k_j, r_ij / offset)
}

/// |r_ij · n_ij| of eq. (8)'s interface term: the offset across the interface of a pair
/// at separation `r` (j − i, `len` = |r|), with `n_i`, `n_j` each end's
/// [`interface_direction`]. Those point from each particle to the other material, so
/// across a face they are opposed and n_i − n_j is the face's normal seen from i (the
/// same bits, negated, from j: the offset is symmetric to the bit). Without a
/// direction (no resisting neighbour at either end, or two that cancel) the pair's
/// length stands for it.
#[inline]
pub fn interface_offset(r: &[f64], len: f64, n_i: &[f64], n_j: &[f64]) -> f64 {
    let (mut dot, mut nn) = (0.0, 0.0);
    for a in 0..r.len() {
        let n = n_i[a] - n_j[a];
        dot += r[a] * n;
        nn += n * n;
    }
    if nn > 0.0 {
        dot.abs() / nn.sqrt()
    } else {
        len
    }
}

/// Adds pair (i, j)'s share to i's interface direction `n_i`: the pair's eq. (8)
/// geometry `g` times its separation `r` (j − i), for a j across a resisting interface
/// from i. Summed over i's resisting neighbours this is the gradient of the other
/// material's colour function at i, which points into the other material along the
/// interface's normal (the lateral terms cancel on a flat face); its length does not
/// matter.
#[inline]
pub fn interface_direction(n_i: &mut [f64], g: f64, r: &[f64]) {
    for (n, x) in n_i.iter_mut().zip(r) {
        *n += g * x;
    }
}

/// [`pair_conductance`] from each side's half resistance 0.5/k (computed once per
/// particle, not once per pair) and R_ij/r. Symmetric in (i, j) bit for bit, as a sum
/// of two terms is.
#[inline]
pub fn series(half_i: f64, half_j: f64, resist: f64) -> f64 {
    1.0 / (half_i + half_j + resist)
}

/// 0.5/k_i of every particle at the solid fractions `fs` into `out`: each side's half
/// of the [`series`] resistance, computed once per particle rather than once per pair.
pub fn half_resistances(t: &ParticleTable, materials: &Materials, fs: &[f64], out: &mut [f64]) {
    out.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, x)| *x = 0.5 / materials.get(t.material[i]).conductivity(fs[i]));
}

/// (2d/n0) S_ij / r² of a pair at distance `r` (`r2` = r²), with `c` = 2d/n0 of the
/// lattice: eq. (8)'s geometric factor, which does not change while the pair stands.
#[inline]
pub fn pair_geometry(
    kernel: &MixedKernel,
    c: f64,
    r: f64,
    r2: f64,
    (r0i, r0j): (f64, f64),
    (vi, vj): (f64, f64),
) -> f64 {
    c * kernel.pair_volume(r, r0i, r0j, vi, vj) / r2
}

/// Q_ij from the pair's geometry, its conductance and T_j − T_i.
#[inline]
pub fn heat_flow(geometry: f64, k_ij: f64, dt_ji: f64) -> f64 {
    geometry * k_ij * dt_ji
}

/// The kernel of the conduction: the Laplacian radius (`kernel.re_laplacian`).
pub fn conduction_kernel(k: &KernelConfig, dim: usize) -> MixedKernel {
    MixedKernel::new(k.weight, k.re_laplacian, dim)
}
