//! Steps 2–3 of the flow step (design §3): the neighbours of the liquid at the
//! predicted positions, the fixed particles that are walls (within the number-density
//! radius of a liquid particle; the others are dummies), the number density n*_i of
//! eq. (14), and the free surface: liquid and wall particles with n*_i < β n0
//! (p = 0), optionally only where the neighbourhood is lopsided as well.

use rayon::prelude::*;

use mpscast_pipeline::ParticleTable;

use super::params::{FlowParams, SurfaceTest};
use super::shifting::ShiftKernel;
use crate::neighbour::{
    CellList, ClassGrids, Kept, KeptCandidates, KeptPairs, ListPairs, NeighbourList, PairSearch,
    Reach, RowPairs,
};
use crate::operators::{separation, MixedKernel};

/// The kernels of one step and their lattice constants (design §2): the number
/// density, walls and gradient use the PND radius, the PPE and viscosity the
/// Laplacian radius.
pub struct Kernels {
    pub pnd: MixedKernel,
    pub lap: MixedKernel,
    pub n0_pnd: f64,
    pub n0_lap: f64,
    /// λ of the Laplacian on the lattice of the case's r0.
    pub lambda_lap: f64,
    /// The case's r0 (the finest spacing).
    pub r0: f64,
    /// The shifting's kernel, when the step shifts (its radius may exceed the
    /// others': the search then reaches it).
    pub shift: Option<ShiftKernel>,
}

impl Kernels {
    /// c_k of the widest kernel, the search's.
    pub fn reach_ratio(&self) -> f64 {
        let r = self.lap.ratio.max(self.pnd.ratio);
        self.shift.map_or(r, |s| r.max(s.kernel.ratio))
    }

    /// λ_i/λ of a particle of spacing `r0_i`: λ scales with the square of the spacing
    /// of the particle's lattice (n0 does not), the one of its spacing class.
    #[inline]
    pub fn lambda_scale(&self, r0_i: f64) -> f64 {
        match crate::kernel::spacing_class(r0_i, self.r0) {
            0 => 1.0,
            s => f64::from(2 * s).exp2(),
        }
    }
}

/// What the flow's searches are over: the table, its flow rows (not air) and liquid
/// rows, the step's kernels, and the largest spacing within reach of the liquid.
#[derive(Clone, Copy)]
pub struct Reachable<'a> {
    pub t: &'a ParticleTable,
    pub flow: &'a [bool],
    pub liquid: &'a [bool],
    pub k: &'a Kernels,
    pub max_r0: f64,
}

impl<'a> Reachable<'a> {
    /// Neighbours at `pos` within the Laplacian radius, of the liquid rows and, with
    /// `walls`, of the walls (fixed rows within the PND radius of a liquid row);
    /// returns the lists and the wall flags (all false without `walls`). A liquid
    /// row's list is the same either way.
    /// With a `skin` > 0 the lists are filtered from the candidates `kept` holds
    /// (built again when they no longer hold), in ascending row order; without,
    /// searched in the step's grid, in its cell order.
    pub fn search(
        &self,
        pos: &[f64],
        walls: bool,
        skin: f64,
        kept: &mut KeptCandidates,
    ) -> (NeighbourList, Vec<bool>) {
        let (t, k, liquid) = (self.t, self.k, self.liquid);
        let d = t.dim;
        let found = self.find(pos, skin, kept);
        let lists = |query: &[bool]| match &found {
            Search::Fresh(s) => s.neighbours(pos, &t.r0, Some(query)),
            Search::Kept(v, reach) => v.neighbours(pos, &t.r0, *reach, query),
        };
        let nl = lists(liquid);
        // debug builds (the tests): the kept candidates give the fresh search's pairs
        #[cfg(debug_assertions)]
        if skin > 0.0 {
            crate::neighbour::assert_same_pairs(&self.fresh(pos), &nl);
        }
        let mut wall = vec![false; t.len()];
        if !walls {
            return (nl, wall);
        }
        for i in 0..t.len() {
            if !liquid[i] {
                continue;
            }
            for &j in nl.of(i) {
                let j = j as usize;
                if t.kind[j].is_fixed() && !wall[j] {
                    let r = separation(pos, d, i, j).1.sqrt();
                    if r < k.pnd.search_radius(0.5 * (t.r0[i] + t.r0[j])) {
                        wall[j] = true;
                    }
                }
            }
        }
        let nw = lists(&wall);
        (nl.merge(&nw), wall)
    }

