//! Candidate lists with a skin, kept from step to step (Verlet 1967): every pair
//! within its reach plus a skin δ at the positions of the last build, each row's
//! candidates in ascending row order. While no particle has moved δ/2 since the
//! build (and no reach has grown by what is left of δ), a pair within reach now was
//! a candidate then, so the lists of a step are the candidates filtered at its
//! positions: the same pairs as a search of the step's own grid, in ascending row
//! order. That order does not depend on when the candidates were built, so a run
//! resumed from a checkpoint (which rebuilds them) and a run with any thread count
//! give the same lists, and the same bits.
//!
//! A slow melt moves a fraction of a per cent of r0 a step: one build serves
//! hundreds of steps, and a step's search costs one pass over lists about half as
//! long as the candidates of the cells around each row.
//!
//! A splashing flow has a few particles that move far while the rest stay within the
//! skin. A pair of two particles that have each moved less than (δ − growth)/2 is
//! still among the candidates, so only the pairs of the others (the movers) are in
//! doubt: while the movers are few, their pairs are searched afresh at the step's
//! positions and merged into the filtered lists (a patch), instead of building every
//! candidate again. The lists are the same pairs in the same ascending order either
//! way.

use super::cell_list::lists_by_blocks;
use super::classes::pair_reach2;
use super::{CellList, ClassGrids, NeighbourList};
use crate::operators::separation;

/// A pair's reach: one radius for every pair (one spacing), or c_k max(r0_i, r0_j).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reach {
    Radius(f64),
    Classes { case_r0: f64, ratio: f64 },
}

/// The share of the binned rows above which movers are not patched: the candidates
/// are built again. A patch costs a grid of the step's positions and a search per
/// mover; a build, a search per row and a sort of every list.
const PATCH_SHARE: f64 = 0.25;

/// What a stage keeps in its scratch: the candidates of its last build, the patch of
/// its last call when that call had movers, and how many times it built and patched
/// since the process started the run.
#[derive(Default)]
pub struct KeptCandidates {
    verlet: Option<Verlet>,
    patch: Option<Patch>,
    builds: u64,
    patches: u64,
}

impl KeptCandidates {
    /// The kept candidates, patched for the rows that moved too far, if they cover every
    /// pair among the rows with `check` at `position` ([`Verlet::movers`]), else
    /// candidates built now over the rows `member()` gives (which must include those
    /// with `check`). The lists of the view are those at `position`.
    #[allow(clippy::too_many_arguments)]
    pub fn current(
        &mut self,
        ids: &[u32],
        position: &[f64],
        dim: usize,
        r0: &[f64],
        check: &[bool],
        member: impl FnOnce() -> Vec<bool>,
        reach: Reach,
        skin: f64,
    ) -> Kept<'_> {
        let movers = self
            .verlet
            .as_ref()
            .and_then(|v| v.movers(ids, position, r0, check, reach));
        self.patch = None;
        match movers {
            Some(m) if m.is_empty() => {}
            Some(m) => {
                let v = self.verlet.as_ref().expect("movers of kept candidates");
                self.patch = Some(v.patch(position, &m, reach));
                self.patches += 1;
            }
            None => {
                let member = member();
                self.verlet = Some(Verlet::build(ids, position, dim, r0, &member, reach, skin));
                self.builds += 1;
            }
        }
        Kept {
            verlet: self.verlet.as_ref().expect("built above"),
            patch: self.patch.as_ref(),
        }
    }

    pub fn builds(&self) -> u64 {
        self.builds
    }

    pub fn patches(&self) -> u64 {
        self.patches
    }
}

/// Kept candidates at one step's positions: their lists are the candidates within
/// reach, with the movers' pairs from the patch when there is one.
#[derive(Clone, Copy)]
pub struct Kept<'a> {
    verlet: &'a Verlet,
    patch: Option<&'a Patch>,
}

impl Kept<'_> {
    /// The lists of the rows with `query` at `position`, which must be the positions
    /// the view was made at: every binned row j with |r_j − r_i| < reach, ascending.
    pub fn neighbours(
        &self,
        position: &[f64],
        r0: &[f64],
        reach: Reach,
        query: &[bool],
    ) -> NeighbourList {
        let n = self.verlet.member.len();
        // a row's pairs are among its candidates and the movers that reach it
        let room = |i: usize| match self.patch {
            _ if !query[i] => 0,
            Some(p) if p.mover[i] => p.own.of(i).len(),
            Some(p) => self.verlet.candidates.of(i).len() + p.extra.of(i).len(),
            None => self.verlet.candidates.of(i).len(),
        };
        let pairs = KeptPairs(*self, reach);
        lists_by_blocks(n, Some(query), room, |i, idx| {
            pairs.for_each_pair(i, position, r0, |j, _| idx.push(j as u32))
        })
    }
}

