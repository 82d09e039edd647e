//! Neighbours of particles of several spacings (regions at r0 × 2^k, design eq. 14).
//! A pair has a weight when r < c_k max(r0_i, r0_j), so one grid with cells of the
//! largest radius hands every fine row the candidates of the coarse radius, nearly all
//! of them out of its reach (64 times the cells' volume at 1:4 in 3-D). Here each
//! spacing class ([`crate::kernel::spacing_class`]) is binned on its own grid, with
//! cells of its own largest radius, and a row looks in each class's grid out to
//! c_k max(R_own, R_class): one ring of cells in a coarser class's grid, ⌈R_own/R⌉
//! rings in a finer one's. Each pair is tested with its own reach, so the lists hold
//! exactly the pairs of non-zero weight, symmetric (j in i's list when i is in j's).
//!
//! A row's list is its neighbours class by class (finest first), each class's in its
//! grid's cell order: the same for any number of threads.

use super::cell_list::lists_by_blocks;
use super::{CellList, Grid, NeighbourList};
use crate::kernel::spacing_class;

/// The square of a pair's reach over spacing classes, c_k max(r0_i, r0_j) + `skin`:
/// the one test of the class search and of candidates filtered at the same reach.
#[inline]
pub(super) fn pair_reach2(ratio: f64, r0_i: f64, r0_j: f64, skin: f64) -> f64 {
    let e = ratio * r0_i.max(r0_j) + skin;
    e * e
}

/// One grid per spacing class of the rows.
pub struct ClassGrids {
    dim: usize,
    /// c_k: a particle's reach is c_k r0.
    ratio: f64,
    /// Per class, finest first: its largest r0 and the grid of its rows.
    classes: Vec<(f64, CellList)>,
    /// δ added to every pair's reach (0 but for candidates kept with a skin).
    skin: f64,
    /// Each row's index into `classes` (`u8::MAX` for a row not binned).
    class_of: Vec<u8>,
}

impl ClassGrids {
    /// The spacing classes of `r0` (one per row; only the rows with `include`, if
    /// given) on the case's spacing `case_r0`, in ascending order.
    pub fn classes_of(r0: &[f64], case_r0: f64, include: Option<&[bool]>) -> Vec<i32> {
        // a case has a handful of spacings: a short list, not a sort of every row
        let mut c: Vec<i32> = Vec::new();
        let mut last = f64::NAN;
        for (i, &r) in r0.iter().enumerate() {
            if r == last || include.is_some_and(|f| !f[i]) {
                continue;
            }
            last = r;
            let k = spacing_class(r, case_r0);
            if let Err(at) = c.binary_search(&k) {
                c.insert(at, k);
            }
        }
        c
    }

    /// Bins the rows of flat positions (`dim` per row) for which `include` is true
    /// (all if None) by spacing class, each class's cells as wide as c_k times its
    /// largest r0.
    pub fn build(
        position: &[f64],
        dim: usize,
        r0: &[f64],
        case_r0: f64,
        ratio: f64,
        include: Option<&[bool]>,
    ) -> Self {
        Self::build_with_skin(position, dim, r0, case_r0, ratio, 0.0, include)
    }

