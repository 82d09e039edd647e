//! Open gaps in the metal do not conduct (`thermal_step: {insulating_gaps: true}`,
//! design §4, eq. (8)). The kernel of eq. (8) reaches about two spacings, so a liquid
//! surface that has pulled away from the solid above it (the top of a shrinking
//! pocket, a cavity's floor) would go on freezing onto that solid through the empty
//! space, and the pores left behind it would keep their heat flow. A real gap of
//! that size passes only the heat of its gas.
//!
//! So the pair geometry of two metal particles more than [`APART`] r̄ apart,
//! r̄ = (r0_i + r0_j)/2, is set to 0 when no other metal particle lies within
//! ρ_d r̄ of their midpoint. ρ_d is the covering radius of the square (cubic)
//! lattice, √d/2, plus [`MARGIN`]: the farthest a point of a lattice of the metal's
//! spacing is from its nearest particle. The space between the two is then not
//! filled by metal packed as the lattice is. The midpoint of a lattice pair 2 r0
//! apart holds a particle; that of a diagonal pair (√2 r0) lies √2/2 r0 from two
//! others, and that of a cube's diagonal (√3 r0) √3/2 r0 from six. So on a lattice
//! every pair keeps its geometry, and the validation cases give the same bits with
//! it or without it.
//!
//! The test depends only on the pair's positions, sizes and kinds, and it is the
//! same for (i, j) as for (j, i). So Q_ij = −Q_ji still holds to the bit.

use rayon::prelude::*;

use mpscast_pipeline::ParticleTable;

use crate::neighbour::NeighbourList;
use crate::operators::separation;

/// Pairs closer than this (in r̄) touch: they always conduct.
pub const APART: f64 = 1.2;
/// How far past the lattice's covering radius a particle still fills a midpoint,
/// relative: a lattice pair's midpoint lies on that radius, and a solid frozen a
/// fraction of a per cent off its site must keep its pairs.
pub const MARGIN: f64 = 0.01;

/// The longest conduction kernel (re_laplacian / r0) the midpoint test holds for. A
/// pair across an empty row is 2 spacings across it, its midpoint in the row; a pair
/// 3 spacings across has its midpoint in the metal on one side. Across half a row,
/// the pairs whose midpoint lies in the metal are 2.5 spacings long.
pub const MAX_RATIO: f64 = 2.5;

/// ρ_d r̄: a metal particle nearer than this to a pair's midpoint fills it.
fn filled_radius(d: usize, rbar: f64) -> f64 {
    0.5 * (d as f64).sqrt() * (1.0 + MARGIN) * rbar
}

/// The shortest conduction kernel (re_laplacian / r0) the test is symmetric for in
/// `d` dimensions: a particle that fills a pair's midpoint lies within r_ij/2 + ρ_d r̄
/// of either end, so both ends' lists hold it while that is under the kernel's
/// reach, 2 ρ_d r̄ for the longest pairs, with 5 % for the sizes shrinkage changes.
pub fn min_ratio(d: usize) -> f64 {
    2.0 * filled_radius(d, 1.0) * 1.05
}