/// Each row's pairs at one step's positions with their squared distances, in
/// ascending order: the pairs of its list and the same r², without the list. An
/// operator that reads a row's pairs once gets them from the kept candidates in the
/// pass that tests them, instead of a filtering pass and a pass over the list.
pub trait RowPairs: Sync {
    /// `f(j, r²)` for every pair (i, j) of row i's list at `position`, r² = Σ_a
    /// (x_j − x_i)² in axis order.
    fn for_each_pair(&self, i: usize, position: &[f64], r0: &[f64], f: impl FnMut(usize, f64));
}

/// A list's own pairs, with the dimension of its positions.
pub struct ListPairs<'a>(pub &'a NeighbourList, pub usize);

impl RowPairs for ListPairs<'_> {
    #[inline]
    fn for_each_pair(&self, i: usize, position: &[f64], _: &[f64], mut f: impl FnMut(usize, f64)) {
        for &j in self.0.of(i) {
            let j = j as usize;
            f(j, separation(position, self.1, i, j).1);
        }
    }
}

/// Kept candidates with the reach their lists are filtered at.
#[derive(Clone, Copy)]
pub struct KeptPairs<'a>(pub Kept<'a>, pub Reach);

impl RowPairs for KeptPairs<'_> {
    #[inline]
    fn for_each_pair(&self, i: usize, position: &[f64], r0: &[f64], f: impl FnMut(usize, f64)) {
        match self.0.verlet.dim {
            1 => self.pairs_d::<1>(i, position, r0, f),
            2 => self.pairs_d::<2>(i, position, r0, f),
            3 => self.pairs_d::<3>(i, position, r0, f),
            d => panic!("dimension {d}"),
        }
    }
}

impl KeptPairs<'_> {
    /// The test of the searches of one grid and of a grid per class, candidate by
    /// candidate, in the same arithmetic: a mover's own pairs; another row's
    /// candidates within reach that are not movers, merged with the movers that reach
    /// it.
    #[inline]
    fn pairs_d<const D: usize>(
        &self,
        i: usize,
        position: &[f64],
        r0: &[f64],
        mut f: impl FnMut(usize, f64),
    ) {
        let (v, reach) = (self.0.verlet, self.1);
        let pi: [f64; D] = position[i * D..(i + 1) * D].try_into().unwrap();
        let r2_to = |j: usize| {
            let mut r2 = 0.0;
            for a in 0..D {
                let x = position[j * D + a] - pi[a];
                r2 += x * x;
            }
            r2
        };
        let r2max = match reach {
            Reach::Radius(h) => h * h,
            Reach::Classes { .. } => 0.0,
        };
        let within = |j: usize, r2: f64| match reach {
            Reach::Radius(_) => r2 < r2max,
            Reach::Classes { ratio, .. } => r2 < pair_reach2(ratio, r0[i], r0[j], 0.0),
        };
        let all = v.candidates.of(i);
        let Some(p) = self.0.patch else {
            for &j in all {
                let j = j as usize;
                let r2 = r2_to(j);
                if within(j, r2) {
                    f(j, r2);
                }
            }
            return;
        };
        if p.mover[i] {
            for &j in p.own.of(i) {
                f(j as usize, r2_to(j as usize));
            }
            return;
        }
        let mut extra = p.extra.of(i).iter().peekable();
        for &j in all {
            let ju = j as usize;
            if p.mover[ju] {
                continue;
            }
            let r2 = r2_to(ju);
            if within(ju, r2) {
                while let Some(&&m) = extra.peek() {
                    if m > j {
                        break;
                    }
                    f(m as usize, r2_to(m as usize));
                    extra.next();
                }
                f(ju, r2);
            }
        }
        for &m in extra {
            f(m as usize, r2_to(m as usize));
        }
    }
}

/// The pairs of the movers at one step's positions.
struct Patch {
    mover: Vec<bool>,
    /// Each mover's pairs, ascending (the other rows' are empty).
    own: NeighbourList,
    /// Each other row's movers within reach, ascending.
    extra: NeighbourList,
}

