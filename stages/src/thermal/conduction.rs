//! `thermal_step`: explicit enthalpy update of every particle (metal, mold, air) by
//! the corrected eq. (8) of design §4, m_i dh_i/dt = Σ_j Q_ij, with the pairwise heat
//! flows Q_ij = −Q_ji of [`super::pair`], so that Σ m h is conserved to round-off. T and f_s follow
//! from h through the material's enthalpy relation. The stage sub-cycles when Δt
//! exceeds the explicit limit (Gershgorin bound of the conduction operator).
//!
//! With `scheme: implicit` the same pairs are stepped by backward Euler instead
//! ([`super::implicit`]), without the explicit limit.
//!
//! Particles of `held` materials keep their temperature (Dirichlet walls); the heat
//! that flows into them is booked per material, so the energy balance stays closed.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use mpscast_pipeline::config::KernelConfig;
use mpscast_pipeline::series::{per_depth, SeriesValue};
use mpscast_pipeline::stage::{BuildContext, Figures, HaloExchange, ParamError, Times};
use mpscast_pipeline::{Field, Kind, ParticleTable, Stage, StageError, StepContext};

use super::implicit::{self, ImplicitParams};
use super::moment::Moments;
use super::pair::{
    conduction_kernel, half_resistances, heat_flow, interface_direction, interface_offset,
    pair_geometry, series,
};
use super::surface::flat_face_coefficient;
use crate::neighbour::{
    step_grid, CellList, ClassGrids, Grid, KeptCandidates, NeighbourList, PairSearch, Reach,
};
use crate::operators::{separation, MixedKernel};

/// Rows per parallel task: small tables run on one thread (no scheduling cost per
/// sub-step); the result is the same either way.
pub(super) const MIN_LEN: usize = 2048;

/// How the stage steps the conduction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Forward Euler, sub-cycled under the explicit limit.
    #[default]
    Explicit,
    /// Backward Euler with a Newton iteration on the enthalpy relation.
    Implicit,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalParams {
    /// `explicit` (default) or `implicit`.
    #[serde(default)]
    pub scheme: Scheme,
    /// Fraction of the explicit stability limit used per sub-step (0, 1]; explicit
    /// scheme only. Default 0.9.
    #[serde(default)]
    pub safety: Option<f64>,
    /// The implicit scheme's solver settings; implicit scheme only.
    #[serde(default)]
    pub solver: Option<ImplicitParams>,
    /// Materials whose particles keep their temperature.
    #[serde(default)]
    pub held: Vec<String>,
    /// δ/r0: the pairs of the rows not kept with the mold are filtered from
    /// candidates within reach + δ kept from step to step, built again once a particle
    /// has moved δ/2 (Verlet lists; air moving a site builds them again). The same
    /// pairs as a fresh search, in ascending row order. 0 searches the step's grid.
    /// Default 0.
    #[serde(default)]
    pub neighbour_skin: f64,
    /// N: the heat is stepped on every N-th step of the run, over the time since it
    /// last was (the steps between, the flow moves on and the temperatures stay):
    /// operator splitting with a heat step N times the flow's. Its own stability
    /// limit still holds (the explicit scheme sub-cycles under it). Default 1.
    #[serde(default)]
    pub every_steps: Option<u64>,
    /// No conduction between two metal particles across an open gap: over 1.2 r̄ apart
    /// with no other metal within the lattice's covering radius of their midpoint
    /// ([`super::gaps`]). Default false.
    #[serde(default)]
    pub insulating_gaps: bool,
}

const DEFAULT_SAFETY: f64 = 0.9;