    /// The liquid rows' pairs at `pos`, for an operator that reads each once: the
    /// candidates `kept` holds when a `skin` > 0 keeps them (tested pair by pair as the
    /// operator reads them), else the lists of [`Reachable::search`] without walls.
    pub fn liquid_pairs<'k>(
        &self,
        pos: &[f64],
        skin: f64,
        kept: &'k mut KeptCandidates,
    ) -> LiquidPairs<'k> {
        if skin <= 0.0 {
            return LiquidPairs::Lists(self.search(pos, false, 0.0, kept).0, self.t.dim);
        }
        let Search::Kept(v, reach) = self.find(pos, skin, kept) else {
            unreachable!("a skin keeps candidates")
        };
        let pairs = KeptPairs(v, reach);
        // debug builds (the tests): the pairs are a fresh search's, with its r²
        #[cfg(debug_assertions)]
        {
            let (t, f) = (self.t, self.fresh(pos));
            for i in (0..t.len()).filter(|&i| self.liquid[i]) {
                let mut row = vec![];
                pairs.for_each_pair(i, pos, &t.r0, |j, r2| {
                    assert_eq!(r2, separation(pos, t.dim, i, j).1, "row {i}, pair {j}");
                    row.push(j as u32)
                });
                let mut want = f.of(i).to_vec();
                want.sort_unstable();
                assert_eq!(row, want, "row {i}");
            }
        }
        LiquidPairs::Kept(pairs)
    }

    /// The liquid rows' lists of a search of the step's own grid (the debug builds'
    /// reference for the kept candidates).
    #[cfg(debug_assertions)]
    fn fresh(&self, pos: &[f64]) -> NeighbourList {
        self.search(pos, false, 0.0, &mut KeptCandidates::default())
            .0
    }

    /// The grid of [`Reachable::search`] or its kept candidates, over the rows within
    /// reach of the liquid.
    fn find<'k>(&self, pos: &[f64], skin: f64, kept: &'k mut KeptCandidates) -> Search<'k> {
        let (t, flow, liquid, k, max_r0) = (self.t, self.flow, self.liquid, self.k, self.max_r0);
        let d = t.dim;
        let h = k.reach_ratio() * max_r0;
        // Only particles within reach of the liquid can be its neighbours or walls:
        // binning the rest (most of a thick mold) would cost without use. The box is
        // widened by two search radii, one for the neighbours of the liquid and one for
        // the walls' own neighbours.
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for i in (0..t.len()).filter(|&i| liquid[i]) {
            for a in 0..d {
                lo[a] = lo[a].min(pos[i * d + a]);
                hi[a] = hi[a].max(pos[i * d + a]);
            }
        }
        let near = |margin: f64| -> Vec<bool> {
            (0..t.len())
                .map(|i| {
                    flow[i]
                        && (0..d).all(|a| {
                            pos[i * d + a] >= lo[a] - margin && pos[i * d + a] <= hi[a] + margin
                        })
                })
                .collect()
        };
        let ratio = k.reach_ratio();
        let reach_of = |near: &[bool]| {
            // With several spacings within reach, a grid per spacing class: one grid
            // with cells of the coarse radius would give every liquid row the coarse
            // candidates
            if ClassGrids::classes_of(&t.r0, k.r0, Some(near)).len() > 1 {
                Reach::Classes {
                    case_r0: k.r0,
                    ratio,
                }
            } else {
                Reach::Radius(h)
            }
        };
        if skin > 0.0 {
            // the candidates hold the binned rows within two reaches and two skins of
            // the liquid's box: the liquid moves less than a skin before they are built
            // again, and the walls' neighbours are within two reaches of it
            let inside = near(2.0 * h);
            let reach = reach_of(&inside);
            let wide = || near(2.0 * (h + skin));
            let v = kept.current(&t.id, pos, d, &t.r0, &inside, wide, reach, skin);
            Search::Kept(v, reach)
        } else {
            let near = near(2.0 * h);
            Search::Fresh(match reach_of(&near) {
                Reach::Classes { .. } => {
                    PairSearch::Classes(ClassGrids::build(pos, d, &t.r0, k.r0, ratio, Some(&near)))
                }
                Reach::Radius(h) => {
                    PairSearch::Grid(Box::new(CellList::build(pos, d, h, Some(&near))), h)
                }
            })
        }
    }
}

