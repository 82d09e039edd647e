//! Cell-linked list with cell size ≥ the search radius (design §2).

use rayon::prelude::*;

/// Particles binned into cubic cells of side `h`.
#[derive(Clone, Debug, Default)]
pub struct CellList {
    dim: usize,
    h: f64,
    origin: [f64; 3],
    cells: [usize; 3],
    /// `start[c]..start[c + 1]` indexes `sorted` for cell c.
    start: Vec<usize>,
    /// Rows sorted by cell, ascending row within a cell.
    sorted: Vec<u32>,
    /// Their positions in the same order (`dim` per entry): the distance tests read
    /// candidates from here, one contiguous run per row of cells, instead of
    /// gathering them from the particle table.
    sorted_pos: Vec<f64>,
}

/// Neighbours of each row within a radius: `index[start[i]..start[i + 1]]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeighbourList {
    pub start: Vec<usize>,
    pub index: Vec<u32>,
}

/// `out`, the entries of rows `start[i]..start[i + 1]` (CSR row offsets), cut into
/// blocks of `rows` rows: each block's row range with its part of `out`.
pub fn row_blocks<'a, T>(
    start: &[usize],
    out: &'a mut [T],
    rows: usize,
) -> Vec<(std::ops::Range<usize>, &'a mut [T])> {
    let n = start.len().saturating_sub(1);
    let mut rest = out;
    (0..n.div_ceil(rows))
        .map(|b| {
            let r = b * rows..((b + 1) * rows).min(n);
            let (head, tail) =
                std::mem::take(&mut rest).split_at_mut(start[r.end] - start[r.start]);
            rest = tail;
            (r, head)
        })
        .collect()
}

/// The lists of the rows with `query[i]` (all of the `n` rows if None), row i's
/// entries pushed by `row(i, out)`; `room(i)` is what to reserve for row i (at least
/// its entries, when known, so that a block's buffer is never grown and copied).
/// Rows go in blocks, one allocation per block, not per row; the blocks are joined in
/// order, so the lists do not depend on the thread count.
pub(super) fn lists_by_blocks(
    n: usize,
    query: Option<&[bool]>,
    room: impl Fn(usize) -> usize + Sync,
    row: impl Fn(usize, &mut Vec<u32>) + Sync,
) -> NeighbourList {
    const BLOCK: usize = 256;
    let blocks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let rows = b * BLOCK..((b + 1) * BLOCK).min(n);
            let mut idx = Vec::with_capacity(rows.clone().map(&room).sum());
            let mut counts = Vec::with_capacity(rows.len());
            for i in rows {
                let before = idx.len();
                if query.is_none_or(|q| q[i]) {
                    row(i, &mut idx);
                }
                counts.push((idx.len() - before) as u32);
            }
            (idx, counts)
        })
        .collect();
    NeighbourList::from_blocks(blocks.iter().map(|(idx, c)| (&idx[..], &c[..])))
}

impl NeighbourList {
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.index[self.start[i]..self.start[i + 1]]
    }
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Total number of (i, j) entries.
    pub fn pairs(&self) -> usize {
        self.index.len()
    }

    /// `out`, one value per entry in list order, cut into blocks of `rows` rows: each
    /// block's row range with its part of `out`, for filling per-pair data in
    /// parallel without a job per row.
    pub fn pair_blocks<'a, T>(
        &self,
        out: &'a mut [T],
        rows: usize,
    ) -> Vec<(std::ops::Range<usize>, &'a mut [T])> {
        assert_eq!(out.len(), self.pairs(), "one value per entry");
        row_blocks(&self.start, out, rows)
    }

    /// The list of consecutive blocks of rows, each given as its entries and the
    /// entry count of each of its rows, joined in order.
    pub fn from_blocks<'a>(
        blocks: impl IntoIterator<Item = (&'a [u32], &'a [u32])> + Clone,
    ) -> Self {
        // sized once: the entries are copied once, not again as the list grows
        let (rows, entries) = blocks
            .clone()
            .into_iter()
            .fold((0, 0), |(r, e), (i, c)| (r + c.len(), e + i.len()));
        let mut l = NeighbourList {
            start: Vec::with_capacity(rows + 1),
            index: Vec::with_capacity(entries),
        };
        l.start.push(0);
        for (index, counts) in blocks {
            for &c in counts {
                l.start.push(l.start.last().unwrap() + c as usize);
            }
            l.index.extend_from_slice(index);
        }
        l
    }

    /// Row by row, the entries of `self` then those of `other` (same row count).
    pub fn merge(&self, other: &NeighbourList) -> NeighbourList {
        let n = self.len();
        debug_assert_eq!(n, other.len());
        let mut start = Vec::with_capacity(n + 1);
        let mut index = Vec::with_capacity(self.pairs() + other.pairs());
        start.push(0);
        for i in 0..n {
            index.extend_from_slice(self.of(i));
            index.extend_from_slice(other.of(i));
            start.push(index.len());
        }
        NeighbourList { start, index }
    }
}

