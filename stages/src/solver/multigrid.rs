//! Aggregation multigrid, used as the preconditioner of the PPE's conjugate gradients
//! (`preconditioner: multigrid`, design §3 step 4). IC(0) needs more iterations the
//! finer the particles; a multigrid cycle smooths the short waves on the particles
//! and corrects the long ones on coarser levels, so its count barely grows with the
//! number of particles (docs/notes.md has the counts).
//!
//! Coarse levels by plain aggregation: a particle and its strongly coupled neighbours
//! (|a_ij| ≥ ½ of the row's largest coupling: the nearest ones) make one coarse
//! unknown, P is 0/1 and A_c = Pᵀ A P. One cycle: a forward Gauss–Seidel sweep,
//! the coarse correction (scaled by 2, see `OVER`), a backward sweep; the correction
//! on each level above the coarsest is two cycles of that level, the second on the
//! residual the first leaves (a W-cycle: still symmetric, as two steps of a symmetric
//! iteration from zero are). Plain aggregation's V-cycle corrects the long waves
//! poorly, and the coarse levels cost little (the first has about a sixth of the
//! rows). Each level is kept split into its strictly lower and upper parts and its
//! inverse diagonal: the forward sweep starts from zero, so it needs only the lower
//! part, and the residual after it is −U x, so the pre-smoothing and residual cost one
//! product, not two. The coarsest level (≤ 64 unknowns) is solved by dense Cholesky,
//! or, if coarsening stalls above 200 unknowns, by four symmetric Gauss–Seidel
//! sweeps. Forward before and backward after make the cycle symmetric, as CG needs.
//! The sweeps run sequentially in row order and the W-cycle's coarse product row by
//! row, so the bits do not depend on the thread count. The levels' buffers are kept
//! from one setup to the next (the flow step keeps the solver in its scratch).

use super::pcg::Csr;

const COARSEST: usize = 64;
/// Largest coarsest level factored densely.
const DENSE_MAX: usize = 200;
const STRONG: f64 = 0.5;
/// Over-correction of the coarse-level correction. A 0/1 prolongation makes the coarse
/// operator too stiff for smooth errors (by about 2 for aggregates of a few
/// particles), so the correction is scaled up; the cycle stays symmetric. (The
/// iteration counts for 1.0–2.3 are in docs/notes.md.)
const OVER: f64 = 2.0;

/// The levels below the caller's matrix, with scratch vectors (machinery only).
#[derive(Default)]
pub struct Multigrid {
    /// `agg[l]` maps the rows of level l to those of level l + 1 (level 0: the
    /// caller's matrix).
    agg: Vec<Vec<u32>>,
    /// Matrices of levels 1..: `coarse[l]` is level l + 1.
    coarse: Vec<Csr>,
    /// Dense Cholesky factor of the coarsest level (row-major lower triangle).
    chol: Vec<f64>,
    chol_n: usize,
    /// Per level: its lower and upper parts and inverse diagonal.
    split: Vec<Split>,
    /// Per level: x and b of its cycle; on the coarse levels the W-cycle's scratch,
    /// r for A x and w for the first of the two corrections.
    x: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    w: Vec<Vec<f64>>,
}