pub struct ThermalStep {
    dim: usize,
    scheme: Scheme,
    safety: f64,
    implicit: ImplicitParams,
    held: Vec<bool>,
    /// `neighbour_skin`, in r0.
    skin: f64,
    /// `every_steps`.
    every: u64,
    /// `insulating_gaps`.
    gaps: bool,
    /// (material index, name) of each held material, in the order given.
    held_materials: Vec<(u8, String)>,
    /// h of a flat face of every other material (liquid where it melts) to each held
    /// one on the scene's lattice, W/m²K: held name → other name → h.
    surface: BTreeMap<String, BTreeMap<String, f64>>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ThermalState {
    pub steps: u64,
    pub substeps: u64,
    pub max_substeps: u64,
    /// Σ m h after the last step, J (J/m in 2-D).
    pub energy: f64,
    /// Σ m h at the start of the run.
    pub energy_initial: f64,
    /// Heat that flowed into each held material since the start, J.
    pub held_heat: BTreeMap<String, f64>,
    /// Heat flow into each held material over the last step, W.
    pub held_power: BTreeMap<String, f64>,
    /// Implicit scheme: Newton iterations and PCG iterations since the start, and the
    /// most of each in one step.
    pub newton_iterations: u64,
    pub max_newton_iterations: u64,
    pub solver_iterations: u64,
    pub max_solver_iterations: u64,
    /// Implicit scheme: the largest backward-Euler residual left by a step, K.
    pub residual_kelvin: f64,
    /// The smallest explicit stability limit of a step so far (Gershgorin bound), s.
    pub explicit_limit: Option<f64>,
    /// With `every_steps` > 1: the run's time since the heat was last stepped, s.
    pub pending: f64,
}

/// The state as written before `every_steps` (format 3 checkpoints of that time): no
/// pending time. Decoded only to check that the bytes are of this layout.
#[allow(dead_code)]
#[derive(Deserialize)]
#[serde(rename = "ThermalState")]
struct ThermalStateV2 {
    steps: u64,
    substeps: u64,
    max_substeps: u64,
    energy: f64,
    energy_initial: f64,
    held_heat: BTreeMap<String, f64>,
    held_power: BTreeMap<String, f64>,
    newton_iterations: u64,
    max_newton_iterations: u64,
    solver_iterations: u64,
    max_solver_iterations: u64,
    residual_kelvin: f64,
    explicit_limit: Option<f64>,
}

/// The state as written before the implicit scheme (checkpoint format 1, and format 3
/// with that layout): no solver counts, no explicit limit. Its serde name is the
/// state's, so its layout fingerprint is the one those checkpoints hold.
#[derive(Deserialize)]
#[serde(rename = "ThermalState")]
struct ThermalStateV1 {
    steps: u64,
    substeps: u64,
    max_substeps: u64,
    energy: f64,
    energy_initial: f64,
    held_heat: BTreeMap<String, f64>,
    held_power: BTreeMap<String, f64>,
}

/// `bytes` decoded whole as the old layout `T` (`which`: its place in the error).
fn decode_whole<T: serde::de::DeserializeOwned>(bytes: &[u8], which: &str) -> Result<T, String> {
    let cfg = bincode::config::standard();
    let (v, used): (T, usize) =
        bincode::serde::decode_from_slice(bytes, cfg).map_err(|e| e.to_string())?;
    if used != bytes.len() {
        return Err(format!(
            "{} bytes left over in a thermal_step state of the {which} layout",
            bytes.len() - used
        ));
    }
    Ok(v)
}

/// A [`ThermalStateV1`] in this build's encoding: the counts kept, the implicit
/// scheme's zero (an explicit run wrote it) and the explicit limit found again on the
/// next step.
fn migrate_v1(bytes: &[u8]) -> Result<Vec<u8>, String> {
    let v: ThermalStateV1 = decode_whole(bytes, "first")?;
    let s = ThermalState {
        steps: v.steps,
        substeps: v.substeps,
        max_substeps: v.max_substeps,
        energy: v.energy,
        energy_initial: v.energy_initial,
        held_heat: v.held_heat,
        held_power: v.held_power,
        ..Default::default()
    };
    bincode::serde::encode_to_vec(&s, bincode::config::standard()).map_err(|e| e.to_string())
}

/// A [`ThermalStateV2`] in this build's encoding: nothing pending (the state was
/// written by a build that stepped the heat every step). The second layout is this
/// one without its last field, and the encoding puts the fields one after the other,
/// so the bytes gain the encoded 0.
fn migrate_v2(bytes: &[u8]) -> Result<Vec<u8>, String> {
    let _: ThermalStateV2 = decode_whole(bytes, "second")?;
    let cfg = bincode::config::standard();
    let mut out = bytes.to_vec();
    out.extend(bincode::serde::encode_to_vec(0.0f64, cfg).map_err(|e| e.to_string())?);
    Ok(out)
}

/// The stage's scratch: the mold's pairs and the implicit solver's buffers.
#[derive(Default)]
pub struct ThermalScratch {
    mold: MoldPairs,
    solver: implicit::Solver,
    /// The neighbour candidates kept between steps (`neighbour_skin`).
    candidates: KeptCandidates,
}

impl ThermalStep {
    pub fn build(p: ThermalParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        let safety = p.safety.unwrap_or(DEFAULT_SAFETY);
        if !(safety > 0.0 && safety <= 1.0) {
            return Err(("safety".into(), format!("must lie in (0, 1], not {safety}")));
        }
        match p.scheme {
            Scheme::Explicit if p.solver.is_some() => {
                return Err((
                    "solver".into(),
                    "applies to `scheme: implicit` only (the explicit step solves nothing)".into(),
                ))
            }
            Scheme::Implicit if p.safety.is_some() => {
                return Err((
                    "safety".into(),
                    "applies to `scheme: explicit` only (the implicit step has no stability limit)"
                        .into(),
                ))
            }
            _ => {}
        }
        if !(0.0..=2.0).contains(&p.neighbour_skin) {
            return Err((
                "neighbour_skin".into(),
                format!("must lie in [0, 2] (r0), not {}", p.neighbour_skin),
            ));
        }
        let every = mpscast_pipeline::stage::every_steps(p.every_steps)?;
        let (c, d) = (ctx.config.kernel.re_laplacian, ctx.config.dimension);
        let (lo, hi) = (super::gaps::min_ratio(d), super::gaps::MAX_RATIO);
        if p.insulating_gaps && !(lo..=hi).contains(&c) {
            return Err((
                "insulating_gaps".into(),
                format!(
                    "needs the conduction's kernel (kernel.re_laplacian) within {lo:.2}–{hi} r0 in {d}-D, not {c}: a longer pair can have metal at its midpoint and still cross a gap, and a shorter one's lists miss what fills it"
                ),
            ));
        }
        let implicit = p.solver.clone().unwrap_or_default();
        implicit
            .check()
            .map_err(|(k, m)| (format!("solver.{k}"), m))?;
        let mut held = vec![false; ctx.materials.list.len()];
        for (i, name) in p.held.iter().enumerate() {
            let Some(m) = ctx.config.material_index(name) else {
                return Err((format!("held[{i}]"), format!("unknown material `{name}`")));
            };
            held[m as usize] = true;
        }
        let cfg = ctx.config;
        let kernel = conduction_kernel(&cfg.kernel, cfg.dimension);
        let mut surface = BTreeMap::new();
        for held_name in &p.held {
            let a = cfg.material_index(held_name).expect("checked above");
            let ma = ctx.materials.get(a);
            let mut faces = BTreeMap::new();
            for (b, mb) in ctx.materials.list.iter().enumerate() {
                if held[b] {
                    continue;
                }
                let h = flat_face_coefficient(
                    &kernel,
                    cfg.r0,
                    ma.conductivity_liquid,
                    mb.conductivity_liquid,
                    ctx.materials.resistance(a, b as u8),
                );
                tracing::info!("thermal_step: a flat face of {} loses {h:.2} W/m²K to held {held_name} at r0 = {}", mb.name, cfg.r0);
                faces.insert(mb.name.clone(), h);
            }
            surface.insert(held_name.clone(), faces);
        }
        Ok(ThermalStep {
            dim: ctx.config.dimension,
            surface,
            scheme: p.scheme,
            safety,
            implicit,
            held,
            skin: p.neighbour_skin,
            every,
            gaps: p.insulating_gaps,
            held_materials: p
                .held
                .iter()
                .map(|n| {
                    (
                        ctx.config.material_index(n).expect("checked above"),
                        n.clone(),
                    )
                })
                .collect(),
        })
    }
}

impl ThermalStep {
    /// The step's books, whichever scheme took it: the enthalpy rate, the heat into
    /// each held material, the step counts and the energy.
    fn book(
        &self,
        t: &mut ParticleTable,
        s: &mut ThermalState,
        h_start: &[f64],
        held_heat: &[f64],
        ctx: &StepContext,
        nsub: u64,
    ) {
        for i in 0..t.len() {
            t.enthalpy_rate[i] = (t.enthalpy[i] - h_start[i]) / ctx.dt;
        }
        for (m, name) in &self.held_materials {
            let heat = held_heat[*m as usize];
            *s.held_heat.get_mut(name).expect("held") += heat;
            s.held_power.insert(name.clone(), heat / ctx.dt);
        }
        s.steps += 1;
        s.substeps += nsub;
        s.max_substeps = s.max_substeps.max(nsub);
        s.energy = ctx.sum(t.total_energy_of(ctx.owned(t.len())));
    }
}

/// Pair data of one step: neighbour lists with their geometry.
#[derive(Default)]
struct Pairs {
    nl: NeighbourList,
    /// (2d/n0) S_ij / r², per entry of `nl`.
    geom: Vec<f64>,
    /// R_ij / |r_ij · n_ij|, per entry.
    resist: Vec<f64>,
    /// Each row's interface direction (d values a row, [`interface_direction`]).
    normal: Vec<f64>,
}

/// (neighbours, geometry, resistance) of one row.
pub(super) type Row<'a> = (&'a [u32], &'a [f64], &'a [f64]);