/// The cells a list was binned into: two lists with the same grid give every row
/// its neighbours in the same order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub h: f64,
    pub origin: [f64; 3],
    pub cells: [usize; 3],
}

impl CellList {
    /// Bins the rows of flat positions (`dim` per row) for which `include` is true
    /// (all rows if None) into cells of side `h`.
    pub fn build(position: &[f64], dim: usize, h: f64, include: Option<&[bool]>) -> Self {
        assert!(h > 0.0);
        let n = position.len() / dim;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for i in 0..n {
            if include.is_some_and(|f| !f[i]) {
                continue;
            }
            for a in 0..dim {
                lo[a] = lo[a].min(position[i * dim + a]);
                hi[a] = hi[a].max(position[i * dim + a]);
            }
        }
        // A particle flung far away (a run going unstable) must not make the grid
        // huge: past a few cells per particle the cells grow instead. Larger cells
        // still find every pair (they only add candidates), so results stay right.
        let limit = (8 * n).max(1 << 16) as f64;
        let mut count = 1.0f64;
        let mut widest = 0.0f64;
        for a in 0..dim {
            if lo[a].is_finite() {
                count *= ((hi[a] - lo[a]) / h + 2.0).max(1.0);
                widest = widest.max(hi[a] - lo[a] + h);
            }
        }
        let h = if count > limit {
            h.max(widest / limit.powf(1.0 / dim as f64))
        } else {
            h
        };
        let mut cells = [1usize; 3];
        let mut origin = [0.0; 3];
        for a in 0..dim {
            if lo[a].is_finite() {
                origin[a] = lo[a] - 0.5 * h;
                cells[a] = (((hi[a] - origin[a]) / h).floor() as usize + 1).max(1);
            }
        }
        let ncell = cells[0] * cells[1] * cells[2];
        let cell_of: Vec<usize> = (0..n)
            .into_par_iter()
            .map(|i| {
                if include.is_some_and(|f| !f[i]) {
                    return usize::MAX;
                }
                let mut c = 0;
                for a in (0..dim).rev() {
                    // ≥ 0 (the origin is below every binned row), so truncation
                    // is the floor, without a call to the software floor
                    let k = ((position[i * dim + a] - origin[a]) / h) as usize;
                    c = c * cells[a] + k.min(cells[a] - 1);
                }
                c
            })
            .collect();
        // counting sort by cell
        let mut start = vec![0usize; ncell + 1];
        for &c in &cell_of {
            if c != usize::MAX {
                start[c + 1] += 1;
            }
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; start[ncell]];
        for (i, &c) in cell_of.iter().enumerate() {
            if c != usize::MAX {
                sorted[fill[c]] = i as u32;
                fill[c] += 1;
            }
        }
        let mut sorted_pos = Vec::with_capacity(sorted.len() * dim);
        for &i in &sorted {
            sorted_pos.extend_from_slice(&position[i as usize * dim..(i as usize + 1) * dim]);
        }
        CellList {
            dim,
            h,
            origin,
            cells,
            start,
            sorted,
            sorted_pos,
        }
    }

    pub fn grid(&self) -> Grid {
        Grid {
            h: self.h,
            origin: self.origin,
            cells: self.cells,
        }
    }

    /// Calls `f(j)` for every binned row j in the cells around point `p`
    /// (candidates; the caller tests the distance).
    #[inline]
    pub fn for_candidates(&self, p: &[f64], mut f: impl FnMut(usize)) {
        let mut run = |s: usize, e: usize| self.sorted[s..e].iter().for_each(|&j| f(j as usize));
        match self.dim {
            1 => self.for_runs::<1>(&[p[0]], &mut run),
            2 => self.for_runs::<2>(&[p[0], p[1]], &mut run),
            3 => self.for_runs::<3>(&[p[0], p[1], p[2]], &mut run),
            d => panic!("dimension {d}"),
        }
    }

    /// Neighbour lists of the rows with `query[i]` (all rows if None): binned rows j ≠ i
    /// with |r_j − r_i| < radius (radius ≤ h). `position` must be the positions the
    /// list was built from. Each row's neighbours come in cell order (z, y, x
    /// ascending), ascending row within a cell.
    pub fn neighbours(
        &self,
        position: &[f64],
        radius: f64,
        query: Option<&[bool]>,
    ) -> NeighbourList {
        assert!(
            radius <= self.h * (1.0 + 1e-12),
            "search radius exceeds the cell size"
        );
        match self.dim {
            1 => self.neighbours_d::<1>(position, radius, query),
            2 => self.neighbours_d::<2>(position, radius, query),
            3 => self.neighbours_d::<3>(position, radius, query),
            d => panic!("dimension {d}"),
        }
    }

