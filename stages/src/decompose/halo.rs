//! A rank's halo: the rows that other ranks own within the chain's reach of one of its
//! own rows, a pair (i, j) reaching as far as c max(r0_i, r0_j) (mixed sizes, design
//! eq. 14). Only rows within c max r0 of a shared side of their box can have a
//! neighbour of another rank, so only those are searched, a block at a time (the
//! search is the flow step's, one grid per spacing class, and its lists of a large
//! case do not fit in memory at once).

use super::Partition;
use crate::neighbour::ClassGrids;

/// What each rank receives: `from[a]` lists (rank b, rows of b in a's halo), b
/// ascending, only the ranks that send a any.
#[derive(Clone, Debug, Default)]
pub struct Halo {
    pub from: Vec<Vec<(u32, usize)>>,
}

impl Halo {
    /// Halo rows of each rank (the sum over its senders).
    pub fn sizes(&self) -> Vec<usize> {
        self.from
            .iter()
            .map(|f| f.iter().map(|(_, n)| n).sum())
            .collect()
    }

    /// Messages a halo refresh takes: one per (receiver, sender) pair.
    pub fn messages(&self) -> usize {
        self.from.iter().map(Vec::len).sum()
    }
}

/// Rows searched at once: bounds the lists held in memory (about 100 pairs a row
/// in 3-D).
const BLOCK: usize = 1 << 18;

/// The pairs of one state within `reach` × max(r0_i, r0_j): the grids are binned
/// once, and each split's halo is found from them.
pub struct HaloSearch<'a> {
    position: &'a [f64],
    dim: usize,
    r0: &'a [f64],
    reach: f64,
    grids: ClassGrids,
}

impl<'a> HaloSearch<'a> {
    /// The search of the rows of flat positions `position` (`dim` per row) with sizes
    /// `r0`, `case_r0` the spacing the classes are counted from.
    pub fn new(position: &'a [f64], dim: usize, r0: &'a [f64], case_r0: f64, reach: f64) -> Self {
        HaloSearch {
            position,
            dim,
            r0,
            reach,
            grids: ClassGrids::build(position, dim, r0, case_r0, reach, None),
        }
    }

    /// The halo of every rank of `part`, a split of the same rows.
    pub fn halo(&self, part: &Partition) -> Halo {
        let (n, d) = (part.rank.len(), self.dim);
        let mut from = vec![vec![]; part.ranks()];
        if part.ranks() == 1 || n == 0 || self.reach <= 0.0 {
            return Halo { from };
        }
        let widest = self.reach * self.r0.iter().cloned().fold(0.0, f64::max);
        let near: Vec<usize> = (0..n)
            .filter(|&i| {
                let x = &self.position[i * d..(i + 1) * d];
                part.regions[part.rank[i] as usize].depth(x) < widest
            })
            .collect();
        // (receiving rank, row) for every row in another rank's halo
        let mut sent: Vec<(u32, u32)> = Vec::new();
        let mut query = vec![false; n];
        for block in near.chunks(BLOCK) {
            for &i in block {
                query[i] = true;
            }
            let nl = self.grids.neighbours(self.position, self.r0, Some(&query));
            for &j in block {
                query[j] = false;
                let owner = part.rank[j];
                let mut to: Vec<u32> = nl
                    .of(j)
                    .iter()
                    .map(|&i| part.rank[i as usize])
                    .filter(|&a| a != owner)
                    .collect();
                to.sort_unstable();
                to.dedup();
                sent.extend(to.into_iter().map(|a| (a, j as u32)));
            }
        }
        sent.sort_unstable();
        sent.dedup();
        for (a, j) in sent {
            let b = part.rank[j as usize];
            let list: &mut Vec<(u32, usize)> = &mut from[a as usize];
            match list.binary_search_by_key(&b, |&(r, _)| r) {
                Ok(k) => list[k].1 += 1,
                Err(k) => list.insert(k, (b, 1)),
            }
        }
        Halo { from }
    }
}
