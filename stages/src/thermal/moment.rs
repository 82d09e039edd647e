//! The moment correction of the pair conductances where the particle spacing changes
//! (regions of several spacings, `regions[*].r0`).
//!
//! On a lattice of one spacing the geometric factors g_ij = (2d/n0) S_ij/r² of eq. (8)
//! have the moments of a Laplacian:
//!
//! ```text
//! Σ_j g_ij (x_j − x_i) = 0,      Σ_j g_ij (x_j − x_i)(x_j − x_i)ᵀ = 2 V_i I,
//! ```
//!
//! so a linear temperature field carries heat through a particle without heating it,
//! and a quadratic one heats it at k ∇²T. Across a jump in the spacing the mixed
//! weight of eq. (14) is the mean of two kernels of different radii, and neither
//! holds: the first coarse column takes heat that is not in the field (the
//! measurements are in docs/notes.md). The correction is the least change of
//! the pair factors, Σ δ_ij² r_ij²/g_ij (a relative change, weighted so that the
//! long pairs, whose second moments are largest, do not take it all), that restores
//! both moments on the rows of the jump's zone Z; its Lagrange conditions give
//!
//! ```text
//! g'_ij = g_ij (1 + (h²/r_ij²) (φ(r_ij)·ν_i + φ(r_ji)·ν_j)),
//! φ(r) = (r/h, r_a r_b/h² for a ≤ b),
//! ```
//!
//! with one multiplier vector ν_i per row of Z (zero elsewhere), from a symmetric
//! positive definite system solved by the project's PCG, scaled by the Cholesky
//! factors of its diagonal blocks (block Jacobi; IC(0) breaks down on these blocks,
//! which are not an M-matrix). A pair's block of that system is an outer product of
//! two vectors, so the product is taken from them ([`PairBlocks`]) without forming
//! the matrix. g' is symmetric in
//! (i, j) to the bit, so Q_ij = −Q_ji still holds. It is the optimisation-based
//! construction of conservative, consistent meshless fluxes of Trask, Perego &
//! Bochev (SIAM J. Sci. Comput. 39, A479, 2017), on the rows where the plain pairs
//! fail. Z is the mold rows with a mold neighbour of another spacing and two rings of
//! mold rows round them, less the rows of a boundary (whose moments are not those of
//! the lattice either; their own-kernel density over the mold is below [`INTERIOR`]
//! n0: next to the metal, the air or the outside). The correction is computed from
//! the mold's pairs alone, each row's in the order of its neighbours' rows, so it is
//! a function of the mold only: mold does not move, and the stage keeps it for as
//! long as the mold stays the same, whatever the grid, and a resumed run computes
//! the same bits again.

use mpscast_pipeline::{Kind, ParticleTable};

use crate::kernel::spacing_class;
use crate::neighbour::NeighbourList;
use crate::operators::{separation, MixedKernel};
use rayon::prelude::*;

use crate::solver::{Operator, Pcg, Preconditioner};

/// Relative residual of the solve.
const TOLERANCE: f64 = 1e-12;
const MAX_ITERATIONS: usize = 5000;

/// Own-kernel number density (in n0) from which a row is interior.
pub const INTERIOR: f64 = 0.95;

/// Rings of neighbours round the rows with a neighbour of another spacing.
const RINGS: usize = 2;

/// The moment correction: the multipliers ν, [`width`] per particle id (zero outside
/// the zone; by id, so that it holds when a stage removes rows and the table's rows
/// move), or `None` when no mold row has a neighbour of another spacing.
pub struct Moments {
    pub nu: Vec<f64>,
    /// Whether a particle id's multipliers are not all zero (it is in the zone).
    zone: Vec<bool>,
    /// The length unit h of φ (the case's r0).
    pub h: f64,
    pub d: usize,
}

/// Components of φ: d first moments and d(d+1)/2 second moments.
pub fn width(d: usize) -> usize {
    d + d * (d + 1) / 2
}

/// φ(±r) into `out`: `sign` −1 gives φ(r_ji) from r = r_ij (the first moments
/// change sign, the second do not).
#[inline]
fn phi(r: &[f64], sign: f64, h: f64, d: usize, out: &mut [f64; 9]) {
    let mut k = 0;
    for a in 0..d {
        out[k] = sign * r[a] / h;
        k += 1;
    }
    for a in 0..d {
        for b in a..d {
            out[k] = (r[a] / h) * (r[b] / h);
            k += 1;
        }
    }
}