impl Pairs {
    #[inline]
    fn row(&self, i: usize) -> Row<'_> {
        let (a, b) = (self.nl.start[i], self.nl.start[i + 1]);
        (&self.nl.index[a..b], &self.geom[a..b], &self.resist[a..b])
    }
}

/// The pairs of the mold rows whose neighbours are all mold. Mold particles do not
/// move, change size or change material in any stage of this crate, so such a row's
/// list and geometry stay the same, bit for bit, as long as the cell grid does (it
/// fixes the order of each list) and no other particle comes within reach. They make
/// up most of a casting's pairs (the mold is most of its particles), and finding them
/// again each step was most of the stage's time. The cache is the stage's scratch:
/// its key covers everything the kept pairs depend on (the grid, and each mold row's
/// row, id, position, size, mass and material), so a stage that moves or changes mold
/// empties it rather than having stale geometry read; a resumed run fills it again
/// on its first step from the same numbers.
#[derive(Default)]
pub struct MoldPairs {
    /// The grids and search radii it was filled on ([`PairSearch::key`]).
    grid: Option<Vec<(Grid, f64)>>,
    /// Digest of the mold rows when it was filled (`mold_digest`).
    mold: u64,
    /// Rows whose pairs it keeps for later steps.
    kept: Vec<bool>,
    /// Every row's pairs on the step it was filled (only the kept rows' are read after).
    pairs: Pairs,
    /// The explicit-limit rate (`row_rate`) of every row on that step.
    rate: Vec<f64>,
    /// The moment correction at spacing jumps ([`super::moment`]; `None` with one
    /// spacing), with the mold digest (without row indices) it was computed for.
    moment: Option<(u64, Option<Moments>)>,
}

