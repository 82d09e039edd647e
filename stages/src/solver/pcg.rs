//! Preconditioned conjugate gradients for a sparse symmetric positive definite
//! matrix in CSR form, or an [`Operator`] that gives its product without one,
//! warm-started from the previous solution. Matrix-vector
//! products are parallel over rows and dot products use fixed-order reductions, so the
//! iterates are the same bits for 1 or 2 threads.
//!
//! Preconditioners: Jacobi (diagonal), incomplete Cholesky IC(0) (the factor has the
//! matrix's pattern; its triangular solves are sequential) or one aggregation-multigrid
//! W-cycle (solver/multigrid.rs).

use rayon::prelude::*;
use serde::Deserialize;

use super::multigrid::Multigrid;
use super::reduce::dot;

/// Fewest matrix entries in a piece of a parallel product.
const MATVEC_PIECE: usize = 49_152;

/// A square sparse matrix, rows in CSR; the diagonal entry is first in each row.
#[derive(Clone, Debug, Default)]
pub struct Csr {
    pub n: usize,
    pub row_ptr: Vec<usize>,
    pub col: Vec<u32>,
    pub val: Vec<f64>,
}

impl Csr {
    pub fn clear(&mut self, n: usize) {
        self.n = n;
        self.row_ptr.clear();
        self.row_ptr.push(0);
        self.col.clear();
        self.val.clear();
    }

    /// y = A x, in pieces of at least `MATVEC_PIECE` entries: splitting a product
    /// smaller than that costs more than a second core gains (docs/notes.md), and the
    /// piece is counted in entries because a 3-D row has three to four times the
    /// entries of a 2-D one.
    pub fn matvec(&self, x: &[f64], y: &mut [f64]) {
        let per_row = (self.col.len() / self.n.max(1)).max(1);
        y.par_iter_mut()
            .with_min_len((MATVEC_PIECE / per_row).max(256))
            .enumerate()
            .for_each(|(i, yi)| {
                let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
                let mut s = 0.0;
                for (&v, &c) in self.val[a..b].iter().zip(&self.col[a..b]) {
                    s += v * x[c as usize];
                }
                *yi = s;
            });
    }

    /// The matrix with the entries a_ij of rows in different blocks dropped
    /// (`block[i]` the block of row i): block-diagonal, and SPD where A is (a
    /// principal submatrix of an SPD matrix per block).
    pub fn within_blocks(&self, block: &[u32]) -> Csr {
        let mut out = Csr::default();
        out.clear(self.n);
        for i in 0..self.n {
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let j = self.col[k] as usize;
                if block[j] == block[i] {
                    out.col.push(self.col[k]);
                    out.val.push(self.val[k]);
                }
            }
            out.row_ptr.push(out.col.len());
        }
        out
    }

    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n).map(|i| self.val[self.row_ptr[i]]).collect()
    }

    /// ‖b − A x‖ computed by faer's sparse product (an independent check of the
    /// solver's recurrence residual). A is symmetric, so its CSR arrays are also
    /// its CSC arrays.
    pub fn true_residual(&self, x: &[f64], b: &[f64]) -> f64 {
        use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
        let col: Vec<usize> = self.col.iter().map(|&c| c as usize).collect();
        let sym = SymbolicSparseColMatRef::new_unsorted_checked(
            self.n,
            self.n,
            &self.row_ptr,
            None,
            &col,
        );
        let a = SparseColMatRef::new(sym, &self.val);
        let xm = faer::Mat::from_fn(self.n, 1, |i, _| x[i]);
        let mut ax = faer::Mat::<f64>::zeros(self.n, 1);
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            ax.as_mut(),
            faer::Accum::Replace,
            a,
            xm.as_ref(),
            1.0,
            faer::Par::Seq,
        );
        (0..self.n)
            .map(|i| (b[i] - ax[(i, 0)]).powi(2))
            .sum::<f64>()
            .sqrt()
    }
}

