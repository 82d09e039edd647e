//! The separation of a particle pair, r_ij = r_j − r_i, with |r_ij|². Every operator
//! forms it the same way, so that a pair seen from either side gives the same |r_ij|²
//! to the bit (what the conservative pairwise fluxes rely on).

/// (r_ij, |r_ij|²) from flat positions with `d` components per row.
#[inline]
pub fn separation(pos: &[f64], d: usize, i: usize, j: usize) -> ([f64; 3], f64) {
    let mut rij = [0.0; 3];
    let mut r2 = 0.0;
    for a in 0..d {
        rij[a] = pos[j * d + a] - pos[i * d + a];
        r2 += rij[a] * rij[a];
    }
    (rij, r2)
}