/// A digest of every mold row's row index (with `rows`), id, position, r0, mass and
/// material: with the row indices, what the kept pairs' lists, geometry, resistances
/// and rates are computed from; without, what the moment correction is (a table
/// compacted by a stage that removes rows keeps its mold rows in order).
fn mold_digest(t: &ParticleTable, mold: &[bool], rows: bool) -> u64 {
    // FxHash's mixing step: a change-detector, not a defence against collisions made
    // on purpose
    let mix = |h: u64, x: u64| (h.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    let d = t.dim;
    (0..t.len()).filter(|&i| mold[i]).fold(0u64, |mut h, i| {
        if rows {
            h = mix(h, i as u64);
        }
        h = mix(h, t.id[i] as u64);
        for a in 0..d {
            h = mix(h, t.position[i * d + a].to_bits());
        }
        h = mix(h, t.r0[i].to_bits());
        h = mix(h, t.mass[i].to_bits());
        mix(h, t.material[i] as u64)
    })
}

impl MoldPairs {
    /// Whether its kept rows are this step's: same grid, same mold rows.
    fn fits(&self, grid: &[(Grid, f64)], digest: u64) -> bool {
        self.grid.as_deref() == Some(grid) && self.mold == digest
    }
}

/// This step's pairs: each row's from the mold cache or found now.
pub(super) struct RowPairs<'c> {
    fresh: Pairs,
    from_cache: Vec<bool>,
    cache: &'c MoldPairs,
}

impl RowPairs<'_> {
    #[inline]
    pub(super) fn row(&self, i: usize) -> Row<'_> {
        if self.from_cache[i] {
            self.cache.pairs.row(i)
        } else {
            self.fresh.row(i)
        }
    }

    /// Row i's explicit-limit rate from the cache, if the row comes from there.
    #[inline]
    fn cached_rate(&self, i: usize) -> Option<f64> {
        self.from_cache[i].then(|| self.cache.rate[i])
    }
}

/// This step's pairs, from the mold cache where it holds them; refills the cache when
/// the grid or the mold rows changed.
#[allow(clippy::too_many_arguments)]
fn pairs<'c>(
    t: &ParticleTable,
    ctx: &StepContext,
    cache: &'c mut MoldPairs,
    skin: f64,
    gaps: bool,
    kept: &mut KeptCandidates,
    row_rate: impl Fn(usize, Row<'_>) -> f64 + Sync,
) -> RowPairs<'c> {
    let d = t.dim;
    let n = t.len();
    let kernel = conduction_kernel(ctx.kernel, d);
    // With one spacing, the step's shared grid with cells of the search radius (the
    // shrinkage stage after this one reuses it); with several, a grid per spacing
    // class, so that a fine row does not search the coarse radius.
    let shared = (ClassGrids::classes_of(&t.r0, ctx.r0, None).len() <= 1).then(|| {
        let max_r0 = t.r0.iter().cloned().fold(0.0, f64::max);
        let radius = kernel.search_radius(max_r0);
        (step_grid(t, ctx, radius), radius)
    });
    let search = match &shared {
        Some((grid, radius)) => {
            let cells: &CellList = grid;
            PairSearch::Grid(cells, *radius)
        }
        None => PairSearch::Classes(ClassGrids::build(
            &t.position,
            t.dim,
            &t.r0,
            ctx.r0,
            kernel.ratio,
            None,
        )),
    };
    let grid = search.key();
    let mold: Vec<bool> = t.kind.iter().map(|k| *k == Kind::Mold).collect();
    let digest = mold_digest(t, &mold, true);
    if !cache.fits(&grid, digest) {
        tracing::debug!(rows = n, "thermal_step: mold pairs found afresh");
        let mut nl = search.neighbours(&t.position, &t.r0, None);
        if skin > 0.0 {
            // the order of the lists from kept candidates, so that a step's sums do not
            // depend on whether it filled the cache (a resumed run fills it afresh)
            for i in 0..n {
                nl.index[nl.start[i]..nl.start[i + 1]].sort_unstable();
            }
        }
        let mut all = geometry(t, ctx, &kernel, nl, None, gaps);
        // the correction depends on the mold alone: kept while the mold is the same
        let moment_digest = mold_digest(t, &mold, false);
        let moment = match cache.moment.take() {
            Some((m, kept)) if m == moment_digest => kept,
            _ => super::moment::correction(t, &kernel, ctx.r0, &all.nl, &all.geom),
        };
        if let Some(m) = &moment {
            correct(t, &mut all, m);
        }
        *cache = MoldPairs {
            grid: Some(grid),
            mold: digest,
            kept: (0..n)
                .map(|i| mold[i] && all.nl.of(i).iter().all(|&j| mold[j as usize]))
                .collect(),
            rate: (0..n)
                .into_par_iter()
                .with_min_len(MIN_LEN)
                .map(|i| row_rate(i, all.row(i)))
                .collect(),
            pairs: all,
            moment: Some((moment_digest, moment)),
        };
        return RowPairs {
            fresh: Pairs::default(),
            from_cache: vec![true; n],
            cache,
        };
    }
    // The other rows' lists: from the candidates kept between steps (ascending row
    // order), or searched in the step's grid (its cell order).
    let reach = match &shared {
        Some((_, radius)) => Reach::Radius(*radius),
        None => Reach::Classes {
            case_r0: ctx.r0,
            ratio: kernel.ratio,
        },
    };
    let candidates = (skin > 0.0).then(|| {
        let all = vec![true; n];
        let member = || vec![true; n];
        kept.current(&t.id, &t.position, d, &t.r0, &all, member, reach, skin)
    });
    let lists = |query: &[bool]| {
        let Some(v) = candidates else {
            return search.neighbours(&t.position, &t.r0, Some(query));
        };
        let nl = v.neighbours(&t.position, &t.r0, reach, query);
        // debug builds (the tests): the kept candidates give the fresh search's pairs
        #[cfg(debug_assertions)]
        {
            let f = search.neighbours(&t.position, &t.r0, Some(query));
            crate::neighbour::assert_same_pairs(&f, &nl);
        }
        nl
    };
    // rows added since the fill (a pour) are not kept
    let mut from_cache: Vec<bool> = (0..n).map(|i| cache.kept.get(i) == Some(&true)).collect();
    let query: Vec<bool> = from_cache.iter().map(|c| !c).collect();
    let mut nl = lists(&query);
    // A kept row that another particle has come within reach of is found again: the
    // pair test is symmetric, so that row is in the newcomer's list.
    let mut touched = vec![false; n];
    for i in (0..n).filter(|&i| !mold[i]) {
        for &j in nl.of(i) {
            touched[j as usize] |= from_cache[j as usize];
        }
    }
    if touched.iter().any(|&x| x) {
        nl = nl.merge(&lists(&touched));
        for (f, &x) in from_cache.iter_mut().zip(&touched) {
            *f &= !x;
        }
    }
    let mut fresh = geometry(
        t,
        ctx,
        &kernel,
        nl,
        Some((&from_cache, &cache.pairs.normal)),
        gaps,
    );
    if let Some((_, Some(m))) = &cache.moment {
        // rows added since the correction was computed have none of their own
        correct(t, &mut fresh, m);
    }
    RowPairs {
        fresh,
        from_cache,
        cache,
    }
}

