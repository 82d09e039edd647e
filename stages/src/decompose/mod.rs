//! Domain decomposition for runs spread over ranks: which rank owns each particle
//! ([`Partition`], by recursive coordinate bisection or by slabs), which rows a rank
//! needs copies of (its halo: every row of another rank within the chain's reach,
//! with mixed sizes, of one of its own), and what the chain's halo exchanges cost a
//! step ([`traffic`]): bytes and messages per rank and in all, and global sums.
//!
//! A partition is a pure function of the positions (ties broken by row), so every
//! rank computes the same one, and it tiles the domain with boxes: a particle is
//! owned by the box it lies in, and a particle that leaves its box migrates.

mod bisection;
mod halo;
mod slabs;
pub mod split;
pub mod traffic;

pub use halo::{Halo, HaloSearch};

/// How the particles are split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Recursive coordinate bisection: each box is cut across its longest side at
    /// the particle that splits its ranks' share of the count (or the weight).
    Bisection,
    /// Slabs across the longest side of the whole domain, equal counts (or weights).
    Slabs,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Bisection => "bisection",
            Method::Slabs => "slabs",
        }
    }
}

/// An axis-aligned box of space, `lo[a] ≤ x[a] < hi[a]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Region {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Region {
    pub fn contains(&self, x: &[f64]) -> bool {
        x.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .all(|(&x, (&lo, &hi))| x >= lo && x < hi)
    }

    /// The distance from x to the box (0 inside).
    pub fn distance(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(&x, (&lo, &hi))| (lo - x).max(x - hi).max(0.0).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// The distance from x (inside) to the nearest side that another box shares:
    /// the sides at ±∞ (the domain's outside) do not count.
    pub fn depth(&self, x: &[f64]) -> f64 {
        let mut d = f64::INFINITY;
        for ((&x, &lo), &hi) in x.iter().zip(&self.lo).zip(&self.hi) {
            if lo.is_finite() {
                d = d.min(x - lo);
            }
            if hi.is_finite() {
                d = d.min(hi - x);
            }
        }
        d
    }
}

/// Which rank owns each row, and the box each rank owns (the boxes tile space; the
/// outer sides are at ±∞, so a particle anywhere has an owner).
#[derive(Clone, Debug)]
pub struct Partition {
    pub method: Method,
    pub rank: Vec<u32>,
    pub regions: Vec<Region>,
}

impl Partition {
    /// Splits the rows of flat positions (`dim` per row) over `ranks` ranks, each
    /// rank's share of the rows by count, or by `weight` (a row's cost) if given.
    pub fn new(
        position: &[f64],
        dim: usize,
        ranks: usize,
        method: Method,
        weight: Option<&[f64]>,
    ) -> Self {
        assert!(ranks >= 1 && dim >= 1);
        let n = position.len() / dim;
        let whole = Region {
            lo: vec![f64::NEG_INFINITY; dim],
            hi: vec![f64::INFINITY; dim],
        };
        let rows: Vec<u32> = (0..n as u32).collect();
        let points = Points {
            position,
            dim,
            weight: weight.unwrap_or(&[]),
        };
        let mut rank = vec![0u32; n];
        let mut regions = vec![whole.clone(); ranks];
        let mut out = (&mut rank[..], &mut regions[..]);
        match method {
            Method::Bisection => bisection::split(&points, rows, whole, 0, ranks, &mut out),
            Method::Slabs => slabs::split(&points, rows, whole, ranks, &mut out),
        }
        Partition {
            method,
            rank,
            regions,
        }
    }

    pub fn ranks(&self) -> usize {
        self.regions.len()
    }

    /// Rows owned by each rank.
    pub fn counts(&self) -> Vec<usize> {
        let mut c = vec![0; self.ranks()];
        for &r in &self.rank {
            c[r as usize] += 1;
        }
        c
    }

    /// The sum of `weight(i)` over each rank's rows i.
    pub fn sums_of(&self, weight: impl Fn(usize) -> f64) -> Vec<f64> {
        let mut c = vec![0.0; self.ranks()];
        for (i, &r) in self.rank.iter().enumerate() {
            c[r as usize] += weight(i);
        }
        c
    }

    /// The most rows a rank owns over the mean, less 1 (0: perfectly balanced).
    pub fn imbalance(&self) -> f64 {
        imbalance(&as_f64(&self.counts()))
    }

    /// The rank whose box holds point x (the boxes tile space).
    pub fn owner_of(&self, x: &[f64]) -> u32 {
        self.regions.iter().position(|r| r.contains(x)).unwrap_or(0) as u32
    }

    /// The imbalance of the rows of flat positions `position` (another state: rows
    /// moved, added, removed) with each owned by the box it lies in, by count and by
    /// `weight`: how far the split has drifted since it was made.
    pub fn drift(&self, position: &[f64], dim: usize, weight: &[f64]) -> (f64, f64) {
        let mut count = vec![0.0; self.ranks()];
        let mut work = vec![0.0; self.ranks()];
        for (i, &w) in weight.iter().enumerate() {
            let r = self.owner_of(&position[i * dim..(i + 1) * dim]) as usize;
            count[r] += 1.0;
            work[r] += w;
        }
        (imbalance(&count), imbalance(&work))
    }