    /// [`ClassGrids::build`] for pairs within c_k max(r0_i, r0_j) + `skin` (cells as
    /// much wider).
    pub fn build_with_skin(
        position: &[f64],
        dim: usize,
        r0: &[f64],
        case_r0: f64,
        ratio: f64,
        skin: f64,
        include: Option<&[bool]>,
    ) -> Self {
        let ids = Self::classes_of(r0, case_r0, include);
        let class_of: Vec<u8> = r0
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                if include.is_some_and(|f| !f[i]) {
                    return u8::MAX;
                }
                ids.binary_search(&spacing_class(r, case_r0))
                    .expect("a listed class") as u8
            })
            .collect();
        let classes = (0..ids.len())
            .map(|c| {
                let member: Vec<bool> = class_of.iter().map(|&k| k as usize == c).collect();
                let largest = r0
                    .iter()
                    .zip(&member)
                    .filter(|(_, &m)| m)
                    .fold(0.0f64, |a, (&r, _)| a.max(r));
                let grid = CellList::build(position, dim, ratio * largest + skin, Some(&member));
                (largest, grid)
            })
            .collect();
        ClassGrids {
            dim,
            ratio,
            classes,
            skin,
            class_of,
        }
    }

    /// Each class's grid with its cells' radius: what the lists' order depends on.
    pub fn key(&self) -> Vec<(Grid, f64)> {
        self.classes
            .iter()
            .map(|(r, g)| (g.grid(), self.ratio * r + self.skin))
            .collect()
    }

    /// The neighbour lists of the rows with `query[i]` (all rows if None): every binned
    /// j ≠ i with |r_j − r_i| < c_k max(r0_i, r0_j). `position` and `r0` must be those
    /// the grids were built from; a row queried that was not binned looks out to its
    /// own reach.
    pub fn neighbours(
        &self,
        position: &[f64],
        r0: &[f64],
        query: Option<&[bool]>,
    ) -> NeighbourList {
        match self.dim {
            1 => self.neighbours_d::<1>(position, r0, query),
            2 => self.neighbours_d::<2>(position, r0, query),
            3 => self.neighbours_d::<3>(position, r0, query),
            d => panic!("dimension {d}"),
        }
    }

    fn neighbours_d<const D: usize>(
        &self,
        position: &[f64],
        r0: &[f64],
        query: Option<&[bool]>,
    ) -> NeighbourList {
        let n = position.len() / D;
        lists_by_blocks(
            n,
            query,
            |_| 16,
            |i, idx| {
                let pi: [f64; D] = position[i * D..(i + 1) * D].try_into().unwrap();
                let own = match self.class_of[i] {
                    u8::MAX => r0[i],
                    c => self.classes[c as usize].0,
                };
                for (largest, grid) in &self.classes {
                    // rings of this class's cells within the row's widest reach
                    let cell = self.ratio * largest + self.skin;
                    let m = ((self.ratio * own.max(*largest) + self.skin) / cell).ceil() as usize;
                    grid.for_candidates_within::<D>(&pi, m, |j, pj| {
                        let mut r2 = 0.0;
                        for a in 0..D {
                            let x = pj[a] - pi[a];
                            r2 += x * x;
                        }
                        let lim = pair_reach2(self.ratio, r0[i], r0[j as usize], self.skin);
                        if r2 < lim && j as usize != i {
                            idx.push(j);
                        }
                    });
                }
            },
        )
    }
}

/// A search over one grid with cells of the search radius (one spacing), or over
/// one grid per spacing class.
pub enum PairSearch<G> {
    Grid(G, f64),
    Classes(ClassGrids),
}

impl<G: std::ops::Deref<Target = CellList>> PairSearch<G> {
    /// What the lists' order depends on: the grids and their radii.
    pub fn key(&self) -> Vec<(Grid, f64)> {
        match self {
            PairSearch::Grid(g, r) => vec![(g.grid(), *r)],
            PairSearch::Classes(c) => c.key(),
        }
    }

    /// The lists of the rows with `query` (all if None): with one grid, every pair
    /// within its radius; with classes, every pair of non-zero weight.
    pub fn neighbours(
        &self,
        position: &[f64],
        r0: &[f64],
        query: Option<&[bool]>,
    ) -> NeighbourList {
        match self {
            PairSearch::Grid(g, r) => g.neighbours(position, *r, query),
            PairSearch::Classes(c) => c.neighbours(position, r0, query),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A jittered 3-D cloud of three spacings (1, 2 and 4 × r0, sizes off their class
    /// by a few per cent as shrinkage leaves them): the lists are the brute-force
    /// pairs r < c_k max(r0_i, r0_j), and symmetric.
    #[test]
    fn matches_brute_force_over_mixed_sizes() {
        let mut s = 987654321u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let (n, r0, ratio) = (900, 0.01, 3.1);
        let mut pos = vec![];
        let mut size = vec![];
        for i in 0..n {
            for _ in 0..3 {
                pos.push(0.3 * rnd());
            }
            size.push(r0 * [1.0, 2.0, 4.0][i % 3] * (0.97 + 0.05 * rnd()));
        }
        let g = ClassGrids::build(&pos, 3, &size, r0, ratio, None);
        assert_eq!(g.key().len(), 3);
        let nl = g.neighbours(&pos, &size, None);
        for i in 0..n {
            let mut want: Vec<u32> = (0..n)
                .filter(|&j| {
                    let r2: f64 = (0..3)
                        .map(|a| (pos[j * 3 + a] - pos[i * 3 + a]).powi(2))
                        .sum();
                    let r = ratio * size[i].max(size[j]);
                    j != i && r2 < r * r
                })
                .map(|j| j as u32)
                .collect();
            let mut got = nl.of(i).to_vec();
            want.sort();
            got.sort();
            assert_eq!(got, want, "row {i}");
            for &j in nl.of(i) {
                assert!(nl.of(j as usize).contains(&(i as u32)), "{i}–{j} one way");
            }
        }
        // a query of some rows gives those rows' lists unchanged
        let q: Vec<bool> = (0..n).map(|i| i % 5 == 0).collect();
        let part = g.neighbours(&pos, &size, Some(&q));
        for i in 0..n {
            let want: &[u32] = if q[i] { nl.of(i) } else { &[] };
            assert_eq!(part.of(i), want, "row {i}");
        }
    }
}