    fn neighbours_d<const D: usize>(
        &self,
        position: &[f64],
        radius: f64,
        query: Option<&[bool]>,
    ) -> NeighbourList {
        let n = position.len() / D;
        let r2max = radius * radius;
        lists_by_blocks(
            n,
            query,
            |_| 16,
            |i, idx| {
                let pi: [f64; D] = position[i * D..(i + 1) * D].try_into().unwrap();
                self.for_runs::<D>(&pi, |s, e| {
                    let cand = self.sorted[s..e]
                        .iter()
                        .zip(self.sorted_pos[s * D..e * D].chunks_exact(D));
                    // A branch on the test, not a write of every candidate with only the
                    // neighbours kept: on particles near their lattice (a still melt) the
                    // branch predicts well, and the branchless loop was slower there
                    // (README, Speed)
                    for (&j, pj) in cand {
                        let mut r2 = 0.0;
                        for a in 0..D {
                            let x = pj[a] - pi[a];
                            r2 += x * x;
                        }
                        if r2 < r2max && j as usize != i {
                            idx.push(j);
                        }
                    }
                });
            },
        )
    }

    /// Calls `f(s, e)` for the runs `sorted[s..e]` of the cells around `p`: the cells
    /// x − 1 ..= x + 1 of one (y, z) row are consecutive, so each row is one run.
    #[inline]
    fn for_runs<const D: usize>(&self, p: &[f64; D], f: impl FnMut(usize, usize)) {
        self.for_runs_within::<D>(p, 1, f)
    }

    /// Calls `f(j, p_j)` for every binned row j in the cells within `m` cells of
    /// point `p` (`m` = ⌈radius / h⌉ finds every row within `radius`), cell by cell
    /// in the list's order.
    #[inline]
    pub fn for_candidates_within<const D: usize>(
        &self,
        p: &[f64; D],
        m: usize,
        mut f: impl FnMut(u32, &[f64]),
    ) {
        self.for_runs_within::<D>(p, m as i64, |s, e| {
            for (&j, pj) in self.sorted[s..e]
                .iter()
                .zip(self.sorted_pos[s * D..e * D].chunks_exact(D))
            {
                f(j, pj);
            }
        });
    }

    /// [`Self::for_runs`] over the cells x − m ..= x + m of each (y, z) row within m.
    #[inline]
    fn for_runs_within<const D: usize>(
        &self,
        p: &[f64; D],
        m: i64,
        mut f: impl FnMut(usize, usize),
    ) {
        let mut k = [0i64; 3];
        for a in 0..D {
            // the floor, by truncation corrected below zero (a query point may lie
            // outside the binned rows' box); a point far outside (a particle flung
            // off) is clamped to just beyond the grid, where it has no cells
            let q = ((p[a] - self.origin[a]) / self.h)
                .clamp(-1.0 - m as f64, self.cells[a] as f64 + 1.0 + m as f64);
            let t = q as i64;
            k[a] = t - ((t as f64) > q) as i64;
        }
        let range = |a: usize| {
            if a < D {
                (k[a] - m).max(0)..=(k[a] + m).min(self.cells[a] as i64 - 1)
            } else {
                0..=0
            }
        };
        let xr = range(0);
        if xr.is_empty() {
            return;
        }
        let (x0, x1) = (*xr.start() as usize, *xr.end() as usize);
        for z in range(2) {
            for y in range(1) {
                let row = (z as usize * self.cells[1] + y as usize) * self.cells[0];
                f(self.start[row + x0], self.start[row + x1 + 1]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One particle a million kilometres off: the grid stays small, the pairs right.
    #[test]
    fn a_far_particle_does_not_blow_up_the_grid() {
        let mut pos = vec![0.0, 0.0, 0.1, 0.0, 0.0, 0.1, 1e9, 1e9];
        let cl = CellList::build(&pos, 2, 0.15, None);
        assert!(cl.start.len() < 100_000, "{} cells", cl.start.len());
        let nl = cl.neighbours(&pos, 0.15, None);
        assert_eq!(nl.of(0).len(), 2);
        assert!(nl.of(3).is_empty());
        pos[6] = 0.05;
        pos[7] = 0.05;
        let nl = CellList::build(&pos, 2, 0.15, None).neighbours(&pos, 0.15, None);
        assert_eq!(nl.of(3).len(), 3);
    }

    #[test]
    fn matches_brute_force() {
        // a jittered 3-D cloud
        let mut pos = vec![];
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..600 {
            for _ in 0..3 {
                pos.push(rnd());
            }
        }
        let r = 0.17;
        let cl = CellList::build(&pos, 3, r, None);
        let nl = cl.neighbours(&pos, r, None);
        for i in 0..600 {
            let mut want: Vec<u32> = (0..600)
                .filter(|&j| {
                    j != i
                        && (0..3)
                            .map(|a| (pos[j * 3 + a] - pos[i * 3 + a]).powi(2))
                            .sum::<f64>()
                            < r * r
                })
                .map(|j| j as u32)
                .collect();
            let mut got = nl.of(i).to_vec();
            want.sort();
            got.sort();
            assert_eq!(got, want, "row {i}");
        }
    }
}