/// The moments' targets of an interior row of volume `v`: 0 for the first, 2 V δ_ab
/// for the second (in units of h).
fn target(v: f64, h: f64, d: usize, out: &mut [f64; 9]) {
    let mut k = d;
    out[..d].iter_mut().for_each(|x| *x = 0.0);
    for a in 0..d {
        for b in a..d {
            out[k] = if a == b { 2.0 * v / (h * h) } else { 0.0 };
            k += 1;
        }
    }
}

/// The lower Cholesky factor of the leading q × q block of `a`. A block that is not
/// positive definite (a row whose pairs do not span every direction) falls back to
/// the square root of its diagonal, the point Jacobi scaling.
fn cholesky(a: &[[f64; 9]; 9], q: usize) -> [[f64; 9]; 9] {
    let mut l = [[0.0; 9]; 9];
    for i in 0..q {
        for j in 0..=i {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(s > 1e-12 * a[i][i]) {
                    let mut d = [[0.0; 9]; 9];
                    for k in 0..q {
                        d[k][k] = a[k][k].max(f64::MIN_POSITIVE).sqrt();
                    }
                    return d;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    l
}

/// L⁻¹ x for the lower factor L.
fn forward(l: &[[f64; 9]; 9], x: &[f64; 9], q: usize) -> [f64; 9] {
    let mut y = [0.0; 9];
    for i in 0..q {
        let mut s = x[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    y
}

/// L⁻ᵀ y for the lower factor L.
fn backward(l: &[[f64; 9]; 9], y: &[f64; 9], q: usize) -> [f64; 9] {
    let mut x = [0.0; 9];
    for i in (0..q).rev() {
        let mut s = y[i];
        for k in i + 1..q {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    x
}

/// The pairs between mold rows of `nl` (with their factors `geom`), each row's in
/// ascending row order: what the correction is computed from, whatever the grid.
fn mold_pairs(nl: &NeighbourList, geom: &[f64], mold: &[bool]) -> (NeighbourList, Vec<f64>) {
    let mut out = NeighbourList {
        start: vec![0],
        index: Vec::new(),
    };
    let mut g = Vec::new();
    let mut row: Vec<(u32, f64)> = Vec::new();
    for i in 0..nl.len() {
        row.clear();
        if mold[i] {
            let e0 = nl.start[i];
            row.extend(
                nl.of(i)
                    .iter()
                    .enumerate()
                    .filter(|(_, &j)| mold[j as usize])
                    .map(|(e, &j)| (j, geom[e0 + e])),
            );
            row.sort_unstable_by_key(|p| p.0);
        }
        out.index.extend(row.iter().map(|p| p.0));
        g.extend(row.iter().map(|p| p.1));
        out.start.push(out.index.len());
    }
    (out, g)
}

/// The correction of the mold pairs among `nl` with factors `geom` (g_ij per entry).
pub fn correction(
    t: &ParticleTable,
    kernel: &MixedKernel,
    r0: f64,
    nl: &NeighbourList,
    geom: &[f64],
) -> Option<Moments> {
    let d = t.dim;
    let n = t.len();
    let q = width(d);
    let h = r0;
    let mold: Vec<bool> = t.kind.iter().map(|k| *k == Kind::Mold).collect();
    let class: Vec<i32> = t.r0.iter().map(|&x| spacing_class(x, r0)).collect();
    let (nl, geom) = mold_pairs(nl, geom, &mold);
    let (nl, geom) = (&nl, &geom[..]);
    let touching = |i: usize| {
        let e0 = nl.start[i];
        nl.of(i)
            .iter()
            .enumerate()
            .filter(move |(e, _)| geom[e0 + e] != 0.0)
            .map(|(_, &j)| j as usize)
    };
    let mut zone: Vec<bool> = (0..n)
        .map(|i| mold[i] && touching(i).any(|j| mold[j] && class[j] != class[i]))
        .collect();
    if !zone.iter().any(|&z| z) {
        return None;
    }
    for _ in 0..RINGS {
        let grown: Vec<bool> = (0..n)
            .map(|i| zone[i] || (mold[i] && touching(i).any(|j| zone[j])))
            .collect();
        zone = grown;
    }
    let vol = t.volumes();
    let n0 = kernel.lattice(r0).n0;
    for i in 0..n {
        if !zone[i] {
            continue;
        }
        let own: f64 = nl
            .of(i)
            .iter()
            .map(|&j| {
                let j = j as usize;
                let r = separation(&t.position, d, i, j).1.sqrt();
                vol[j] * kernel.own_weight(r, t.r0[i])
            })
            .sum::<f64>()
            / (vol[i] * n0);
        if own < INTERIOR {
            zone[i] = false;
        }
    }
    let rows: Vec<usize> = (0..n).filter(|&i| zone[i]).collect();
    let mut slot = vec![u32::MAX; n];
    for (k, &i) in rows.iter().enumerate() {
        slot[i] = k as u32;
    }
    // Row i's block: O_i = Σ_j g φ(r_ij) φ(r_ij)ᵀ on the diagonal, g φ(r_ij) φ(r_ji)ᵀ
    // to each neighbour j of the zone; the right side is the target less the
    // moments. The system is scaled by the blocks' Cholesky factors O_i = L_i L_iᵀ
    // (block Jacobi): its diagonal blocks become I, and the PCG needs a fraction of
    // the iterations that the point diagonal takes (docs/notes.md).
    let m = rows.len() * q;
    let mut b = vec![0.0; m];
    let mut factors = vec![[[0.0; 9]; 9]; rows.len()];
    let (mut f, mut fr, mut tg) = ([0.0; 9], [0.0; 9], [0.0; 9]);
    for (k, &i) in rows.iter().enumerate() {
        let e0 = nl.start[i];
        let mut own = [[0.0; 9]; 9];
        target(vol[i], h, d, &mut tg);
        b[k * q..k * q + q].copy_from_slice(&tg[..q]);
        for (e, &j) in nl.of(i).iter().enumerate() {
            let g = geom[e0 + e];
            if g == 0.0 {
                continue;
            }
            let (r, r2) = separation(&t.position, d, i, j as usize);
            phi(&r, 1.0, h, d, &mut f);
            let w = g * h * h / r2;
            for a in 0..q {
                b[k * q + a] -= g * f[a];
                for c in 0..q {
                    own[a][c] += w * f[a] * f[c];
                }
            }
        }
        factors[k] = cholesky(&own, q);
        let bk: [f64; 9] = std::array::from_fn(|a| if a < q { b[k * q + a] } else { 0.0 });
        let y = forward(&factors[k], &bk, q);
        b[k * q..k * q + q].copy_from_slice(&y[..q]);
    }
    // Each pair's block of the scaled system is w (L_i⁻¹ φ(r_ij)) (L_j⁻¹ φ(r_ji))ᵀ, an
    // outer product: the product is taken from the two vectors (2q multiplications a
    // pair) instead of a stored q × q block (q², and q² column indices to read).
    let mut a = PairBlocks {
        q,
        start: vec![0],
        slot: Vec::new(),
        w: Vec::new(),
        u: Vec::new(),
        v: Vec::new(),
    };
    for (k, &i) in rows.iter().enumerate() {
        let e0 = nl.start[i];
        for (e, &j) in nl.of(i).iter().enumerate() {
            let (g, sj) = (geom[e0 + e], slot[j as usize]);
            if g == 0.0 || sj == u32::MAX {
                continue;
            }
            let (r, r2) = separation(&t.position, d, i, j as usize);
            phi(&r, 1.0, h, d, &mut f);
            phi(&r, -1.0, h, d, &mut fr);
            a.u.extend_from_slice(&forward(&factors[k], &f, q)[..q]);
            a.v.extend_from_slice(&forward(&factors[sj as usize], &fr, q)[..q]);
            a.slot.push(sj);
            a.w.push(g * h * h / r2);
        }
        a.start.push(a.slot.len());
    }
    let mut y = vec![0.0; m];
    let report = Pcg::default().solve(
        &a,
        &b,
        &mut y,
        TOLERANCE,
        MAX_ITERATIONS,
        Preconditioner::Jacobi,
    );
    if !report.converged {
        tracing::warn!(
            iterations = report.iterations,
            residual = report.relative_residual,
            "thermal_step: the moment correction did not converge"
        );
    }
    // ν_i = L_i⁻ᵀ y_i
    let mut x = vec![0.0; m];
    for k in 0..rows.len() {
        let yk: [f64; 9] = std::array::from_fn(|a| if a < q { y[k * q + a] } else { 0.0 });
        let xk = backward(&factors[k], &yk, q);
        x[k * q..k * q + q].copy_from_slice(&xk[..q]);
    }
    let ids = t.id.iter().map(|&x| x as usize + 1).max().unwrap_or(0);
    let mut nu = vec![0.0; ids * q];
    for (k, &i) in rows.iter().enumerate() {
        let id = t.id[i] as usize;
        nu[id * q..id * q + q].copy_from_slice(&x[k * q..k * q + q]);
    }
    let zone = nu.chunks(q).map(|v| v.iter().any(|&x| x != 0.0)).collect();
    let moments = Moments { nu, zone, h, d };
    let (mut lowest, mut highest) = (f64::INFINITY, 0.0f64);
    for &i in &rows {
        let e0 = nl.start[i];
        for (e, &j) in nl.of(i).iter().enumerate() {
            let g = geom[e0 + e];
            if g != 0.0 {
                let (r, _) = separation(&t.position, d, i, j as usize);
                let (a, b) = (t.id[i] as usize, t.id[j as usize] as usize);
                let ratio = moments.corrected(g, a, b, &r) / g;
                lowest = lowest.min(ratio);
                highest = highest.max(ratio);
            }
        }
    }
    tracing::debug!(
        rows = rows.len(),
        iterations = report.iterations,
        lowest,
        highest,
        "thermal_step: moment correction at spacing jumps (g'/g)"
    );
    if lowest < 0.0 {
        tracing::warn!(
            "thermal_step: the moment correction makes a pair conductance negative \
             (g'/g = {lowest:.2}); the explicit limit holds, but the field may overshoot"
        );
    }
    Some(moments)
}

/// The moment system scaled by its diagonal blocks' factors: I + Σ over the pairs of
/// the zone of w_ij u_ij v_ijᵀ in block (i, j), with u_ij = L_i⁻¹ φ(r_ij) and
/// v_ij = L_j⁻¹ φ(r_ji) (block (j, i) is its transpose, so the operator is symmetric).
struct PairBlocks {
    /// Unknowns per row of the zone.
    q: usize,
    /// Row k's pairs: `start[k]..start[k + 1]`.
    start: Vec<usize>,
    /// The partner's row in the zone, w, and u, v (`q` each) of every pair.
    slot: Vec<u32>,
    w: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
}

impl Operator for PairBlocks {
    fn rows(&self) -> usize {
        (self.start.len() - 1) * self.q
    }

    fn matvec(&self, x: &[f64], y: &mut [f64]) {
        let q = self.q;
        y.par_chunks_mut(q)
            .with_min_len(64)
            .enumerate()
            .for_each(|(k, yk)| {
                yk.copy_from_slice(&x[k * q..k * q + q]);
                for e in self.start[k]..self.start[k + 1] {
                    let j = self.slot[e] as usize;
                    let v = &self.v[e * q..e * q + q];
                    let s: f64 = v.iter().zip(&x[j * q..j * q + q]).map(|(a, b)| a * b).sum();
                    let ws = self.w[e] * s;
                    for (ya, ua) in yk.iter_mut().zip(&self.u[e * q..e * q + q]) {
                        *ya += ws * ua;
                    }
                }
            });
    }

    fn diagonal(&self) -> Vec<f64> {
        // the diagonal blocks are I: a pair joins two different rows
        vec![1.0; self.rows()]
    }
}

impl Moments {
    /// Whether the pair of particle ids (i, j) has a row in the zone, so that
    /// [`Moments::corrected`] changes its factor.
    #[inline]
    pub fn touches(&self, i: usize, j: usize) -> bool {
        let z = |k: usize| self.zone.get(k).is_some_and(|&z| z);
        z(i) || z(j)
    }

    /// The corrected g'_ij of the pair of particle ids (i, j) at `r` = x_j − x_i:
    /// symmetric in (i, j) to the bit, as a sum of the two rows' terms is. Particles
    /// added after the correction was computed have none.
    #[inline]
    pub fn corrected(&self, g: f64, i: usize, j: usize, r: &[f64]) -> f64 {
        if !self.touches(i, j) {
            return g;
        }
        let (d, q) = (self.d, width(self.d));
        let take = |k: usize| {
            self.zone
                .get(k)
                .is_some_and(|&z| z)
                .then(|| &self.nu[k * q..k * q + q])
        };
        let (vi, vj) = (take(i), take(j));
        let mut f = [0.0; 9];
        let mut fr = [0.0; 9];
        phi(r, 1.0, self.h, d, &mut f);
        phi(r, -1.0, self.h, d, &mut fr);
        let dot = |v: Option<&[f64]>, f: &[f64; 9]| {
            v.map_or(0.0, |v| v.iter().zip(f).map(|(a, b)| a * b).sum::<f64>())
        };
        let r2: f64 = r[..d].iter().map(|x| x * x).sum();
        g * (1.0 + self.h * self.h / r2 * (dot(vi, &f) + dot(vj, &fr)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::ClassGrids;
    use crate::thermal::pair::pair_geometry;
    use mpscast_pipeline::config::WeightKind;

    /// Mold on the lattice of spacing `s` filling [x0, x1) × [0, w)^(d−1).
    fn fill(t: &mut ParticleTable, d: usize, s: f64, x0: f64, x1: f64, w: f64) {
        let (nx, nw) = (((x1 - x0) / s).round() as usize, (w / s).round() as usize);
        let count = nx * nw.pow(d as u32 - 1);
        for c in 0..count {
            let idx = [c % nx, (c / nx) % nw, c / (nx * nw)];
            let mut x: Vec<f64> = (0..d).map(|a| (idx[a] as f64 + 0.5) * s).collect();
            x[0] += x0;
            t.push(crate::thermal::lattice_particle(
                Kind::Mold,
                x,
                s,
                1600.0,
                300.0,
            ));
        }
    }

    /// Reference: the correction's defining conditions, on every row of its zone,
    /// Σ_j g'_ij (x_j − x_i) = 0 and Σ_j g'_ij (x_j − x_i)(x_j − x_i)ᵀ = 2 V_i I (the
    /// lattice's moments), for a block of mold with a 1:2 spacing jump, 2-D and 3-D.
    /// Tolerance 1e-8 of 2 V_i/h² in units of h (the solve stops at a relative residual of
    /// 1e-12).
    #[test]
    fn the_corrected_pairs_have_the_lattice_moments_across_a_jump() {
        let h = 0.001;
        for (d, len, w) in [(2usize, 24.0, 24.0), (3, 12.0, 12.0)] {
            let mut t = ParticleTable::new(d);
            fill(&mut t, d, h, 0.0, len * h, w * h);
            fill(&mut t, d, 2.0 * h, len * h, 2.0 * len * h, w * h);
            let kernel = MixedKernel::new(WeightKind::Mps, 2.1, d);
            let c = 2.0 * d as f64 / kernel.lattice(h).n0;
            let nl = ClassGrids::build(&t.position, d, &t.r0, h, kernel.ratio, None).neighbours(
                &t.position,
                &t.r0,
                None,
            );
            let vol = t.volumes();
            let mut geom = vec![0.0; nl.pairs()];
            for i in 0..t.len() {
                for e in nl.start[i]..nl.start[i + 1] {
                    let j = nl.index[e] as usize;
                    let r2 = separation(&t.position, d, i, j).1;
                    let pair = (t.r0[i], t.r0[j]);
                    geom[e] = pair_geometry(&kernel, c, r2.sqrt(), r2, pair, (vol[i], vol[j]));
                }
            }
            let m = correction(&t, &kernel, h, &nl, &geom).expect("a jump");
            let q = width(d);
            let mut zone = 0;
            for i in 0..t.len() {
                let id = t.id[i] as usize;
                if m.nu[id * q..id * q + q].iter().all(|&x| x == 0.0) {
                    continue;
                }
                zone += 1;
                let (mut first, mut second) = ([0.0; 3], [[0.0; 3]; 3]);
                for e in nl.start[i]..nl.start[i + 1] {
                    let j = nl.index[e] as usize;
                    let (r, _) = separation(&t.position, d, i, j);
                    let g = m.corrected(geom[e], id, t.id[j] as usize, &r);
                    for a in 0..d {
                        first[a] += g * r[a];
                        for b in 0..d {
                            second[a][b] += g * r[a] * r[b];
                        }
                    }
                }
                // in units of h, as the system is
                let scale = 2.0 * vol[i] / (h * h);
                for a in 0..d {
                    assert!(
                        (first[a] / h).abs() < 1e-8 * scale,
                        "{d}-D row {i}: first moment {first:?}"
                    );
                    for b in 0..d {
                        let want = if a == b { scale } else { 0.0 };
                        assert!(
                            (second[a][b] / (h * h) - want).abs() < 1e-8 * scale,
                            "{d}-D row {i}: second moment {second:?} against {scale}"
                        );
                    }
                }
            }
            assert!(zone > 10, "{d}-D: {zone} rows corrected");
        }
    }
}
