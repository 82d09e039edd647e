//! Voxel grids and the metaball field (design §7): a smoothed particle indicator
//! φ(x) = Σ_j V_j W(|x − x_j|, s) with V_j = r0_j^d and W the Wendland C2 kernel of
//! smoothing length s = [`SMOOTHING`] r0 (support 2s), normalised so that ∫W = 1; its
//! lattice sums are within 2 % of 1 wherever they are taken (at s = r0 they are 4 % off). Inside a body of particles at their own
//! spacing φ ≈ 1 (the local volume fraction of the particles' material); across a
//! flat surface it falls through ½ at r0_j/2 beyond the last centres, so the iso-
//! surface φ = ½ encloses each particle's own volume.

pub mod label;

use mpscast_pipeline::table::particle_volume;

/// s / r0 of the metaball kernel.
pub const SMOOTHING: f64 = 1.2;

/// A regular grid of voxels (cells), `n[2] = 1` in 2-D.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub dim: usize,
    /// Lower corner, m.
    pub origin: [f64; 3],
    /// Voxel side, m.
    pub h: f64,
    pub n: [usize; 3],
}

impl Grid {
    /// A grid covering `[lo, hi]` with voxels of side `h`.
    pub fn covering(dim: usize, lo: &[f64], hi: &[f64], h: f64) -> Self {
        let mut origin = [0.0; 3];
        let mut n = [1usize; 3];
        for a in 0..dim {
            origin[a] = lo[a];
            n[a] = (((hi[a] - lo[a]) / h).ceil() as usize).max(1);
        }
        Grid { dim, origin, h, n }
    }

    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn index(&self, k: [usize; 3]) -> usize {
        (k[2] * self.n[1] + k[1]) * self.n[0] + k[0]
    }

    pub fn ijk(&self, c: usize) -> [usize; 3] {
        [
            c % self.n[0],
            (c / self.n[0]) % self.n[1],
            c / (self.n[0] * self.n[1]),
        ]
    }

    /// The voxel index ranges `lo[a]..hi[a]` of the box x ± reach, clipped to the grid
    /// (the unused third axis is 0..1 in 2-D); None if the box misses the grid.
    pub fn span(&self, x: &[f64], reach: f64) -> Option<([usize; 3], [usize; 3])> {
        let mut lo = [0usize; 3];
        let mut hi = [1usize; 3];
        for a in 0..self.dim {
            let l = ((x[a] - reach - self.origin[a]) / self.h).floor();
            let u = ((x[a] + reach - self.origin[a]) / self.h).ceil();
            if u < 0.0 || l >= self.n[a] as f64 {
                return None;
            }
            lo[a] = l.max(0.0) as usize;
            hi[a] = (u.max(0.0) as usize).min(self.n[a]);
        }
        Some((lo, hi))
    }

    /// Centre of voxel c (the unused third coordinate is 0 in 2-D).
    pub fn centre(&self, c: usize) -> [f64; 3] {
        let k = self.ijk(c);
        let mut x = [0.0; 3];
        for a in 0..self.dim {
            x[a] = self.origin[a] + (k[a] as f64 + 0.5) * self.h;
        }
        x
    }

    /// Volume of one voxel (area in 2-D).
    pub fn voxel_volume(&self) -> f64 {
        self.h.powi(self.dim as i32)
    }
}

/// The Wendland C2 kernel with smoothing length `s` (support 2s), ∫W = 1.
pub fn wendland(r: f64, s: f64, dim: usize) -> f64 {
    let q = r / s;
    if q >= 2.0 {
        return 0.0;
    }
    let sigma = if dim == 2 {
        7.0 / (4.0 * std::f64::consts::PI * s * s)
    } else {
        21.0 / (16.0 * std::f64::consts::PI * s * s * s)
    };
    let a = 1.0 - 0.5 * q;
    sigma * a * a * a * a * (2.0 * q + 1.0)
}

/// φ at every voxel centre of `grid` from the particles `(position, r0_j)`, with the
/// smoothing length `s` ([`SMOOTHING`] × the case's r0). Summed particle by particle in the given
/// order, so the result does not depend on threads.
pub fn metaball<'a>(
    grid: &Grid,
    particles: impl Iterator<Item = (&'a [f64], f64)>,
    s: f64,
) -> Vec<f64> {
    let d = grid.dim;
    let mut phi = vec![0.0; grid.len()];
    let reach = 2.0 * s;
    for (x, r0j) in particles {
        let v = particle_volume(r0j, d);
        let Some((lo, hi)) = grid.span(x, reach) else {
            continue;
        };
        for kz in lo[2]..hi[2] {
            for ky in lo[1]..hi[1] {
                for kx in lo[0]..hi[0] {
                    let c = grid.index([kx, ky, kz]);
                    let p = grid.centre(c);
                    let r2: f64 = (0..d).map(|a| (p[a] - x[a]).powi(2)).sum();
                    if r2 < reach * reach {
                        phi[c] += v * wendland(r2.sqrt(), s, d);
                    }
                }
            }
        }
    }
    phi
}

/// φ at one point (for pictures), over the candidates `near`.
pub fn metaball_at<'a>(
    p: &[f64],
    near: impl Iterator<Item = (&'a [f64], f64)>,
    s: f64,
    dim: usize,
) -> f64 {
    near.map(|(x, r0j)| {
        let r2: f64 = (0..dim).map(|a| (p[a] - x[a]).powi(2)).sum();
        particle_volume(r0j, dim) * wendland(r2.sqrt(), s, dim)
    })
    .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A half-space of particles on the lattice: φ ≈ 1 deep inside, ½ at r0/2 beyond
    /// the last centres (the volume each particle stands for).
    #[test]
    fn half_space_iso_surface_at_half_spacing() {
        for dim in [2usize, 3] {
            let r0 = 1.0;
            let mut pts = Vec::new();
            let m = 8i32;
            for i in -m..m {
                for j in -m..0 {
                    for k in if dim == 3 { -m..m } else { 0..1 } {
                        let mut x = vec![(i as f64 + 0.5) * r0, (j as f64 + 0.5) * r0];
                        if dim == 3 {
                            x.push((k as f64 + 0.5) * r0);
                        }
                        if dim == 3 {
                            x.swap(1, 2);
                        }
                        pts.push(x);
                    }
                }
            }
            let up = dim - 1;
            let at = |h: f64| {
                let mut p = vec![0.3; dim];
                p[up] = h;
                metaball_at(
                    &p,
                    pts.iter().map(|x| (x.as_slice(), r0)),
                    SMOOTHING * r0,
                    dim,
                )
            };
            assert!((at(-4.0) - 1.0).abs() < 0.02, "bulk φ = {}", at(-4.0));
            assert!((at(0.0) - 0.5).abs() < 0.02, "surface φ = {}", at(0.0));
        }
    }
}
