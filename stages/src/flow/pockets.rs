//! Liquid sealed off from every free surface (a pocket under a solid bridge, or a
//! closed mold full of melt) has no pressure level: its block of the PPE is singular.
//! The shrinking pocket cavitates where its pressure is lowest, at its top, so that
//! row is held at p = 0 like a free surface and the rest of the pocket is solved
//! below it; the liquid settles under gravity and leaves the cavity at the pocket's
//! top (design §3, step 4).

use crate::neighbour::components;
use mpscast_pipeline::comm::{from_bytes, to_bytes, Comm};

use crate::solver::ranks::UnknownHalo;
use crate::solver::Csr;

/// The unit vector against gravity (the last axis without gravity).
pub fn unit_up(gravity: &[f64], d: usize) -> [f64; 3] {
    let gn = gravity.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut up = [0.0; 3];
    if gn > 0.0 {
        for a in 0..d {
            up[a] = -gravity[a] / gn;
        }
    } else {
        up[d - 1] = 1.0;
    }
    up
}

/// Groups of rows of the assembled pressure equation, connected over its
/// off-diagonal couplings, of which no row is `anchored` (coupled to a free-surface
/// particle): such a group's block has no pressure level, it is singular. Returns
/// each row's group (its smallest row) or `None` for rows of anchored groups.
pub fn sealed_groups(a: &Csr, anchored: &[bool]) -> Vec<Option<u32>> {
    let (label, first) = components(
        a.n,
        |_| true,
        |i, f| {
            a.col[a.row_ptr[i] + 1..a.row_ptr[i + 1]]
                .iter()
                .for_each(|&q| f(q as usize))
        },
    );
    let mut has_anchor = vec![false; first.len()];
    for (i, &l) in label.iter().enumerate() {
        has_anchor[l as usize] |= anchored[i];
    }
    label
        .iter()
        .map(|&l| (!has_anchor[l as usize]).then(|| first[l as usize] as u32))
        .collect()
}

/// Spreads `value` over the couplings of a system split over ranks: a row takes a
/// neighbour's value when `better(neighbour's, its own)`, within each rank's own
/// rows (`0..owned`) for which `open` holds, from the rows in `queue`; the own rows'
/// values go to the ranks that hold them as ghosts, and again until no rank's change.
#[allow(clippy::too_many_arguments)]
fn spread_over_ranks(
    a: &Csr,
    owned: usize,
    halo: &UnknownHalo,
    comm: &dyn Comm,
    value: &mut [f64],
    mut queue: Vec<usize>,
    open: impl Fn(usize) -> bool,
    better: impl Fn(f64, f64) -> bool,
) {
    let n = a.n;
    loop {
        while let Some(r) = queue.pop() {
            for &q in &a.col[a.row_ptr[r] + 1..a.row_ptr[r + 1]] {
                let q = q as usize;
                if q < owned && open(q) && better(value[r], value[q]) {
                    value[q] = value[r];
                    queue.push(q);
                }
            }
        }
        let before: Vec<f64> = value[owned..].to_vec();
        halo.exchange(comm, value);
        // a ghost's new value carries on into this rank's rows
        queue.extend((owned..n).filter(|&g| value[g] != before[g - owned]));
        if !comm.any(!queue.is_empty()) {
            return;
        }
    }
}

/// [`pocket_tops`] of a system split over ranks: the ids of the rows held at p = 0,
/// ascending, the same on every rank. A sealed group is labelled by its smallest id
/// (the labels spread as the marks do), and its top is chosen over every rank's
/// rows as on one (a liquid row first, then the highest, then the smallest id: a
/// table of one process is in id order).
#[allow(clippy::too_many_arguments)]
pub fn pocket_tops_over_ranks(
    a: &Csr,
    anchored: &[bool],
    owned: usize,
    halo: &UnknownHalo,
    comm: &dyn Comm,
    rows: &[usize],
    ids: &[u32],
    liquid: &[bool],
    pos: &[f64],
    d: usize,
    up: &[f64; 3],
) -> Vec<u32> {
    let n = a.n;
    // 1 on the rows with a path to an anchored row on any rank
    let mut reached: Vec<f64> = (0..n)
        .map(|i| (i < owned && anchored[i]) as u8 as f64)
        .collect();
    let seeds = (0..owned).filter(|&i| anchored[i]).collect();
    spread_over_ranks(
        a,
        owned,
        halo,
        comm,
        &mut reached,
        seeds,
        |_| true,
        |v, w| v > w,
    );
    let sealed = |r: usize| reached[r] == 0.0;
    if !comm.any((0..owned).any(sealed)) {
        return vec![];
    }
    // each sealed group's smallest id
    let mut label: Vec<f64> = (0..n)
        .map(|r| {
            if r < owned && sealed(r) {
                ids[rows[r]] as f64
            } else {
                f64::INFINITY
            }
        })
        .collect();
    halo.exchange(comm, &mut label);
    let seeds = (0..n).filter(|&r| label[r].is_finite()).collect();
    spread_over_ranks(a, owned, halo, comm, &mut label, seeds, sealed, |v, w| {
        v < w
    });
    let height = |i: usize| (0..d).map(|k| up[k] * pos[i * d + k]).sum::<f64>();
    // (label, liquid, height, id) of each rank's best row of each group
    let mut best: std::collections::BTreeMap<u64, (bool, f64, u32)> = Default::default();
    let better = |c: (bool, f64, u32), b: (bool, f64, u32)| {
        (c.0, c.1) > (b.0, b.1) || ((c.0, c.1) == (b.0, b.1) && c.2 < b.2)
    };
    for r in (0..owned).filter(|&r| sealed(r)) {
        let i = rows[r];
        let cand = (liquid[i], height(i), ids[i]);
        let e = best.entry(label[r] as u64).or_insert(cand);
        if better(cand, *e) {
            *e = cand;
        }
    }
    let mine: Vec<f64> = best
        .iter()
        .flat_map(|(&l, &(liq, h, id))| [l as f64, liq as u8 as f64, h, id as f64])
        .collect();
    let mut all: std::collections::BTreeMap<u64, (bool, f64, u32)> = Default::default();
    for part in comm.all_gather(to_bytes(&mine)) {
        for c in from_bytes(&part).chunks_exact(4) {
            let cand = (c[1] != 0.0, c[2], c[3] as u32);
            let e = all.entry(c[0] as u64).or_insert(cand);
            if better(cand, *e) {
                *e = cand;
            }
        }
    }
    let mut tops: Vec<u32> = all.values().map(|b| b.2).collect();
    tops.sort_unstable();
    tops
}