/// Fine row → aggregate into `agg` (its buffer reused); returns the number of
/// aggregates.
fn aggregate(a: &Csr, agg: &mut Vec<u32>) -> usize {
    let n = a.n;
    const NONE: u32 = u32::MAX;
    agg.clear();
    agg.resize(n, NONE);
    // each row's strength threshold, found once (the passes below test it thrice)
    let cut: Vec<f64> = (0..n)
        .map(|i| {
            let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
            let big = a.val[s + 1..e].iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            if big > 0.0 {
                STRONG * big
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let strong = |i: usize| {
        let (s, e, c) = (a.row_ptr[i], a.row_ptr[i + 1], cut[i]);
        (s + 1..e).filter(move |&k| a.val[k].abs() >= c)
    };
    let mut nc = 0u32;
    for i in 0..n {
        if agg[i] != NONE || strong(i).any(|k| agg[a.col[k] as usize] != NONE) {
            continue;
        }
        agg[i] = nc;
        for k in strong(i) {
            agg[a.col[k] as usize] = nc;
        }
        nc += 1;
    }
    for i in 0..n {
        if agg[i] != NONE {
            continue;
        }
        let mut best: Option<(f64, u32)> = None;
        for k in strong(i) {
            let g = agg[a.col[k] as usize];
            if g != NONE && best.is_none_or(|(v, _)| a.val[k].abs() > v) {
                best = Some((a.val[k].abs(), g));
            }
        }
        agg[i] = match best {
            Some((_, g)) => g,
            None => {
                nc += 1;
                nc - 1
            }
        };
    }
    nc as usize
}

/// A_c = Pᵀ A P for the 0/1 prolongation of `agg`, diagonal first in each row, into
/// `c` (its buffers reused).
fn galerkin(a: &Csr, agg: &[u32], nc: usize, c: &mut Csr) {
    // members of each aggregate, in row order
    let mut start = vec![0usize; nc + 1];
    for &g in agg {
        start[g as usize + 1] += 1;
    }
    for g in 0..nc {
        start[g + 1] += start[g];
    }
    let mut fill = start.clone();
    let mut member = vec![0u32; a.n];
    for (i, &g) in agg.iter().enumerate() {
        member[fill[g as usize]] = i as u32;
        fill[g as usize] += 1;
    }
    c.clear(nc);
    let mut slot = vec![usize::MAX; nc];
    for g in 0..nc {
        let row0 = c.col.len();
        c.col.push(g as u32);
        c.val.push(0.0);
        slot[g] = row0;
        for &i in &member[start[g]..start[g + 1]] {
            let i = i as usize;
            for k in a.row_ptr[i]..a.row_ptr[i + 1] {
                let h = agg[a.col[k] as usize] as usize;
                if slot[h] == usize::MAX {
                    slot[h] = c.col.len();
                    c.col.push(h as u32);
                    c.val.push(a.val[k]);
                } else {
                    c.val[slot[h]] += a.val[k];
                }
            }
        }
        for k in row0..c.col.len() {
            slot[c.col[k] as usize] = usize::MAX;
        }
        c.row_ptr.push(c.col.len());
    }
}

/// Strictly lower or upper part of a level, CSR without the diagonal. The values
/// are single precision: the cycle is only a preconditioner (CG's own product and
/// residual stay double), and on large cases it is bound by memory traffic.
#[derive(Default)]
struct Part {
    row_ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f32>,
}

/// A level's matrix as L + D + U, with 1/D.
#[derive(Default)]
struct Split {
    lo: Part,
    up: Part,
    inv_diag: Vec<f64>,
}

impl Split {
    /// Fills `self` from `a` (its buffers reused). Each entry is written to both
    /// parts and only the cursor of its own part advances: which part an entry goes
    /// to follows no pattern, and a branch on it mispredicts about every other entry.
    fn fill(&mut self, a: &Csr) {
        let off = a.col.len() - a.n;
        let (lo, up) = (&mut self.lo, &mut self.up);
        for p in [&mut *lo, &mut *up] {
            p.row_ptr.clear();
            p.row_ptr.push(0);
            p.col.clear();
            p.col.resize(off + 1, 0);
            p.val.clear();
            p.val.resize(off + 1, 0.0);
        }
        self.inv_diag.clear();
        self.inv_diag.reserve(a.n);
        let (mut nl, mut nu) = (0usize, 0usize);
        for i in 0..a.n {
            let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
            self.inv_diag.push(1.0 / a.val[s]);
            for (&c, &v) in a.col[s + 1..e].iter().zip(&a.val[s + 1..e]) {
                let below = ((c as usize) < i) as usize;
                lo.col[nl] = c;
                lo.val[nl] = v as f32;
                up.col[nu] = c;
                up.val[nu] = v as f32;
                nl += below;
                nu += 1 - below;
            }
            lo.row_ptr.push(nl as u32);
            up.row_ptr.push(nu as u32);
        }
        lo.col.truncate(nl);
        lo.val.truncate(nl);
        up.col.truncate(nu);
        up.val.truncate(nu);
    }

    #[inline(always)]
    fn row_dot(m: &Part, i: usize, x: &[f64]) -> f64 {
        let (s, e) = (m.row_ptr[i] as usize, m.row_ptr[i + 1] as usize);
        let mut v = 0.0;
        for (&a, &c) in m.val[s..e].iter().zip(&m.col[s..e]) {
            v += a as f64 * x[c as usize];
        }
        v
    }

    /// A forward Gauss–Seidel sweep from x = 0: x = (D + L)⁻¹ b.
    fn forward_from_zero(&self, b: &[f64], x: &mut [f64]) {
        for i in 0..b.len() {
            x[i] = (b[i] - Self::row_dot(&self.lo, i, x)) * self.inv_diag[i];
        }
    }

    /// Adds the residual b − A x right after `forward_from_zero`, −U x, row by row
    /// into the aggregates' sums `bc` (Pᵀ r).
    fn restrict_residual_after_forward(&self, x: &[f64], agg: &[u32], bc: &mut [f64]) {
        for (i, &g) in agg.iter().enumerate() {
            bc[g as usize] -= Self::row_dot(&self.up, i, x);
        }
    }

    /// One Gauss–Seidel sweep in row order (forward) or reverse row order.
    fn sweep(&self, b: &[f64], x: &mut [f64], forward: bool) {
        let mut row = |i: usize| {
            let v = b[i] - Self::row_dot(&self.lo, i, x) - Self::row_dot(&self.up, i, x);
            x[i] = v * self.inv_diag[i];
        };
        if forward {
            (0..b.len()).for_each(&mut row);
        } else {
            (0..b.len()).rev().for_each(&mut row);
        }
    }
}

impl Multigrid {
    /// Builds the levels below `a`.
    pub fn setup(&mut self, a: &Csr) {
        // The fine level's split does not wait for the coarse levels: on two threads
        // the two run side by side (neither depends on the other).
        if self.split.is_empty() {
            self.split.push(Split::default());
        }
        let fine = &mut self.split[0];
        let (agg, coarse) = (&mut self.agg, &mut self.coarse);
        rayon::join(|| fine.fill(a), || hierarchy(a, agg, coarse));
        let sizes: Vec<usize> = std::iter::once(a.n)
            .chain(self.coarse.iter().map(|c| c.n))
            .collect();
        let last = self.coarse.last().unwrap_or(a);
        // a level that stopped coarsening while still large (rows with few couplings)
        // is smoothed instead of factored densely
        if last.n <= DENSE_MAX {
            self.chol_n = last.n;
            cholesky(last, &mut self.chol);
        } else {
            self.chol_n = usize::MAX;
            self.chol.clear();
        }
        self.split.resize_with(sizes.len(), Split::default);
        for l in 1..sizes.len() {
            self.split[l].fill(&self.coarse[l - 1]);
        }
        for v in [&mut self.x, &mut self.b, &mut self.r, &mut self.w] {
            v.resize_with(sizes.len(), Vec::new);
            for (level, &n) in v.iter_mut().zip(&sizes) {
                level.clear();
                level.resize(n, 0.0);
            }
        }
    }
}

/// The aggregation maps and coarse matrices below `a`, into `agg` and `coarse` (the
/// buffers of the last setup reused level by level).
fn hierarchy(a: &Csr, agg: &mut Vec<Vec<u32>>, coarse: &mut Vec<Csr>) {
    let mut levels = 0;
    loop {
        if agg.len() <= levels {
            agg.push(Vec::new());
            coarse.push(Csr::default());
        }
        let (done, next) = coarse.split_at_mut(levels);
        let cur = done.last().unwrap_or(a);
        if cur.n <= COARSEST {
            break;
        }
        let nc = aggregate(cur, &mut agg[levels]);
        if nc * 10 > cur.n * 9 {
            break; // coarsening has stalled: this level is the coarsest
        }
        galerkin(cur, &agg[levels], nc, &mut next[0]);
        levels += 1;
    }
    agg.truncate(levels);
    coarse.truncate(levels);
}

/// Dense Cholesky factor (row-major, lower triangle) of a small matrix; a pivot that
/// breaks down falls back to the diagonal entry (keeps the cycle positive definite).
fn cholesky(c: &Csr, l: &mut Vec<f64>) {
    let n = c.n;
    l.clear();
    l.resize(n * n, 0.0);
    for i in 0..n {
        for k in c.row_ptr[i]..c.row_ptr[i + 1] {
            l[i * n + c.col[k] as usize] = c.val[k];
        }
    }
    for j in 0..n {
        let mut d = l[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        let d = if d > 1e-12 * l[j * n + j].abs() {
            d
        } else {
            c.val[c.row_ptr[j]]
        };
        let djj = d.sqrt();
        l[j * n + j] = djj;
        for i in j + 1..n {
            let mut v = l[i * n + j];
            for k in 0..j {
                v -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = v / djj;
        }
    }
}

impl Multigrid {
    fn solve_coarsest(&self, b: &[f64], x: &mut [f64]) {
        let (n, l) = (self.chol_n, &self.chol);
        for i in 0..n {
            let mut v = b[i];
            for k in 0..i {
                v -= l[i * n + k] * x[k];
            }
            x[i] = v / l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut v = x[i];
            for k in i + 1..n {
                v -= l[k * n + i] * x[k];
            }
            x[i] = v / l[i * n + i];
        }
    }

    /// z = one cycle applied to r (for the level-0 matrix given to `setup`).
    pub fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.cycle_on(0, r, z);
    }

    /// One cycle of level l ≥ 1 on its own vectors: x = M⁻¹ b.
    fn cycle(&mut self, l: usize) {
        let b = std::mem::take(&mut self.b[l]);
        let mut x = std::mem::take(&mut self.x[l]);
        self.cycle_on(l, &b, &mut x);
        self.b[l] = b;
        self.x[l] = x;
    }

    /// One cycle of level l: x = M⁻¹ b (x need not be zeroed; the first sweep
    /// overwrites it).
    fn cycle_on(&mut self, l: usize, b: &[f64], x: &mut [f64]) {
        let levels = self.agg.len();
        if l == levels {
            if self.chol_n == usize::MAX {
                let sp = &self.split[l];
                sp.forward_from_zero(b, x);
                sp.sweep(b, x, false);
                for _ in 1..4 {
                    sp.sweep(b, x, true);
                    sp.sweep(b, x, false);
                }
            } else {
                self.solve_coarsest(b, x);
            }
            return;
        }
        self.split[l].forward_from_zero(b, x);
        {
            // restricted residual Pᵀ(b − A x), formed row by row without storing it
            let bc = &mut self.b[l + 1];
            bc.iter_mut().for_each(|v| *v = 0.0);
            self.split[l].restrict_residual_after_forward(x, &self.agg[l], bc);
        }
        self.cycle(l + 1);
        let c = l + 1;
        if c < levels {
            // W-cycle: a second cycle on the residual the first leaves on level c
            // (its right-hand side is not needed after this, so it takes the residual)
            let mut first = std::mem::take(&mut self.w[c]);
            first.copy_from_slice(&self.x[c]);
            self.coarse[c - 1].matvec(&first, &mut self.r[c]);
            for (b, ax) in self.b[c].iter_mut().zip(&self.r[c]) {
                *b -= ax;
            }
            self.cycle(c);
            for (x, x1) in self.x[c].iter_mut().zip(&first) {
                *x += x1;
            }
            self.w[c] = first;
        }
        for (i, &g) in self.agg[l].iter().enumerate() {
            x[i] += OVER * self.x[l + 1][g as usize];
        }
        self.split[l].sweep(b, x, false);
    }
}
