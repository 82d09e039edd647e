//! n0 = Σ_{j≠i} w(|r_ij|) and λ = Σ |r_ij|² w / Σ w on a perfect square (cubic)
//! lattice of spacing r0, the lattice the scene builder fills (design §2).

use super::weight::{Weight, WeightFn};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatticeConstants {
    pub n0: f64,
    pub lambda: f64,
    /// Neighbours within re on the lattice.
    pub neighbours: usize,
}

/// The spacing class of a particle: log2 of its spacing over the case's r0, rounded.
/// A region's lattice is r0 times a power of two, and shrinkage changes a size by a
/// few per cent, not by a factor of two, so the class is the region's.
#[inline]
pub fn spacing_class(r0_i: f64, r0: f64) -> i32 {
    (r0_i / r0).log2().round() as i32
}

/// Calls `f` with the offset r_ij of every site j ≠ i of the lattice of spacing `r0`
/// within `re` (and a spacing more) of the site i at the origin.
fn for_each_site(d: usize, re: f64, r0: f64, mut f: impl FnMut(&[f64])) {
    let m = (re / r0).ceil() as i64 + 1;
    let mut k = vec![-m; d];
    let mut x = vec![0.0; d];
    'outer: loop {
        if k.iter().any(|&c| c != 0) {
            for (xa, &ka) in x.iter_mut().zip(&k) {
                *xa = ka as f64 * r0;
            }
            f(&x);
        }
        for a in 0..d {
            k[a] += 1;
            if k[a] <= m {
                continue 'outer;
            }
            k[a] = -m;
        }
        break;
    }
}

pub fn lattice_constants(w: &Weight, r0: f64) -> LatticeConstants {
    let (mut n0, mut num, mut count) = (0.0, 0.0, 0usize);
    for_each_site(w.dim, w.re, r0, |x| {
        let r2: f64 = x.iter().map(|c| c * c).sum();
        let wij = w.w(r2.sqrt());
        if wij > 0.0 {
            n0 += wij;
            num += r2 * wij;
            count += 1;
        }
    });
    LatticeConstants {
        n0,
        lambda: if n0 > 0.0 { num / n0 } else { 0.0 },
        neighbours: count,
    }
}

/// The gain G of the neighbour-distribution vector a_i = Σ_j w_ij r_ij/|r_ij| / n0
/// for a particle moved by ε from its site of a perfect lattice (the others on
/// theirs): a_i ≈ G ε/r0 for small ε (it points to the nearer neighbours). Taken at
/// ε = 1e-4 r0 along the first axis; by the lattice's symmetry it is the same along
/// every axis.
pub fn displacement_gain(w: &Weight, r0: f64) -> f64 {
    let n0 = lattice_constants(w, r0).n0;
    let eps = 1e-4 * r0;
    let mut a = 0.0;
    for_each_site(w.dim, w.re, r0, |x| {
        // r_ij = r_j − r_i with r_i = ε e_1
        let rx = x[0] - eps;
        let r2: f64 = rx * rx + x[1..].iter().map(|c| c * c).sum::<f64>();
        let r = r2.sqrt();
        a += w.w(r) * rx / r;
    });
    (a / n0) / (eps / r0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mpscast_pipeline::config::WeightKind;

    #[test]
    fn nearest_neighbours_only_at_1_2() {
        let c = lattice_constants(&Weight::new(WeightKind::Mps, 1.2, 2), 1.0);
        assert_eq!(c.neighbours, 4);
        assert!((c.n0 - 4.0 * 0.2).abs() < 1e-15);
        assert!((c.lambda - 1.0).abs() < 1e-15);
        let c3 = lattice_constants(&Weight::new(WeightKind::Mps, 1.2, 3), 1.0);
        assert_eq!(c3.neighbours, 6);
    }

    /// With nearest neighbours only (1.2 r0, the mps weight, r0 = 1) a particle moved
    /// ε along x has its two x neighbours at 1 ∓ ε, adding [w(1 − ε) − w(1 + ε)]/n0
    /// = 2.4 ε/n0 towards +x, and its 2(d − 1) others at 1 with the direction's x
    /// part −ε, adding −2(d − 1) 0.2 ε/n0: G = (2.4 − 0.4)/0.8 = 2.5 in 2-D and
    /// (2.4 − 0.8)/1.2 = 4/3 in 3-D.
    #[test]
    fn displacement_gain_of_nearest_neighbours() {
        let g = displacement_gain(&Weight::new(WeightKind::Mps, 1.2, 2), 1.0);
        assert!((g - 2.5).abs() < 1e-6, "{g}");
        let g3 = displacement_gain(&Weight::new(WeightKind::Mps, 1.2, 3), 1.0);
        assert!((g3 - 4.0 / 3.0).abs() < 1e-6, "{g3}");
    }
}