/// A symmetric positive definite operator the PCG can solve with: a [`Csr`] matrix,
/// or a product computed from its factors without forming the matrix (the moment
/// correction's pair blocks). IC(0) and the multigrid need the matrix's entries; an
/// operator that has none (`csr` gives None) is solved with the Jacobi preconditioner.
pub trait Operator: Sync {
    /// The number of rows.
    fn rows(&self) -> usize;
    /// y = A x, the same bits for any thread count.
    fn matvec(&self, x: &[f64], y: &mut [f64]);
    /// The diagonal of A.
    fn diagonal(&self) -> Vec<f64>;
    /// The matrix, if the operator is one.
    fn csr(&self) -> Option<&Csr> {
        None
    }
    /// Σ a_i b_i over the whole operator (over every rank's rows for one split
    /// over ranks), in a fixed order.
    fn dot(&self, a: &[f64], b: &[f64]) -> f64 {
        dot(a, b)
    }
    /// Whether `x` holds on every rank's rows.
    fn all(&self, x: bool) -> bool {
        x
    }
}

impl Operator for Csr {
    fn rows(&self) -> usize {
        self.n
    }
    fn matvec(&self, x: &[f64], y: &mut [f64]) {
        Csr::matvec(self, x, y)
    }
    fn diagonal(&self) -> Vec<f64> {
        Csr::diagonal(self)
    }
    fn csr(&self) -> Option<&Csr> {
        Some(self)
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preconditioner {
    Jacobi,
    #[default]
    IncompleteCholesky,
    /// One aggregation-multigrid W-cycle (solver/multigrid.rs).
    Multigrid,
}

/// The solver with its scratch buffers (machinery: no state carried between calls).
#[derive(Default)]
pub struct Pcg {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// IC(0) factor values on the lower-triangular pattern (row-wise, diagonal last).
    l_ptr: Vec<usize>,
    l_col: Vec<u32>,
    l_val: Vec<f64>,
    inv_diag: Vec<f64>,
    mg: Multigrid,
}

/// When a solve has converged: at ‖r‖ ≤ `relative` ‖b‖, or, with `scaled` = (s, ε),
/// as soon as every row has s_i |r_i| ≤ ε (a bound on what the residual means in
/// the caller's units, such as the volume error a pressure leaves).
pub struct Stop<'a> {
    pub relative: f64,
    pub scaled: Option<(&'a [f64], f64)>,
}

impl Stop<'_> {
    fn scaled_holds(&self, r: &[f64]) -> bool {
        self.scaled
            .is_some_and(|(s, eps)| r.iter().zip(s).all(|(ri, si)| (ri * si).abs() <= eps))
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PcgReport {
    pub iterations: usize,
    /// ‖r‖/‖b‖ at the end (recurrence residual).
    pub relative_residual: f64,
    pub converged: bool,
}

impl Pcg {
    fn factor_ic0(&mut self, a: &Csr) {
        // Lower triangle of A, row-wise, columns ascending, diagonal last.
        self.l_ptr.clear();
        self.l_col.clear();
        self.l_val.clear();
        self.l_ptr.push(0);
        let mut row: Vec<(u32, f64)> = Vec::new();
        for i in 0..a.n {
            row.clear();
            for k in a.row_ptr[i]..a.row_ptr[i + 1] {
                if (a.col[k] as usize) <= i {
                    row.push((a.col[k], a.val[k]));
                }
            }
            row.sort_by_key(|e| e.0);
            for &(c, v) in &row {
                self.l_col.push(c);
                self.l_val.push(v);
            }
            self.l_ptr.push(self.l_col.len());
        }
        // IC(0): L_ij = (A_ij − Σ_{k<j} L_ik L_jk) / L_jj, L_ii = √(A_ii − Σ L_ik²).
        let n = a.n;
        let mut pos = vec![usize::MAX; n];
        for i in 0..n {
            let (s, e) = (self.l_ptr[i], self.l_ptr[i + 1]);
            for k in s..e {
                pos[self.l_col[k] as usize] = k;
            }
            for k in s..e - 1 {
                let j = self.l_col[k] as usize;
                // Σ_{m<j} L_im L_jm over the shared pattern
                let mut acc = 0.0;
                for kk in self.l_ptr[j]..self.l_ptr[j + 1] - 1 {
                    let m = self.l_col[kk] as usize;
                    let p = pos[m];
                    if p != usize::MAX && p < k {
                        acc += self.l_val[p] * self.l_val[kk];
                    }
                }
                let ljj = self.l_val[self.l_ptr[j + 1] - 1];
                self.l_val[k] = (self.l_val[k] - acc) / ljj;
            }
            let mut d = self.l_val[e - 1];
            for k in s..e - 1 {
                d -= self.l_val[k] * self.l_val[k];
            }
            // a breakdown falls back to the diagonal (keeps the factor positive)
            let dd = if d > 1e-12 * self.l_val[e - 1].abs() {
                d
            } else {
                a.val[a.row_ptr[i]]
            };
            self.l_val[e - 1] = dd.sqrt();
            for k in s..e {
                pos[self.l_col[k] as usize] = usize::MAX;
            }
        }
    }

    fn apply_preconditioner(&mut self, kind: Preconditioner) {
        let n = self.r.len();
        match kind {
            Preconditioner::Multigrid => self.mg.apply(&self.r, &mut self.z),
            Preconditioner::Jacobi => {
                let (z, r, d) = (&mut self.z, &self.r, &self.inv_diag);
                z.par_iter_mut()
                    .with_min_len(4096)
                    .enumerate()
                    .for_each(|(i, zi)| *zi = r[i] * d[i]);
            }
            Preconditioner::IncompleteCholesky => {
                // L y = r (forward), then Lᵀ z = y (backward, column-oriented on L's rows).
                let (l_val, l_col, z) = (&self.l_val, &self.l_col, &mut self.z);
                for i in 0..n {
                    let (s, e) = (self.l_ptr[i], self.l_ptr[i + 1]);
                    let mut v = self.r[i];
                    for (&l, &c) in l_val[s..e - 1].iter().zip(&l_col[s..e - 1]) {
                        v -= l * z[c as usize];
                    }
                    z[i] = v / l_val[e - 1];
                }
                for i in (0..n).rev() {
                    let (s, e) = (self.l_ptr[i], self.l_ptr[i + 1]);
                    z[i] /= l_val[e - 1];
                    let zi = z[i];
                    for (&l, &c) in l_val[s..e - 1].iter().zip(&l_col[s..e - 1]) {
                        z[c as usize] -= l * zi;
                    }
                }
            }
        }
    }

    /// Solves A x = b from the initial guess in `x`, to ‖r‖ ≤ tol ‖b‖ or `max_iter`.
    pub fn solve(
        &mut self,
        a: &impl Operator,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        kind: Preconditioner,
    ) -> PcgReport {
        let stop = Stop {
            relative: tol,
            scaled: None,
        };
        self.solve_until(a, b, x, &stop, max_iter, kind)
    }

    /// Solves A x = b from the initial guess in `x` until `stop` holds or `max_iter`.
    pub fn solve_until(
        &mut self,
        a: &impl Operator,
        b: &[f64],
        x: &mut [f64],
        stop: &Stop,
        max_iter: usize,
        kind: Preconditioner,
    ) -> PcgReport {
        self.solve_with(a, None, b, x, stop, max_iter, kind)
    }

    /// [`Pcg::solve_until`] with the preconditioner built on `m` instead of A (a
    /// matrix of A's rows; A's couplings between ranks dropped, say).
    #[allow(clippy::too_many_arguments)]
    pub fn solve_with(
        &mut self,
        a: &impl Operator,
        m: Option<&Csr>,
        b: &[f64],
        x: &mut [f64],
        stop: &Stop,
        max_iter: usize,
        kind: Preconditioner,
    ) -> PcgReport {
        let tol = stop.relative;
        let n = a.rows();
        let kind = if a.csr().is_some() {
            kind
        } else {
            Preconditioner::Jacobi
        };
        for v in [&mut self.r, &mut self.z, &mut self.p, &mut self.q] {
            v.clear();
            v.resize(n, 0.0);
        }
        let bnorm = a.dot(b, b).sqrt();
        // (n = 0 gives ‖b‖ = 0; over ranks, a rank without rows goes on with the rest)
        if bnorm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return PcgReport {
                iterations: 0,
                relative_residual: 0.0,
                converged: true,
            };
        }
        let pm = || m.or(a.csr()).expect("a matrix");
        match kind {
            Preconditioner::Jacobi => {
                self.inv_diag = a.diagonal().iter().map(|d| 1.0 / d).collect();
            }
            Preconditioner::IncompleteCholesky => self.factor_ic0(pm()),
            Preconditioner::Multigrid => self.mg.setup(pm()),
        }
        a.matvec(x, &mut self.q);
        self.r
            .par_iter_mut()
            .with_min_len(4096)
            .enumerate()
            .for_each(|(i, ri)| *ri = b[i] - self.q[i]);
        let mut rnorm = a.dot(&self.r, &self.r).sqrt();
        if rnorm <= tol * bnorm || a.all(stop.scaled_holds(&self.r)) {
            return PcgReport {
                iterations: 0,
                relative_residual: rnorm / bnorm,
                converged: true,
            };
        }
        self.apply_preconditioner(kind);
        self.p.copy_from_slice(&self.z);
        let mut rz = a.dot(&self.r, &self.z);
        for it in 1..=max_iter {
            a.matvec(&self.p, &mut self.q);
            let pq = a.dot(&self.p, &self.q);
            if !(pq > 0.0) {
                return PcgReport {
                    iterations: it,
                    relative_residual: rnorm / bnorm,
                    converged: false,
                };
            }
            let alpha = rz / pq;
            {
                let (p, q) = (&self.p, &self.q);
                x.par_iter_mut()
                    .zip(self.r.par_iter_mut())
                    .with_min_len(4096)
                    .enumerate()
                    .for_each(|(i, (xi, ri))| {
                        *xi += alpha * p[i];
                        *ri -= alpha * q[i];
                    });
            }
            rnorm = a.dot(&self.r, &self.r).sqrt();
            if rnorm <= tol * bnorm || a.all(stop.scaled_holds(&self.r)) {
                return PcgReport {
                    iterations: it,
                    relative_residual: rnorm / bnorm,
                    converged: true,
                };
            }
            self.apply_preconditioner(kind);
            let rz_new = a.dot(&self.r, &self.z);
            let beta = rz_new / rz;
            rz = rz_new;
            let z = &self.z;
            self.p
                .par_iter_mut()
                .with_min_len(4096)
                .enumerate()
                .for_each(|(i, pi)| *pi = z[i] + beta * *pi);
        }
        PcgReport {
            iterations: max_iter,
            relative_residual: rnorm / bnorm,
            converged: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2-D 5-point Laplacian with Dirichlet edges: SPD.
    fn laplacian(m: usize) -> Csr {
        let mut a = Csr::default();
        a.clear(m * m);
        for y in 0..m {
            for x in 0..m {
                a.col.push((y * m + x) as u32);
                a.val.push(4.0);
                for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx >= 0 && ny >= 0 && (nx as usize) < m && (ny as usize) < m {
                        a.col.push((ny as usize * m + nx as usize) as u32);
                        a.val.push(-1.0);
                    }
                }
                a.row_ptr.push(a.col.len());
            }
        }
        a
    }

    /// Reference: the scaled stop's own definition. With s_i = 1/A_ii and ε = 1e-6, a
    /// solve whose relative tolerance (1e-14) cannot stop it first ends at the first
    /// iteration where max_i s_i |r_i| ≤ ε, for each preconditioner: the true residual
    /// meets the bound (to the recurrence's drift, 1e-3 ε), one iteration fewer does
    /// not, and it takes fewer iterations than the relative solve.
    #[test]
    fn the_scaled_stop_ends_the_solve_at_its_bound() {
        let a = laplacian(40);
        let b: Vec<f64> = (0..a.n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let s: Vec<f64> = a.diagonal().iter().map(|d| 1.0 / d).collect();
        let eps = 1e-6;
        let worst = |x: &[f64]| {
            let mut ax = vec![0.0; a.n];
            a.matvec(x, &mut ax);
            (0..a.n)
                .map(|i| (s[i] * (b[i] - ax[i])).abs())
                .fold(0.0, f64::max)
        };
        for kind in [
            Preconditioner::Jacobi,
            Preconditioner::IncompleteCholesky,
            Preconditioner::Multigrid,
        ] {
            let stop = Stop {
                relative: 1e-14,
                scaled: Some((&s, eps)),
            };
            let mut x = vec![0.0; a.n];
            let rep = Pcg::default().solve_until(&a, &b, &mut x, &stop, 1000, kind);
            assert!(rep.converged, "{kind:?}: {rep:?}");
            assert!(worst(&x) <= eps * (1.0 + 1e-3), "{kind:?}: {}", worst(&x));
            let mut y = vec![0.0; a.n];
            Pcg::default().solve(&a, &b, &mut y, 1e-14, rep.iterations - 1, kind);
            assert!(
                worst(&y) > eps,
                "{kind:?}: one iteration fewer meets the bound"
            );
            let mut z = vec![0.0; a.n];
            let full = Pcg::default().solve(&a, &b, &mut z, 1e-14, 1000, kind);
            assert!(full.iterations > rep.iterations, "{kind:?}");
        }
    }

    #[test]
    fn both_preconditioners_solve_to_tolerance() {
        let a = laplacian(30);
        let b: Vec<f64> = (0..a.n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        for kind in [
            Preconditioner::Jacobi,
            Preconditioner::IncompleteCholesky,
            Preconditioner::Multigrid,
        ] {
            let mut x = vec![0.0; a.n];
            let rep = Pcg::default().solve(&a, &b, &mut x, 1e-10, 1000, kind);
            assert!(rep.converged, "{kind:?}: {rep:?}");
            let bn = dot(&b, &b).sqrt();
            assert!(a.true_residual(&x, &b) <= 2e-10 * bn, "{kind:?}");
        }
        let mut xj = vec![0.0; a.n];
        let mut xi = vec![0.0; a.n];
        let j = Pcg::default().solve(&a, &b, &mut xj, 1e-10, 1000, Preconditioner::Jacobi);
        let i = Pcg::default().solve(
            &a,
            &b,
            &mut xi,
            1e-10,
            1000,
            Preconditioner::IncompleteCholesky,
        );
        assert!(
            i.iterations < j.iterations,
            "IC(0) {} vs Jacobi {}",
            i.iterations,
            j.iterations
        );
    }

    /// The multigrid cycle's iteration count barely grows with the problem size,
    /// IC(0)'s about doubles when the grid is refined twice (30² → 120² unknowns).
    #[test]
    fn multigrid_iterations_barely_grow_with_size() {
        let its = |m: usize, kind| {
            let a = laplacian(m);
            let b: Vec<f64> = (0..a.n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
            let mut x = vec![0.0; a.n];
            let rep = Pcg::default().solve(&a, &b, &mut x, 1e-8, 2000, kind);
            assert!(rep.converged, "{kind:?} m = {m}: {rep:?}");
            let bn = dot(&b, &b).sqrt();
            assert!(a.true_residual(&x, &b) <= 2e-8 * bn, "{kind:?} m = {m}");
            rep.iterations as f64
        };
        let (ic30, ic120) = (
            its(30, Preconditioner::IncompleteCholesky),
            its(120, Preconditioner::IncompleteCholesky),
        );
        let (mg30, mg120) = (
            its(30, Preconditioner::Multigrid),
            its(120, Preconditioner::Multigrid),
        );
        println!("IC(0) {ic30} → {ic120}, multigrid {mg30} → {mg120}");
        assert!(ic120 >= 2.0 * ic30, "IC(0) {ic30} → {ic120}");
        assert!(mg120 <= 1.6 * mg30, "multigrid {mg30} → {mg120}");
        assert!(mg120 < 0.5 * ic120);
    }

    /// CG needs a symmetric positive definite preconditioner: the W-cycle gives
    /// (M r₁)·r₂ = r₁·(M r₂) to round-off and r·M r > 0.
    #[test]
    fn multigrid_cycle_is_symmetric_and_positive() {
        let a = laplacian(40);
        let mut mg = super::super::multigrid::Multigrid::default();
        mg.setup(&a);
        let vec_of = |s: usize| -> Vec<f64> {
            (0..a.n)
                .map(|i| (((i * 7919 + s * 104729) % 1009) as f64 / 1009.0) - 0.5)
                .collect()
        };
        let (r1, r2) = (vec_of(1), vec_of(2));
        let (mut z1, mut z2) = (vec![0.0; a.n], vec![0.0; a.n]);
        mg.apply(&r1, &mut z1);
        mg.apply(&r2, &mut z2);
        let (x, y) = (dot(&z1, &r2), dot(&r1, &z2));
        assert!((x - y).abs() <= 1e-12 * x.abs().max(y.abs()), "{x} vs {y}");
        assert!(dot(&z1, &r1) > 0.0 && dot(&z2, &r2) > 0.0);
    }

    /// Rows without couplings (isolated particles) do not coarsen: the multigrid
    /// cycle then smooths on that level instead of factoring it densely, and still
    /// solves (a diagonal matrix of 1000 rows in one iteration).
    #[test]
    fn multigrid_handles_a_level_that_does_not_coarsen() {
        let mut a = Csr::default();
        a.clear(1000);
        for i in 0..1000 {
            a.col.push(i as u32);
            a.val.push(1.0 + i as f64);
            a.row_ptr.push(a.col.len());
        }
        let b: Vec<f64> = (0..1000).map(|i| (i % 7) as f64 - 3.0).collect();
        let mut x = vec![0.0; 1000];
        let rep = Pcg::default().solve(&a, &b, &mut x, 1e-10, 50, Preconditioner::Multigrid);
        assert!(rep.converged && rep.iterations <= 1, "{rep:?}");
    }
    /// A PPE-like matrix: the MPS Laplacian stencil of a particle at re = 2.1 r0 on an
    /// m × m lattice (12 neighbours, weights re/r − 1), scaled so that the diagonal is
    /// the sum of the couplings; the rows along the top are anchored to a free surface
    /// (p = 0 beyond them adds to the diagonal only), the others insulated, with a few
    /// particles out of place (their couplings scaled), as after a flow step.
    fn ppe_like(m: usize) -> Csr {
        let mut a = Csr::default();
        a.clear(m * m);
        for y in 0..m as i64 {
            for x in 0..m as i64 {
                let i = (y * m as i64 + x) as usize;
                let first = a.col.len();
                a.col.push(i as u32);
                a.val.push(0.0);
                let mut diag = 0.0;
                for dy in -2i64..=2 {
                    for dx in -2i64..=2 {
                        let r = ((dx * dx + dy * dy) as f64).sqrt();
                        if r == 0.0 || r >= 2.1 {
                            continue;
                        }
                        let (nx, ny) = (x + dx, y + dy);
                        let j = ny * m as i64 + nx;
                        // particles out of place: a symmetric factor per pair
                        let f = 1.0 + 0.3 * (((i as i64 * j) % 7) as f64 / 7.0);
                        let w = (2.1 / r - 1.0) * f;
                        if ny >= m as i64 {
                            diag += w;
                        } else if nx >= 0 && ny >= 0 && nx < m as i64 {
                            diag += w;
                            a.col.push(j as u32);
                            a.val.push(-w);
                        }
                    }
                }
                a.val[first] = diag;
                a.row_ptr.push(a.col.len());
            }
        }
        a
    }

    /// Reference: the direct solution of the same system by faer's dense Cholesky
    /// factorisation (LLᵀ). Each preconditioner at tolerance 1e-12 gives it to 1e-9
    /// relative (the error is at most the condition number, ~10³ here, times the
    /// residual), from zero and from a warm start; and a solver reused after another
    /// system gives the bits of a fresh one (the flow step keeps its solver in its
    /// scratch from step to step).
    #[test]
    fn pcg_matches_a_direct_solve() {
        let m = 24;
        let a = ppe_like(m);
        let n = a.n;
        let mut dense = faer::Mat::<f64>::zeros(n, n);
        for i in 0..n {
            for k in a.row_ptr[i]..a.row_ptr[i + 1] {
                dense[(i, a.col[k] as usize)] = a.val[k];
            }
        }
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
        let llt = dense.llt(faer::Side::Lower).expect("the matrix is SPD");
        let exact = faer::linalg::solvers::Solve::solve(&llt, &rhs);
        let scale = (0..n).map(|i| exact[(i, 0)].abs()).fold(0.0, f64::max);
        let other = laplacian(17);
        let b_other: Vec<f64> = (0..other.n).map(|i| (i % 5) as f64).collect();
        for kind in [
            Preconditioner::Jacobi,
            Preconditioner::IncompleteCholesky,
            Preconditioner::Multigrid,
        ] {
            for warm in [0.0, 1.0] {
                let mut x: Vec<f64> = (0..n).map(|i| warm * (i % 3) as f64).collect();
                let rep = Pcg::default().solve(&a, &b, &mut x, 1e-12, 5000, kind);
                assert!(rep.converged, "{kind:?}: {rep:?}");
                let err = (0..n)
                    .map(|i| (x[i] - exact[(i, 0)]).abs())
                    .fold(0.0, f64::max)
                    / scale;
                assert!(
                    err < 1e-9,
                    "{kind:?} from {warm}: error {err:e} against LLᵀ"
                );
            }
            let mut reused = Pcg::default();
            reused.solve(&other, &b_other, &mut vec![0.0; other.n], 1e-10, 1000, kind);
            let (mut x1, mut x2) = (vec![0.0; n], vec![0.0; n]);
            reused.solve(&a, &b, &mut x1, 1e-10, 1000, kind);
            Pcg::default().solve(&a, &b, &mut x2, 1e-10, 1000, kind);
            assert!(
                x1.iter().zip(&x2).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{kind:?}: a reused solver differs from a fresh one"
            );
        }
    }

    /// A preconditioner local to blocks of rows (a rank's): the solve reaches the
    /// same x to its tolerance, and takes more iterations as the blocks get more
    /// (the couplings between blocks are left to the CG alone), for IC(0) and the
    /// multigrid. Blocks are the quarters (and sixteenths) of the 64 × 64 square.
    #[test]
    fn a_preconditioner_local_to_blocks_solves_the_same_system_in_more_iterations() {
        let m = 64;
        let a = laplacian(m);
        let b: Vec<f64> = (0..a.n).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let blocks = |per_side: usize| -> Vec<u32> {
            (0..a.n)
                .map(|i| {
                    let (x, y) = (i % m, i / m);
                    (y * per_side / m * per_side + x * per_side / m) as u32
                })
                .collect()
        };
        let stop = Stop {
            relative: 1e-10,
            scaled: None,
        };
        for kind in [
            Preconditioner::IncompleteCholesky,
            Preconditioner::Multigrid,
        ] {
            let mut whole = vec![0.0; a.n];
            let one = Pcg::default().solve_until(&a, &b, &mut whole, &stop, 2000, kind);
            let mut last = one.iterations;
            for per_side in [2, 4] {
                let local = a.within_blocks(&blocks(per_side));
                // no entry couples two blocks
                for i in 0..a.n {
                    let bi = blocks(per_side)[i];
                    for k in local.row_ptr[i]..local.row_ptr[i + 1] {
                        assert_eq!(blocks(per_side)[local.col[k] as usize], bi);
                    }
                }
                let mut x = vec![0.0; a.n];
                let rep =
                    Pcg::default().solve_with(&a, Some(&local), &b, &mut x, &stop, 2000, kind);
                assert!(rep.converged, "{kind:?}, {per_side}²: {rep:?}");
                assert!(
                    rep.iterations > last,
                    "{kind:?}, {per_side}²: {} after {last}",
                    rep.iterations
                );
                last = rep.iterations;
                let bn = dot(&b, &b).sqrt();
                assert!(a.true_residual(&x, &b) <= 1e-9 * bn, "{kind:?}");
                let dx = x
                    .iter()
                    .zip(&whole)
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max);
                let xm = whole.iter().map(|v| v.abs()).fold(0.0, f64::max);
                assert!(dx <= 1e-7 * xm, "{kind:?}, {per_side}²: {dx} against {xm}");
            }
        }
    }
}