/// The row at which each sealed group is held at p = 0: its highest liquid row
/// (height along `up`), the lower row index on a tie; a group without liquid rows
/// is held at its highest row.
pub fn pocket_tops(
    groups: &[Option<u32>],
    rows: &[usize],
    liquid: &[bool],
    pos: &[f64],
    d: usize,
    up: &[f64; 3],
) -> Vec<usize> {
    let height = |i: usize| (0..d).map(|a| up[a] * pos[i * d + a]).sum::<f64>();
    // per group: (has liquid, height, row) of the best row so far
    let mut best: std::collections::BTreeMap<u32, (bool, f64, usize)> = Default::default();
    for (r, g) in groups.iter().enumerate() {
        let Some(g) = *g else { continue };
        let i = rows[r];
        let cand = (liquid[i], height(i), r);
        best.entry(g)
            .and_modify(|b| {
                if (cand.0, cand.1) > (b.0, b.1) {
                    *b = cand;
                }
            })
            .or_insert(cand);
    }
    best.values().map(|b| b.2).collect()
}

/// Holds each row of `tops` at p = 0: its row becomes the identity and its column is
/// dropped from the other rows (p = 0 is known), so the matrix stays symmetric.
pub fn hold_at_zero(csr: &mut Csr, b: &mut [f64], x: &mut [f64], tops: &[usize]) {
    for &r in tops {
        let (s0, e0) = (csr.row_ptr[r], csr.row_ptr[r + 1]);
        for k in s0 + 1..e0 {
            let q = csr.col[k] as usize;
            for kq in csr.row_ptr[q] + 1..csr.row_ptr[q + 1] {
                if csr.col[kq] as usize == r {
                    csr.val[kq] = 0.0;
                }
            }
        }
        csr.val[s0] = 1.0;
        csr.val[s0 + 1..e0].iter_mut().for_each(|v| *v = 0.0);
        b[r] = 0.0;
        x[r] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric pattern from undirected couplings (values 1, diagonal first).
    fn graph(n: usize, edges: &[(u32, u32)]) -> Csr {
        let mut rows = vec![vec![]; n];
        for &(a, b) in edges {
            rows[a as usize].push(b);
            rows[b as usize].push(a);
        }
        let mut c = Csr::default();
        c.clear(n);
        for (i, r) in rows.iter().enumerate() {
            c.col.push(i as u32);
            c.val.push(1.0);
            for &q in r {
                c.col.push(q);
                c.val.push(-1.0);
            }
            c.row_ptr.push(c.col.len());
        }
        c
    }

    /// Three groups: {0, 3, 5} anchored at 5, {1, 4} and {2, 6, 7} not anchored; each
    /// sealed group is named by its smallest row.
    #[test]
    fn sealed_groups_are_the_unanchored_components_by_smallest_row() {
        let a = graph(8, &[(0, 3), (3, 5), (4, 1), (7, 6), (6, 2)]);
        let mut anchored = vec![false; 8];
        anchored[5] = true;
        let g = sealed_groups(&a, &anchored);
        assert_eq!(
            g,
            vec![
                None,
                Some(1),
                Some(2),
                None,
                Some(1),
                None,
                Some(2),
                Some(2)
            ]
        );
        // all anchored: nothing sealed
        anchored[1] = true;
        anchored[7] = true;
        assert!(sealed_groups(&a, &anchored).iter().all(|x| x.is_none()));
    }
}
