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

use super::cell_list::lists_by_blocks;
use super::classes::pair_reach2;
use super::{CellList, ClassGrids, NeighbourList};

/// A pair's reach: one radius for every pair (one spacing), or c_k max(r0_i, r0_j).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reach {
    Radius(f64),
    Classes { case_r0: f64, ratio: f64 },
}

/// What a stage keeps in its scratch: the candidates of its last build, and how
/// many times it built them since the process started the run.
#[derive(Default)]
pub struct KeptCandidates {
    verlet: Option<Verlet>,
    builds: u64,
}

impl KeptCandidates {
    /// The kept candidates if they hold every pair among the rows with `check` at
    /// `position` ([`Verlet::holds`]), else candidates built now over the rows
    /// `member()` gives (which must include those with `check`).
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
    ) -> &Verlet {
        let holds = self
            .verlet
            .as_ref()
            .is_some_and(|v| v.holds(ids, position, r0, check, reach));
        if !holds {
            let member = member();
            self.verlet = Some(Verlet::build(ids, position, dim, r0, &member, reach, skin));
            self.builds += 1;
        }
        self.verlet.as_ref().expect("built above")
    }

    pub fn builds(&self) -> u64 {
        self.builds
    }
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

    /// Whether the candidates still hold every pair within `reach` at `position` among
    /// the rows with `member` (which must be among the rows binned at the build), the
    /// table being the one of the build (`ids`).
    pub fn holds(
        &self,
        ids: &[u32],
        position: &[f64],
        r0: &[f64],
        member: &[bool],
        reach: Reach,
    ) -> bool {
        if ids != self.ids.as_slice() {
            return false;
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
            _ => return false,
        };
        let d = self.dim;
        let mut moved2 = 0.0f64;
        for i in 0..member.len() {
            if !member[i] {
                continue;
            }
            if !self.member[i] {
                return false;
            }
            let mut r2 = 0.0;
            for a in 0..d {
                let x = position[i * d + a] - self.position[i * d + a];
                r2 += x * x;
            }
            moved2 = moved2.max(r2);
        }
        2.0 * moved2.sqrt() + growth.max(0.0) < self.skin
    }

    /// The lists of the rows with `query` (binned rows): every candidate j with
    /// |r_j − r_i| < reach at `position`, in ascending order. `reach` and `r0` are the
    /// step's, for which [`Verlet::holds`] is true.
    pub fn neighbours(
        &self,
        position: &[f64],
        r0: &[f64],
        reach: Reach,
        query: &[bool],
    ) -> NeighbourList {
        match self.dim {
            1 => self.neighbours_d::<1>(position, r0, reach, query),
            2 => self.neighbours_d::<2>(position, r0, reach, query),
            3 => self.neighbours_d::<3>(position, r0, reach, query),
            d => panic!("dimension {d}"),
        }
    }

    fn neighbours_d<const D: usize>(
        &self,
        position: &[f64],
        r0: &[f64],
        reach: Reach,
        query: &[bool],
    ) -> NeighbourList {
        let n = position.len() / D;
        // the same tests, in the same arithmetic, as the searches of one grid and of
        // a grid per class
        let r2max = match reach {
            Reach::Radius(h) => h * h,
            Reach::Classes { .. } => 0.0,
        };
        // a row's pairs are among its candidates
        let room = |i: usize| {
            if query[i] {
                self.candidates.of(i).len()
            } else {
                0
            }
        };
        lists_by_blocks(n, Some(query), room, |i, idx| {
            let pi: [f64; D] = position[i * D..(i + 1) * D].try_into().unwrap();
            for &j in self.candidates.of(i) {
                let ju = j as usize;
                let mut r2 = 0.0;
                for a in 0..D {
                    let x = position[ju * D + a] - pi[a];
                    r2 += x * x;
                }
                let lim = match reach {
                    Reach::Radius(_) => r2max,
                    Reach::Classes { ratio, .. } => pair_reach2(ratio, r0[i], r0[ju], 0.0),
                };
                if r2 < lim {
                    idx.push(j);
                }
            }
        })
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
        assert!(v.holds(&ids, &moved, &r0, &all, Reach::Radius(h)));
        let got = v.neighbours(&moved, &r0, Reach::Radius(h), &all);
        let fresh = CellList::build(&moved, 3, h, None).neighbours(&moved, h, None);
        for i in 0..n {
            assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
        }
        let mut far = moved.clone();
        far[0] += 0.6 * skin;
        assert!(!v.holds(&ids, &far, &r0, &all, Reach::Radius(h)));
        assert!(!v.holds(&ids, &moved, &r0, &all, Reach::Radius(h + skin)));
        let mut other = ids.clone();
        other.swap(3, 4);
        assert!(!v.holds(&other, &moved, &r0, &all, Reach::Radius(h)));
    }

    /// The holder builds once, serves the candidates while they hold, and builds
    /// again after a move of more than half the skin.
    #[test]
    fn kept_candidates_are_built_again_only_when_they_no_longer_hold() {
        let (n, h, skin) = (300, 0.05, 0.01);
        let mut pos = cloud(n, 3);
        let ids: Vec<u32> = (0..n as u32).collect();
        let (all, r0) = (vec![true; n], vec![0.0; n]);
        let mut kept = KeptCandidates::default();
        let reach = Reach::Radius(h);
        for (moved, builds) in [(0.0, 1), (0.4 * skin, 1), (0.7 * skin, 2)] {
            let mut p = pos.clone();
            p[0] += moved;
            kept.current(&ids, &p, 3, &r0, &all, || all.clone(), reach, skin);
            assert_eq!(kept.builds(), builds, "after a move of {moved}");
        }
        pos[0] += 0.7 * skin;
        let v = kept.current(&ids, &pos, 3, &r0, &all, || all.clone(), reach, skin);
        let fresh = CellList::build(&pos, 3, h, None).neighbours(&pos, h, None);
        let got = v.neighbours(&pos, &r0, reach, &all);
        for i in 0..n {
            assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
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
        assert!(v.holds(&ids, &moved, &size, &all, reach));
        let got = v.neighbours(&moved, &size, reach, &all);
        let fresh =
            ClassGrids::build(&moved, 3, &size, r0c, ratio, None).neighbours(&moved, &size, None);
        for i in 0..n {
            assert_eq!(got.of(i), sorted(&fresh, i).as_slice(), "row {i}");
        }
        // a size grown by more than the skin leaves: the candidates no longer hold
        let mut grown = size.clone();
        grown[5] += skin / ratio;
        assert!(!v.holds(&ids, &moved, &grown, &all, reach));
    }
}