/// g'_ij of every pair of `pairs` with the moment correction `m`.
fn correct(t: &ParticleTable, pairs: &mut Pairs, m: &Moments) {
    let d = t.dim;
    let nl = &pairs.nl;
    // most rows of a step's fresh pairs (metal, air) are far from the zone: only
    // the pairs with a row in it are computed
    nl.pair_blocks(&mut pairs.geom, 1024)
        .into_par_iter()
        .for_each(|(rows, g)| {
            let base = nl.start[rows.start];
            for i in rows {
                let a = t.id[i] as usize;
                for e in nl.start[i]..nl.start[i + 1] {
                    let j = nl.index[e] as usize;
                    let b = t.id[j] as usize;
                    if m.touches(a, b) {
                        let (r, _) = separation(&t.position, d, i, j);
                        g[e - base] = m.corrected(g[e - base], a, b, &r);
                    }
                }
            }
        });
}

/// The geometry and resistance of every pair in `nl`. A row without a list here
/// (kept in the mold cache) has its interface direction from `kept_normals`.
fn geometry(
    t: &ParticleTable,
    ctx: &StepContext,
    kernel: &MixedKernel,
    nl: NeighbourList,
    kept_normals: Option<(&[bool], &[f64])>,
    gaps: bool,
) -> Pairs {
    let d = t.dim;
    let n = t.len();
    let c = 2.0 * d as f64 / kernel.lattice(ctx.r0).n0;
    let vol = t.volumes();
    // Filled in place, block of rows by block of rows: no per-step collect of a
    // million tuples (allocation and page faults were a third of the stage's time).
    // `resist` holds R_ij until the interface rows divide it by the pair's offset.
    let total = nl.index.len();
    let mut geom = vec![0.0; total];
    let mut resist = vec![0.0; total];
    const BLOCK: usize = 1024;
    let jobs = nl
        .pair_blocks(&mut geom, BLOCK)
        .into_par_iter()
        .zip(nl.pair_blocks(&mut resist, BLOCK));
    jobs.for_each(|((rows, g), (_, res))| {
        let base = nl.start[rows.start];
        for i in rows {
            for e in nl.start[i]..nl.start[i + 1] {
                let j = nl.index[e] as usize;
                let r2 = separation(&t.position, d, i, j).1;
                g[e - base] = pair_geometry(
                    kernel,
                    c,
                    r2.sqrt(),
                    r2,
                    (t.r0[i], t.r0[j]),
                    (vol[i], vol[j]),
                );
                res[e - base] = ctx.materials.resistance(t.material[i], t.material[j]);
            }
        }
    });
    if gaps {
        super::gaps::insulate_open_gaps(t, &nl, &mut geom, BLOCK);
    }
    // Only the rows with a resisting pair have an interface direction and resistances
    // to divide: a casting's interface layers, not its bulk.
    let interface: Vec<bool> = (0..n)
        .into_par_iter()
        .with_min_len(MIN_LEN)
        .map(|i| {
            resist[nl.start[i]..nl.start[i + 1]]
                .iter()
                .any(|&x| x != 0.0)
        })
        .collect();
    let mut normal = vec![0.0; n * d];
    normal
        .par_chunks_mut(d)
        .with_min_len(MIN_LEN)
        .enumerate()
        .filter(|(i, _)| interface[*i])
        .for_each(|(i, n_i)| {
            for e in (nl.start[i]..nl.start[i + 1]).filter(|&e| resist[e] != 0.0) {
                let r = separation(&t.position, d, i, nl.index[e] as usize).0;
                interface_direction(n_i, geom[e], &r[..d]);
            }
        });
    let normal_of = |j: usize| match kept_normals {
        Some((kept, cached)) if kept[j] => &cached[j * d..(j + 1) * d],
        _ => &normal[j * d..(j + 1) * d],
    };
    nl.pair_blocks(&mut resist, BLOCK)
        .into_par_iter()
        .for_each(|(rows, res)| {
            let base = nl.start[rows.start];
            for i in rows.filter(|&i| interface[i]) {
                for e in nl.start[i]..nl.start[i + 1] {
                    if res[e - base] == 0.0 {
                        continue;
                    }
                    let j = nl.index[e] as usize;
                    let (r, r2) = separation(&t.position, d, i, j);
                    let offset = interface_offset(&r[..d], r2.sqrt(), normal_of(i), normal_of(j));
                    res[e - base] /= offset;
                }
            }
        });
    Pairs {
        nl,
        geom,
        resist,
        normal,
    }
}