/// Sets to 0 the geometry `geom` (one value per entry of `nl`) of each metal pair
/// across an open gap. Every third particle that can fill a pair's midpoint is in
/// the row's own list: it lies within r_ij/2 + ρ_d r̄ of i, inside the kernel's reach
/// for kernels from [`min_ratio`] to [`MAX_RATIO`].
pub fn insulate_open_gaps(t: &ParticleTable, nl: &NeighbourList, geom: &mut [f64], block: usize) {
    let d = t.dim;
    let x = &t.position;
    let metal = |k: usize| t.kind[k].is_metal();
    nl.pair_blocks(geom, block)
        .into_par_iter()
        .for_each(|(rows, g)| {
            let base = nl.start[rows.start];
            for i in rows.filter(|&i| metal(i)) {
                for (e, &j) in (nl.start[i]..).zip(nl.of(i)) {
                    let j = j as usize;
                    if !metal(j) || g[e - base] == 0.0 {
                        continue;
                    }
                    let rbar = 0.5 * (t.r0[i] + t.r0[j]);
                    if separation(x, d, i, j).1 <= (APART * rbar).powi(2) {
                        continue;
                    }
                    // 0.5 (x_i + x_j): the same bits from either end
                    let mid = |a: usize| 0.5 * (x[i * d + a] + x[j * d + a]);
                    let reach2 = filled_radius(d, rbar).powi(2);
                    let filled = nl.of(i).iter().any(|&k| {
                        let k = k as usize;
                        k != j
                            && metal(k)
                            && (0..d).map(|a| (x[k * d + a] - mid(a)).powi(2)).sum::<f64>() < reach2
                    });
                    if !filled {
                        g[e - base] = 0.0;
                    }
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::CellList;
    use mpscast_pipeline::Kind;

    /// Liquid metal on the lattice of spacing `s` at the sites `keep` of an n^d block.
    fn block(d: usize, n: usize, s: f64, keep: impl Fn(&[usize]) -> bool) -> ParticleTable {
        let mut t = ParticleTable::new(d);
        for c in 0..n.pow(d as u32) {
            let idx: Vec<usize> = (0..d).map(|a| (c / n.pow(a as u32)) % n).collect();
            if !keep(&idx) {
                continue;
            }
            let x = idx.iter().map(|&k| (k as f64 + 0.5) * s).collect();
            t.push(crate::thermal::lattice_particle(
                Kind::Liquid,
                x,
                s,
                7000.0,
                500.0,
            ));
        }
        t
    }

    /// The pairs of `t` within `c` spacings, with geometry 1 each, and which of them
    /// the rule cuts.
    fn cut(t: &ParticleTable, c: f64) -> (NeighbourList, Vec<f64>) {
        let h = c * t.r0[0];
        let nl = CellList::build(&t.position, t.dim, h, None).neighbours(&t.position, h, None);
        let mut geom = vec![1.0; nl.pairs()];
        insulate_open_gaps(t, &nl, &mut geom, 64);
        (nl, geom)
    }

    /// A full square or cubic lattice keeps every pair, at the PND and Laplacian
    /// radii of the cases (2.1 and 3.1 spacings).
    #[test]
    fn a_lattice_keeps_every_pair() {
        for (d, n) in [(2usize, 9usize), (3, 6)] {
            for c in [2.1, 3.1] {
                let t = block(d, n, 0.001, |_| true);
                let (nl, geom) = cut(&t, c);
                assert!(nl.pairs() > 0);
                assert!(geom.iter().all(|&g| g == 1.0), "d = {d}, c = {c}");
            }
        }
    }

    /// Two blocks with an empty row between them (y index 4 of 0..9): every pair
    /// across the row is cut, from both ends, and every pair within a block is kept.
    /// With the upper block lowered by 0.9 r0 the gap is 0.1 r0: the pairs across it
    /// that touch (1.1 r0) are kept, the diagonal ones (whose midpoints lie 0.74 r0
    /// from the nearest other particle) cut.
    #[test]
    fn an_empty_row_cuts_the_pairs_across_it_from_both_ends() {
        let s = 0.001;
        for shift in [0.0, 0.9] {
            let mut t = block(2, 9, s, |k| k[1] != 4);
            for i in 0..t.len() {
                if t.position[2 * i + 1] > 4.0 * s {
                    t.position[2 * i + 1] -= shift * s;
                }
            }
            let (nl, geom) = cut(&t, 2.1);
            let upper = |i: usize| t.position[2 * i + 1] > 4.0 * s;
            let (mut cut_across, mut kept_across) = (0, 0);
            for i in 0..t.len() {
                for (e, &j) in (nl.start[i]..).zip(nl.of(i)) {
                    let j = j as usize;
                    let back =
                        nl.start[j] + nl.of(j).iter().position(|&k| k as usize == i).unwrap();
                    assert_eq!(geom[e], geom[back], "pair ({i}, {j}) is not symmetric");
                    if upper(i) == upper(j) {
                        assert_eq!(geom[e], 1.0, "pair ({i}, {j}) within a block");
                        continue;
                    }
                    let dx = (t.position[2 * j] - t.position[2 * i]).abs();
                    let touching = dx < 0.5 * s && shift > 0.0;
                    assert_eq!(
                        geom[e],
                        if touching { 1.0 } else { 0.0 },
                        "pair ({i}, {j}), shift {shift}"
                    );
                    if touching {
                        kept_across += 1;
                    } else {
                        cut_across += 1;
                    }
                }
            }
            assert!(cut_across > 0);
            assert_eq!(kept_across > 0, shift > 0.0);
        }
    }
}