/// The candidates of the binned rows and what they were built from.
pub struct Verlet {
    dim: usize,
    reach: Reach,
    skin: f64,
    /// The table's ids, the binned rows and their positions and sizes at the build.
    ids: Vec<u32>,
    member: Vec<bool>,
    position: Vec<f64>,
    r0: Vec<f64>,
    candidates: NeighbourList,
}

impl Verlet {
    /// Candidates of the rows with `member` among themselves: pairs within reach + `skin`
    /// at `position`, each row's in ascending order.
    pub fn build(
        ids: &[u32],
        position: &[f64],
        dim: usize,
        r0: &[f64],
        member: &[bool],
        reach: Reach,
        skin: f64,
    ) -> Self {
        let mut candidates = match reach {
            Reach::Radius(h) => {
                let wide = h + skin;
                CellList::build(position, dim, wide, Some(member)).neighbours(
                    position,
                    wide,
                    Some(member),
                )
            }
            Reach::Classes { case_r0, ratio } => {
                ClassGrids::build_with_skin(position, dim, r0, case_r0, ratio, skin, Some(member))
                    .neighbours(position, r0, Some(member))
            }
        };
        for i in 0..candidates.len() {
            let (s, e) = (candidates.start[i], candidates.start[i + 1]);
            candidates.index[s..e].sort_unstable();
        }
        Verlet {
            dim,
            reach,
            skin,
            ids: ids.to_vec(),
            member: member.to_vec(),
            position: position.to_vec(),
            r0: r0.to_vec(),
            candidates,
        }
    }

    /// The rows with `member` that have moved (δ − growth)/2 or more since the build,
    /// ascending: every pair within `reach` at `position` of two other rows is among
    /// the candidates. None when the candidates cannot serve: another table, a row
    /// not binned at the build, a reach grown by the skin, movers over mixed sizes, or
    /// more movers than a patch is worth ([`PATCH_SHARE`]).
    pub fn movers(
        &self,
        ids: &[u32],
        position: &[f64],
        r0: &[f64],
        member: &[bool],
        reach: Reach,
    ) -> Option<Vec<usize>> {
        if ids != self.ids.as_slice() {
            return None;
        }
        let growth = match (reach, self.reach) {
            (Reach::Radius(now), Reach::Radius(then)) => now - then,
            (
                Reach::Classes { case_r0, ratio },
                Reach::Classes {
                    case_r0: c,
                    ratio: k,
                },
            ) if case_r0 == c && ratio == k => {
                ratio
                    * r0.iter()
                        .zip(&self.r0)
                        .zip(member)
                        .filter(|(_, &m)| m)
                        .fold(0.0f64, |g, ((a, b), _)| g.max(a - b))
            }
            _ => return None,
        };
        // a pair of rows that each moved less than this is among the candidates
        let within = 0.5 * (self.skin - growth.max(0.0));
        if within <= 0.0 {
            return None;
        }
        let d = self.dim;
        // the patch searches on one spacing: over mixed sizes any mover builds again
        let most = match reach {
            Reach::Radius(_) => {
                let binned = self.member.iter().filter(|&&m| m).count();
                (PATCH_SHARE * binned as f64) as usize
            }
            Reach::Classes { .. } => 0,
        };
        let mut movers = vec![];
        for i in 0..member.len() {
            if !member[i] {
                continue;
            }
            if !self.member[i] {
                return None;
            }
            let mut r2 = 0.0;
            for a in 0..d {
                let x = position[i * d + a] - self.position[i * d + a];
                r2 += x * x;
            }
            if !(r2.sqrt() < within) {
                movers.push(i);
                if movers.len() > most {
                    return None;
                }
            }
        }
        Some(movers)
    }