    /// The rows of flat positions `position` (the same rows, moved) that lie
    /// outside the box of the rank that owns them: those a step would migrate.
    pub fn leavers(&self, position: &[f64], dim: usize) -> Vec<usize> {
        (0..self.rank.len())
            .filter(|&i| {
                !self.regions[self.rank[i] as usize].contains(&position[i * dim..(i + 1) * dim])
            })
            .collect()
    }
}

/// The largest of `counts` (row counts or sums of weights) over their mean, less 1
/// (0 with none).
pub fn imbalance(counts: &[f64]) -> f64 {
    let total: f64 = counts.iter().sum();
    let most = counts.iter().copied().fold(0.0, f64::max);
    if total > 0.0 {
        most * counts.len() as f64 / total - 1.0
    } else {
        0.0
    }
}

/// The rows to split: their positions, dimension and weights.
pub(super) struct Points<'a> {
    position: &'a [f64],
    dim: usize,
    /// Each row's share of the work (empty: every row weighs 1).
    weight: &'a [f64],
}

impl Points<'_> {
    #[inline]
    fn x(&self, row: u32, a: usize) -> f64 {
        self.position[row as usize * self.dim + a]
    }

    #[inline]
    fn weight(&self, row: u32) -> f64 {
        self.weight.get(row as usize).copied().unwrap_or(1.0)
    }

    /// The index into sorted `rows` at which the weight before it comes nearest
    /// `share` of the rows' total.
    fn index_of_share(&self, rows: &[u32], share: f64) -> usize {
        let total: f64 = rows.iter().map(|&r| self.weight(r)).sum();
        let target = share * total;
        let mut acc = 0.0;
        for (k, &r) in rows.iter().enumerate() {
            let w = self.weight(r);
            if acc + w > target {
                return if target - acc <= acc + w - target {
                    k
                } else {
                    k + 1
                };
            }
            acc += w;
        }
        rows.len()
    }

    /// Sorts rows along axis `a` by (coordinate, row): a total order, so the split is
    /// the same on every rank and for any number of threads.
    fn order_along(&self, rows: &mut [u32], a: usize) {
        rows.sort_unstable_by(|&i, &j| self.x(i, a).total_cmp(&self.x(j, a)).then(i.cmp(&j)));
    }

    /// The index nearest k (the nearer below on a tie) at which the sorted rows'
    /// coordinate along axis a changes, so that a cut there leaves rows of one
    /// coordinate on one side: particles on a lattice plane are owned by one box.
    /// 0 if no coordinate changes.
    fn gap_near(&self, rows: &[u32], k: usize, a: usize) -> usize {
        let n = rows.len();
        let is_gap = |i: usize| i > 0 && i < n && self.x(rows[i - 1], a) < self.x(rows[i], a);
        if k == 0 || k >= n || is_gap(k) {
            return k.min(n);
        }
        for step in 1..n {
            if k >= step && is_gap(k - step) {
                return k - step;
            }
            if k + step < n && is_gap(k + step) {
                return k + step;
            }
        }
        0
    }

    /// The cut between the sorted rows k − 1 and k along axis a: half-way between
    /// them, so both lie strictly on their own side when they differ.
    fn cut_at(&self, rows: &[u32], k: usize, a: usize) -> f64 {
        match (k.checked_sub(1).map(|p| rows[p]), rows.get(k)) {
            (Some(l), Some(&r)) => 0.5 * (self.x(l, a) + self.x(r, a)),
            // every row on one side: the other side's box is empty
            (None, Some(_)) => f64::NEG_INFINITY,
            (Some(_), None) => f64::INFINITY,
            (None, None) => 0.0,
        }
    }

    /// The cut of sorted `rows` along axis a that gives the side below it `share`
    /// of their weight, moved to the nearest gap between lattice planes: its index
    /// and coordinate.
    fn cut(&self, rows: &[u32], share: f64, a: usize) -> (usize, f64) {
        let k = self.gap_near(rows, self.index_of_share(rows, share), a);
        (k, self.cut_at(rows, k, a))
    }

    /// The longest side of the bounding box of `rows` (the first of equal sides).
    fn longest_axis(&self, rows: &[u32]) -> usize {
        let mut lo = vec![f64::INFINITY; self.dim];
        let mut hi = vec![f64::NEG_INFINITY; self.dim];
        for &r in rows {
            for a in 0..self.dim {
                lo[a] = lo[a].min(self.x(r, a));
                hi[a] = hi[a].max(self.x(r, a));
            }
        }
        (0..self.dim).fold(0, |best, a| {
            if hi[a] - lo[a] > hi[best] - lo[best] {
                a
            } else {
                best
            }
        })
    }
}

/// Which rank owns each row, and each rank's box: what a split writes.
pub(super) type Out<'a> = (&'a mut [u32], &'a mut [Region]);

pub(super) fn as_f64(counts: &[usize]) -> Vec<f64> {
    counts.iter().map(|&c| c as f64).collect()
}

#[cfg(test)]
mod tests;