/// Sub-steps of the explicit conduction a step may take: beyond it the material
/// values or Δt are wrong (a run's steps take a handful), and the loop would run for
/// hours, or forever when the count overflows.
const MAX_SUBSTEPS: f64 = 1e5;

impl Stage for ThermalStep {
    type State = ThermalState;
    type Scratch = ThermalScratch;

    fn name(&self) -> &'static str {
        "thermal_step"
    }
    fn reads(&self) -> &'static [Field] {
        &[
            // which rows are mold, for the mold-pair cache
            Field::Kind,
            Field::Position,
            Field::Material,
            Field::Mass,
            Field::R0,
            Field::Enthalpy,
            Field::Temperature,
            Field::SolidFraction,
            // a metal particle on top of an air particle would exchange heat without
            // bound (the weight of eq. (8) grows as 1/r)
            Field::AirSites,
        ]
    }
    fn reach(&self, kernel: &KernelConfig) -> f64 {
        // the conduction pairs (the surface model and the moment correction read
        // the same pairs)
        conduction_kernel(kernel, self.dim).ratio
    }
    fn halo_exchanges(&self, s: &ThermalState, _k: &KernelConfig, _d: usize) -> Vec<HaloExchange> {
        let mut x = vec![HaloExchange::at_start(
            "the heat step's start",
            self.reads(),
        )];
        match self.scheme {
            // each sub-step after a step's first reads the enthalpies it changed
            Scheme::Explicit => x.push(HaloExchange::of_fields(
                "enthalpy of each further sub-step",
                &[Field::Enthalpy],
                Times::Total(s.substeps.saturating_sub(s.steps) as f64),
            )),
            Scheme::Implicit => {
                x.push(HaloExchange::of_values(
                    "PCG search direction",
                    1,
                    2,
                    Times::Total(s.solver_iterations as f64),
                ));
                // the temperatures of each Newton iterate, and its convergence test
                x.push(HaloExchange::of_values(
                    "Newton iterate's temperatures",
                    1,
                    1,
                    Times::Total(s.newton_iterations as f64),
                ));
            }
        }
        x
    }
    fn every_steps(&self) -> u64 {
        self.every
    }
    fn over_ranks(&self) -> bool {
        true
    }
    fn writes(&self) -> &'static [Field] {
        &[
            Field::Enthalpy,
            Field::Temperature,
            Field::SolidFraction,
            Field::EnthalpyRate,
        ]
    }

    fn initial_state(&self, t: &ParticleTable, _ctx: &StepContext) -> ThermalState {
        let e = t.total_energy();
        ThermalState {
            energy: e,
            energy_initial: e,
            held_heat: self
                .held_materials
                .iter()
                .map(|(_, n)| (n.clone(), 0.0))
                .collect(),
            held_power: self
                .held_materials
                .iter()
                .map(|(_, n)| (n.clone(), 0.0))
                .collect(),
            ..Default::default()
        }
    }

    fn apply(
        &self,
        t: &mut ParticleTable,
        s: &mut ThermalState,
        scratch: &mut ThermalScratch,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        // every N-th step, over the time since the last (with N = 1, 0 + Δt is Δt to
        // the bit)
        let dt = s.pending + ctx.dt;
        if !ctx.step.is_multiple_of(self.every) {
            s.pending = dt;
            return Ok(());
        }
        s.pending = 0.0;
        let ctx = &StepContext { dt, ..*ctx };
        let n = t.len();
        let mats = ctx.materials;
        let held: Vec<bool> = t.material.iter().map(|&m| self.held[m as usize]).collect();
        // Explicit limit: Δt Σ_j a_ij ≤ 1 with a_ij = geom k_ij / (m_i c_i), taking the
        // larger phase conductivity and the smaller specific heat (Gershgorin bound).
        let half_max: Vec<f64> = t
            .material
            .iter()
            .map(|&m| {
                let m = mats.get(m);
                0.5 / m.conductivity_liquid.max(m.conductivity_solid)
            })
            .collect();
        let row_rate = |i: usize, (nb, geom, resist): Row<'_>| {
            let mut sum = 0.0;
            for ((&j, &g), &res) in nb.iter().zip(geom).zip(resist) {
                // |g|: the moment correction may make a long pair's factor negative
                sum += g.abs() * series(half_max[i], half_max[j as usize], res);
            }
            sum / (t.mass[i] * mats.get(t.material[i]).min_specific_heat())
        };
        let (skin, kept) = (self.skin * ctx.r0, &mut scratch.candidates);
        let p = pairs(t, ctx, &mut scratch.mold, skin, self.gaps, kept, row_rate);
        // over ranks, the owned rows decide (a ghost's list is not whole) and every
        // rank takes the same sub-steps
        let owned = ctx.owned(n);
        let rate_max = (0..owned)
            .into_par_iter()
            .filter(|&i| !held[i])
            .map(|i| p.cached_rate(i).unwrap_or_else(|| row_rate(i, p.row(i))))
            .reduce(|| 0.0, f64::max);
        let rate_max = ctx.max(rate_max);
        if rate_max > 0.0 {
            let limit = 1.0 / rate_max;
            s.explicit_limit = Some(s.explicit_limit.map_or(limit, |l: f64| l.min(limit)));
        }
        if self.scheme == Scheme::Implicit {
            let h_start = t.enthalpy.clone();
            let step = implicit::Step {
                rows: &p,
                materials: mats,
                held: &held,
                params: &self.implicit,
                ranks: ctx.ranks,
            };
            let (r, mut held_heat) = implicit::advance(&step, t, ctx.dt, &mut scratch.solver)?;
            ctx.sums(&mut held_heat);
            self.book(t, s, &h_start, &held_heat, ctx, r.substeps);
            s.newton_iterations += r.newton_iterations;
            s.max_newton_iterations = s.max_newton_iterations.max(r.newton_iterations);
            s.solver_iterations += r.solver_iterations;
            s.max_solver_iterations = s.max_solver_iterations.max(r.solver_iterations);
            s.residual_kelvin = s.residual_kelvin.max(r.residual_kelvin);
            tracing::debug!(
                step = ctx.step,
                newton = r.newton_iterations,
                pcg = r.solver_iterations,
                sub_steps = r.substeps,
                residual_kelvin = r.residual_kelvin,
                "thermal_step: implicit step"
            );
            return Ok(());
        }
        let subs = (ctx.dt * rate_max / self.safety).ceil().max(1.0);
        if !(subs <= MAX_SUBSTEPS) {
            // the particle that sets the limit, for the diagnosis
            let worst = (0..owned)
                .filter(|&i| !held[i])
                .max_by(|&a, &b| {
                    let r = |i| p.cached_rate(i).unwrap_or_else(|| row_rate(i, p.row(i)));
                    r(a).total_cmp(&r(b))
                })
                .map(|i| vec![t.id[i]])
                .unwrap_or_default();
            return Err(StageError::new(format!(
                "the explicit heat step needs {subs:.3e} sub-steps in a step of {:.3e} s (more than {MAX_SUBSTEPS:.0e}): a conductivity far above, or a density or specific heat far below, what the lattice spacing allows; check the material values, or lower time.dt_max",
                ctx.dt
            ))
            .with_particles(worst));
        }
        let nsub = subs as u64;
        let h = ctx.dt / nsub as f64;
        let h_start = t.enthalpy.clone();
        let mut q = vec![0.0; n];
        // 0.5/k_i of each particle this sub-step
        let mut k = vec![0.0; n];
        let nmat = mats.list.len();
        let mut held_heat = vec![0.0; nmat];
        let held_rows: Vec<usize> = (0..owned).filter(|&i| held[i]).collect();
        for sub in 0..nsub {
            if sub > 0 {
                // the ghosts' enthalpies of the sub-step before are their owners'
                ctx.refresh(
                    t,
                    &[Field::Enthalpy, Field::Temperature, Field::SolidFraction],
                );
            }
            half_resistances(t, mats, &t.solid_fraction, &mut k);
            let temp = &t.temperature;
            q.par_iter_mut()
                .with_min_len(MIN_LEN)
                .enumerate()
                .for_each(|(i, qi)| {
                    let mut sum = 0.0;
                    let (nb, geom, resist) = p.row(i);
                    for (&j, (&g, &res)) in nb.iter().zip(geom.iter().zip(resist)) {
                        let j = j as usize;
                        sum += heat_flow(g, series(k[i], k[j], res), temp[j] - temp[i]);
                    }
                    *qi = sum;
                });
            for &i in &held_rows {
                held_heat[t.material[i] as usize] += q[i] * h;
            }
            let (hh, tt, ff) = (&mut t.enthalpy, &mut t.temperature, &mut t.solid_fraction);
            hh.par_iter_mut()
                .zip(tt.par_iter_mut())
                .zip(ff.par_iter_mut())
                .with_min_len(MIN_LEN)
                .enumerate()
                .for_each(|(i, ((hi, ti), fi))| {
                    if held[i] {
                        return;
                    }
                    *hi += h * q[i] / t.mass[i];
                    let (tn, fnew) = mats.get(t.material[i]).state(*hi);
                    *ti = tn;
                    *fi = fnew;
                });
        }
        ctx.sums(&mut held_heat);
        self.book(t, s, &h_start, &held_heat, ctx, nsub);
        if nsub > 1 {
            tracing::debug!(step = ctx.step, nsub, "thermal_step sub-cycles");
        }
        Ok(())
    }

    fn migrate_state(&self, from: u32, bytes: &[u8]) -> Result<Vec<u8>, String> {
        match from {
            1 => migrate_v1(bytes),
            _ => Err(format!(
                "no migration of its state from checkpoint format {from}"
            )),
        }
    }

    fn migrate_layout(&self, layout: u64, bytes: &[u8]) -> Option<Result<Vec<u8>, String>> {
        use mpscast_pipeline::layout::fingerprint;
        if layout == fingerprint::<ThermalStateV1>() {
            Some(migrate_v1(bytes))
        } else if layout == fingerprint::<ThermalStateV2>() {
            Some(migrate_v2(bytes))
        } else {
            None
        }
    }

    fn series(&self, s: &ThermalState) -> Vec<SeriesValue> {
        let held: f64 = s.held_heat.values().fold(0.0, |a, h| a + h);
        vec![SeriesValue::new(
            "held_heat",
            per_depth("J", self.dim),
            "heat that flowed into the held (fixed-temperature) materials since the start",
            held,
        )]
    }

    fn figures(&self, s: &ThermalState, scratch: &ThermalScratch) -> Figures {
        let mut f = Figures::new();
        if self.skin > 0.0 {
            f.insert(
                "neighbour_candidate_builds".into(),
                scratch.candidates.builds().into(),
            );
            f.insert(
                "neighbour_candidate_patches".into(),
                scratch.candidates.patches().into(),
            );
        }
        let scheme = match self.scheme {
            Scheme::Explicit => "explicit",
            Scheme::Implicit => "implicit",
        };
        f.insert("scheme".into(), scheme.into());
        f.insert("every_steps".into(), self.every.into());
        if let Some(l) = s.explicit_limit {
            f.insert("explicit_limit".into(), l.into());
        }
        if self.scheme == Scheme::Implicit {
            let per_step = |x: u64| x as f64 / s.steps.max(1) as f64;
            f.insert(
                "newton_iterations_per_step".into(),
                per_step(s.newton_iterations).into(),
            );
            f.insert(
                "max_newton_iterations_per_step".into(),
                s.max_newton_iterations.into(),
            );
            f.insert(
                "solver_iterations_per_step".into(),
                per_step(s.solver_iterations).into(),
            );
            f.insert(
                "max_solver_iterations_per_step".into(),
                s.max_solver_iterations.into(),
            );
            f.insert("residual_kelvin".into(), s.residual_kelvin.into());
        }
        f.insert("steps".into(), s.steps.into());
        f.insert("substeps".into(), s.substeps.into());
        f.insert("max_substeps_per_step".into(), s.max_substeps.into());
        f.insert("energy".into(), s.energy.into());
        f.insert("energy_initial".into(), s.energy_initial.into());
        let held: f64 = s.held_heat.values().fold(0.0, |a, h| a + h);
        f.insert(
            "held_heat".into(),
            serde_json::to_value(&s.held_heat).unwrap_or_default(),
        );
        f.insert(
            "held_power".into(),
            serde_json::to_value(&s.held_power).unwrap_or_default(),
        );
        f.insert(
            "surface_coefficient".into(),
            serde_json::to_value(&self.surface).unwrap_or_default(),
        );
        let scale = s.energy_initial.abs().max(f64::MIN_POSITIVE);
        f.insert(
            "energy_balance_relative".into(),
            ((s.energy - s.energy_initial + held) / scale).into(),
        );
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first layout's fingerprint is the one the checkpoints written before the
    /// implicit scheme hold (the golden checkpoints of that time recorded it).
    #[test]
    fn the_first_layout_is_recognised() {
        assert_eq!(
            mpscast_pipeline::layout::fingerprint::<ThermalStateV1>(),
            0x1aaa_940e_87cc_a350
        );
        assert_ne!(
            mpscast_pipeline::layout::fingerprint::<ThermalState>(),
            0x1aaa_940e_87cc_a350
        );
    }

    /// The second layout is the one the checkpoints written before `every_steps`
    /// hold (`mpscast checkpoint info` of a run of that build), and its bytes become
    /// the same state with nothing pending.
    #[test]
    fn the_second_layout_is_recognised_and_migrated() {
        use mpscast_pipeline::layout::fingerprint;
        assert_eq!(fingerprint::<ThermalStateV2>(), 0x5e91_03e7_1019_afbc);
        assert_ne!(fingerprint::<ThermalState>(), 0x5e91_03e7_1019_afbc);
        let mut s = ThermalState {
            steps: 7,
            substeps: 9,
            energy: 1.5,
            explicit_limit: Some(0.25),
            residual_kelvin: 1e-9,
            ..Default::default()
        };
        s.held_heat.insert("air".into(), -3.0);
        let cfg = bincode::config::standard();
        // the old layout is the new one without its last field
        let mut old = bincode::serde::encode_to_vec(&s, cfg).unwrap();
        let tail = bincode::serde::encode_to_vec(0.0f64, cfg).unwrap();
        old.truncate(old.len() - tail.len());
        let new = migrate_v2(&old).unwrap();
        let (back, _): (ThermalState, usize) =
            bincode::serde::decode_from_slice(&new, cfg).unwrap();
        assert_eq!(format!("{back:?}"), format!("{s:?}"));
        assert!(migrate_v2(&new).is_err(), "bytes left over are refused");
    }
}