/// A step's liquid pairs for an operator that reads each once.
pub enum LiquidPairs<'a> {
    Lists(NeighbourList, usize),
    Kept(KeptPairs<'a>),
}

impl RowPairs for LiquidPairs<'_> {
    #[inline]
    fn for_each_pair(&self, i: usize, pos: &[f64], r0: &[f64], f: impl FnMut(usize, f64)) {
        match self {
            LiquidPairs::Lists(nl, d) => ListPairs(nl, *d).for_each_pair(i, pos, r0, f),
            LiquidPairs::Kept(v) => v.for_each_pair(i, pos, r0, f),
        }
    }
}

/// A step's search: a grid of its own, or the candidates kept from an earlier one.
enum Search<'a> {
    Fresh(PairSearch<Box<CellList>>),
    Kept(Kept<'a>, Reach),
}

/// S_ij = r0_i^d w_ij (eq. (14)) of a pass's pairs, for the PND and gradient kernel
/// and, if its radius differs, the Laplacian's: evaluated once a pass for the number
/// density, the matrix, the source and the corrector (each reads it once per pair; the
/// same function of the same arguments, so the same bits). With a Laplacian radius
/// wider than the PND radius, the PND operators read only the `near` pairs, those
/// with S_ij > 0, in list order: the others add exact zeros to their sums, so they
/// give the same bits, and with radii 3.1 and 2.1 they are over half the list.
pub struct PairVolumes {
    /// The entries with a PND weight, in list order; None when the Laplacian kernel
    /// is the PND kernel and the lists reach no farther (no shifting): then every
    /// entry of the list.
    near: Option<NeighbourList>,
    /// S_ij of the PND kernel, one per entry of `near` (or of the list).
    pub pnd: Vec<f64>,
    /// S_ij of the Laplacian kernel, one per entry of the list; None when it is the
    /// PND kernel.
    lap: Option<Vec<f64>>,
}

impl PairVolumes {
    /// The Laplacian kernel's S_ij, one per entry of the pass's list.
    pub fn lap(&self) -> &[f64] {
        self.lap.as_deref().unwrap_or(&self.pnd)
    }

    /// The pairs `pnd` belongs to: the near pairs of the pass's list `nl`.
    pub fn near<'a>(&'a self, nl: &'a NeighbourList) -> &'a NeighbourList {
        self.near.as_ref().unwrap_or(nl)
    }

    /// [`PairVolumes::near`], kept after the pair volumes are dropped, with the pass's
    /// whole list `nl` when it is a list of its own (None: the near pairs are the
    /// whole list).
    pub fn into_lists(self, nl: NeighbourList) -> (NeighbourList, Option<NeighbourList>) {
        match self.near {
            Some(near) => (near, Some(nl)),
            None => (nl, None),
        }
    }
}