    /// The pairs of `movers` at `position`: each mover's searched afresh among the
    /// binned rows, and given to the rows it reaches (the distance test is symmetric to
    /// the bit: (x_j − x_i)² = (x_i − x_j)²).
    fn patch(&self, position: &[f64], movers: &[usize], reach: Reach) -> Patch {
        let Reach::Radius(h) = reach else {
            unreachable!("movers are patched on one spacing only")
        };
        let n = self.member.len();
        let mut mover = vec![false; n];
        movers.iter().for_each(|&i| mover[i] = true);
        let mut own = CellList::build(position, self.dim, h, Some(&self.member)).neighbours(
            position,
            h,
            Some(&mover),
        );
        for &i in movers {
            own.index[own.start[i]..own.start[i + 1]].sort_unstable();
        }
        // movers in ascending order: each row's extra movers come ascending
        let mut count = vec![0usize; n + 1];
        for &m in movers {
            for &j in own.of(m) {
                if !mover[j as usize] {
                    count[j as usize + 1] += 1;
                }
            }
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut index = vec![0u32; count[n]];
        for &m in movers {
            for &j in own.of(m) {
                let j = j as usize;
                if !mover[j] {
                    index[fill[j]] = m as u32;
                    fill[j] += 1;
                }
            }
        }
        let extra = NeighbourList {
            start: count,
            index,
        };
        Patch { mover, own, extra }
    }
}

/// Panics unless `kept` (lists from kept candidates) holds the pairs of `fresh` (a
/// search of the same positions), row by row: the debug builds' check of the stages
/// that keep candidates.
pub fn assert_same_pairs(fresh: &NeighbourList, kept: &NeighbourList) {
    for i in 0..fresh.len() {
        let mut a = fresh.of(i).to_vec();
        a.sort_unstable();
        assert_eq!(
            a.as_slice(),
            kept.of(i),
            "row {i}: kept candidates miss a pair"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n * 3)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                0.3 * ((s >> 11) as f64 / (1u64 << 53) as f64)
            })
            .collect()
    }

    /// Whether the candidates hold every pair at `position` with no mover to patch.
    fn holds(
        v: &Verlet,
        ids: &[u32],
        position: &[f64],
        r0: &[f64],
        member: &[bool],
        reach: Reach,
    ) -> bool {
        v.movers(ids, position, r0, member, reach)
            .is_some_and(|m| m.is_empty())
    }

    /// The candidates as they are, with no movers patched.
    fn unpatched(verlet: &Verlet) -> Kept<'_> {
        Kept {
            verlet,
            patch: None,
        }
    }

    fn sorted(nl: &NeighbourList, i: usize) -> Vec<u32> {
        let mut v = nl.of(i).to_vec();
        v.sort_unstable();
        v
    }

    /// Built on a jittered cloud, then every particle moved by less than half the
    /// skin: the filtered lists are the fresh search's pairs, in ascending order; one
    /// move more than that and the candidates no longer hold.
    #[test]
    fn filtered_candidates_are_the_fresh_search_in_row_order() {
        let (n, h, skin) = (700, 0.04, 0.01);
        let pos = cloud(n, 42);
        let ids: Vec<u32> = (0..n as u32).collect();
        let all = vec![true; n];
        let v = Verlet::build(&ids, &pos, 3, &vec![0.0; n], &all, Reach::Radius(h), skin);
        let jitter = cloud(n, 7);
        let moved: Vec<f64> = pos
            .iter()
            .zip(&jitter)
            .map(|(p, j)| p + (j / 0.3 - 0.5) * 0.9 * skin / 3f64.sqrt())
            .collect();
        let r0 = vec![0.0; n];
        assert!(holds(&v, &ids, &moved, &r0, &all, Reach::Radius(h)));
        let got = unpatched(&v).neighbours(&moved, &r0, Reach::Radius(h), &all);
        let fresh = CellList::build(&moved, 3, h, None).neighbours(&moved, h, None);
        for i in 0..n {
            assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
        }
        let mut far = moved.clone();
        far[0] += 0.6 * skin;
        assert!(!holds(&v, &ids, &far, &r0, &all, Reach::Radius(h)));
        assert!(!holds(&v, &ids, &moved, &r0, &all, Reach::Radius(h + skin)));
        let mut other = ids.clone();
        other.swap(3, 4);
        assert!(!holds(&v, &other, &moved, &r0, &all, Reach::Radius(h)));
    }

    /// The holder builds once, serves the candidates while they hold, patches them
    /// after one particle's move of more than half the skin, and builds again when the
    /// reach grows by the skin (not when it shrinks).
    #[test]
    fn kept_candidates_are_built_again_only_when_they_no_longer_hold() {
        let (n, h, skin) = (300, 0.05, 0.01);
        let mut pos = cloud(n, 3);
        let ids: Vec<u32> = (0..n as u32).collect();
        let (all, r0) = (vec![true; n], vec![0.0; n]);
        let mut kept = KeptCandidates::default();
        let reach = Reach::Radius(h);
        for (moved, builds, patches) in [(0.0, 1, 0), (0.4 * skin, 1, 0), (0.7 * skin, 1, 1)] {
            let mut p = pos.clone();
            p[0] += moved;
            kept.current(&ids, &p, 3, &r0, &all, || all.clone(), reach, skin);
            assert_eq!(
                (kept.builds(), kept.patches()),
                (builds, patches),
                "after a move of {moved}"
            );
        }
        kept.current(
            &ids,
            &pos,
            3,
            &r0,
            &all,
            || all.clone(),
            Reach::Radius(h + skin),
            skin,
        );
        assert_eq!(kept.builds(), 2, "after the reach grew by the skin");
        kept.current(&ids, &pos, 3, &r0, &all, || all.clone(), reach, skin);
        assert_eq!(
            kept.builds(),
            2,
            "a reach smaller than the build's is covered"
        );
        pos[0] += 0.7 * skin;
        let v = kept.current(&ids, &pos, 3, &r0, &all, || all.clone(), reach, skin);
        let fresh = CellList::build(&pos, 3, h, None).neighbours(&pos, h, None);
        let got = v.neighbours(&pos, &r0, reach, &all);
        for i in 0..n {
            assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
        }
    }

    /// A tenth of the particles moved by up to four skins, the rest by less than half
    /// a skin: the candidates are patched, not built again, and the lists are the
    /// fresh search's pairs in ascending order; with a third moved, they are built.
    #[test]
    fn a_few_far_movers_are_patched_into_the_kept_candidates() {
        let (n, h, skin) = (800, 0.06, 0.015);
        let pos = cloud(n, 5);
        let ids: Vec<u32> = (0..n as u32).collect();
        let (all, r0) = (vec![true; n], vec![0.0; n]);
        let reach = Reach::Radius(h);
        let mut kept = KeptCandidates::default();
        kept.current(&ids, &pos, 3, &r0, &all, || all.clone(), reach, skin);
        let jitter = cloud(n, 9);
        for (every, builds, patches) in [(10, 1, 1), (3, 2, 2)] {
            let moved: Vec<f64> = pos
                .iter()
                .zip(&jitter)
                .enumerate()
                .map(|(k, (p, j))| {
                    let far = (k / 3) % every == 0;
                    let size = if far {
                        4.0 * skin
                    } else {
                        0.45 * skin / 3f64.sqrt()
                    };
                    p + (j / 0.3 - 0.5) * 2.0 * size
                })
                .collect();
            let v = kept.current(&ids, &moved, 3, &r0, &all, || all.clone(), reach, skin);
            let got = v.neighbours(&moved, &r0, reach, &all);
            let fresh = CellList::build(&moved, 3, h, None).neighbours(&moved, h, None);
            let mut pairs = 0;
            for i in 0..n {
                assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
                pairs += got.of(i).len();
            }
            assert!(pairs > 10 * n, "{pairs} pairs");
            assert_eq!((kept.builds(), kept.patches()), (builds, patches));
            // the rows of a query alone: the same lists
            let some: Vec<bool> = (0..n).map(|i| i % 7 == 0).collect();
            let v = kept.current(&ids, &moved, 3, &r0, &all, || all.clone(), reach, skin);
            let part = v.neighbours(&moved, &r0, reach, &some);
            for i in 0..n {
                let want: &[u32] = if some[i] { got.of(i) } else { &[] };
                assert_eq!(part.of(i), want, "row {i} of the query");
            }
            kept.current(&ids, &pos, 3, &r0, &all, || all.clone(), reach, skin);
        }
    }

    /// Three spacings: the filtered lists are the class search's pairs.
    #[test]
    fn filtered_candidates_over_mixed_sizes() {
        let (n, r0c, ratio, skin) = (600, 0.005, 3.1, 0.004);
        let pos = cloud(n, 11);
        let size: Vec<f64> = (0..n).map(|i| r0c * [1.0, 2.0, 4.0][i % 3]).collect();
        let ids: Vec<u32> = (0..n as u32).collect();
        let all = vec![true; n];
        let reach = Reach::Classes {
            case_r0: r0c,
            ratio,
        };
        let v = Verlet::build(&ids, &pos, 3, &size, &all, reach, skin);
        let moved: Vec<f64> = pos
            .iter()
            .enumerate()
            .map(|(k, p)| p + if k % 2 == 0 { 0.2 } else { -0.2 } * skin / 3f64.sqrt())
            .collect();
        assert!(holds(&v, &ids, &moved, &size, &all, reach));
        let got = unpatched(&v).neighbours(&moved, &size, reach, &all);
        let fresh =
            ClassGrids::build(&moved, 3, &size, r0c, ratio, None).neighbours(&moved, &size, None);
        for i in 0..n {
            assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
        }
        // a size grown by more than the skin leaves: the candidates no longer hold
        let mut grown = size.clone();
        grown[5] += skin / ratio;
        assert!(!holds(&v, &ids, &moved, &grown, &all, reach));
    }
}