pub fn pair_volumes(
    t: &ParticleTable,
    pos: &[f64],
    nl: &NeighbourList,
    k: &Kernels,
    vol: &[f64],
) -> PairVolumes {
    let d = t.dim;
    const ROWS: usize = 256;
    // with the shifting's wider lists the PND operators read only their own pairs
    if k.lap == k.pnd && k.shift.is_none() {
        let mut pnd = vec![0.0; nl.pairs()];
        nl.pair_blocks(&mut pnd, ROWS)
            .into_par_iter()
            .for_each(|(rows, sp)| {
                let base = nl.start[rows.start];
                for i in rows {
                    for (e, &j) in (nl.start[i]..).zip(nl.of(i)) {
                        let j = j as usize;
                        let r = separation(pos, d, i, j).1.sqrt();
                        sp[e - base] = k.pnd.pair_volume(r, t.r0[i], t.r0[j], vol[i], vol[j]);
                    }
                }
            });
        return PairVolumes {
            near: None,
            pnd,
            lap: None,
        };
    }
    // both kernels in one pass over the pairs (one distance a pair), the near pairs
    // gathered in blocks of rows joined in order; with one kernel (lists widened by
    // the shifting) one evaluation a pair
    let same = k.lap == k.pnd;
    let mut lap = vec![0.0; nl.pairs()];
    let blocks: Vec<(Vec<u32>, Vec<u32>, Vec<f64>)> = nl
        .pair_blocks(&mut lap, ROWS)
        .into_par_iter()
        .map(|(rows, sl)| {
            let base = nl.start[rows.start];
            let mut counts = Vec::with_capacity(rows.len());
            let mut index = Vec::with_capacity(sl.len() / 2);
            let mut pnd = Vec::with_capacity(sl.len() / 2);
            for i in rows {
                let before = index.len();
                for (e, &j) in (nl.start[i]..).zip(nl.of(i)) {
                    let ju = j as usize;
                    let r = separation(pos, d, i, ju).1.sqrt();
                    let (r0i, r0j, vi, vj) = (t.r0[i], t.r0[ju], vol[i], vol[ju]);
                    let sl_e = k.lap.pair_volume(r, r0i, r0j, vi, vj);
                    sl[e - base] = sl_e;
                    let s = if same {
                        sl_e
                    } else {
                        k.pnd.pair_volume(r, r0i, r0j, vi, vj)
                    };
                    if s > 0.0 {
                        index.push(j);
                        pnd.push(s);
                    }
                }
                counts.push((index.len() - before) as u32);
            }
            (counts, index, pnd)
        })
        .collect();
    let near = NeighbourList::from_blocks(blocks.iter().map(|(c, idx, _)| (&idx[..], &c[..])));
    let pnd = blocks.iter().flat_map(|b| b.2.iter().copied()).collect();
    PairVolumes {
        near: Some(near),
        pnd,
        lap: Some(lap),
    }
}

/// n*_i = Σ_j w_ij of eq. (14) of every row of the pressure equation (liquid and
/// walls; 0 for the others), with, for the neighbour-distribution test, the asymmetry
/// |Σ_j r_ij w_ij| / n0 of its stencil.
#[allow(clippy::too_many_arguments)]
pub fn number_density(
    pos: &[f64],
    d: usize,
    nl: &NeighbourList,
    pv: &PairVolumes,
    vol: &[f64],
    row_of: impl Fn(usize) -> bool + Sync,
    n0_pnd: f64,
    asymmetry_test: bool,
) -> Vec<(f64, f64)> {
    let near = pv.near(nl);
    (0..vol.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            if !row_of(i) {
                return (0.0, 0.0);
            }
            let mut ni = 0.0;
            let mut c = [0.0; 3];
            let e0 = near.start[i];
            for (e, &j) in near.of(i).iter().enumerate() {
                // w_ij of eq. (14): S_ij / r0_i^d, as MixedKernel::weight
                let w = pv.pnd[e0 + e] / vol[i];
                ni += w;
                if asymmetry_test {
                    let rij = separation(pos, d, i, j as usize).0;
                    for a in 0..d {
                        c[a] += rij[a] * w;
                    }
                }
            }
            let asym = c.iter().map(|x| x * x).sum::<f64>().sqrt() / n0_pnd;
            (ni, asym)
        })
        .collect()
}

/// The free-surface flags of the rows (`row_of`) from their number density and
/// asymmetry. Walls take the same test: a wall particle above the liquid's surface,
/// short of neighbours, is at p = 0 like the surface it touches.
pub fn free_surface(
    p: &FlowParams,
    t: &ParticleTable,
    stats: &[(f64, f64)],
    row_of: impl Fn(usize) -> bool,
    n0_pnd: f64,
) -> Vec<bool> {
    (0..stats.len())
        .map(|i| {
            row_of(i)
                && stats[i].0 < p.beta * n0_pnd
                && match p.surface_test {
                    SurfaceTest::Density => true,
                    SurfaceTest::NeighbourDistribution => {
                        stats[i].0 < p.beta_low * n0_pnd || stats[i].1 > p.asymmetry * t.r0[i]
                    }
                }
        })
        .collect()
}
