//! `air_coupling` (design §6): air particles follow the sinking metal surface and
//! fill the pipe, so that the top of the casting keeps losing heat to air through
//! `thermal_step` (k_air and the metal–air resistance) wherever the surface goes.
//!
//! The air lives on sites of the r0 lattice inside `region` (default: the domain). A
//! site is **blocked** when a metal or mold particle is closer than `clearance` · r0;
//! metal and mold are walls for the air, and the flow never sees air. Each step (or
//! each `every_steps`-th, to go with a `thermal_step` of that cadence):
//!
//! 1. air on a blocked site moves to a free open neighbour site (upward first); if
//!    there is none, it has been pushed out: it leaves through the open top and comes
//!    back in as fresh air at `temperature` on a free open site of the top layer (the
//!    same particle, so ids stay few), or is removed when the top is full;
//! 2. open empty sites are filled level by level from the bottom: from the site above
//!    (air sinks into the space the metal leaves), or, under an overhang, from a
//!    side neighbour; a particle moves at most once per step. So the vacancy rises
//!    through the air column to the open top, and a void sealed by metal (an internal
//!    cavity under a bridge) gets no air;
//! 3. open empty sites of the region's top layer are re-seeded with air at
//!    `temperature`.
//!
//! Over ranks the stage runs on each rank's own rows (`Stage::over_own_rows`): the
//! blocked sites are any rank's, every rank takes every rank's air (its id, site and
//! energy) in id order and makes the same plan, applies it to its own air, and the
//! first rank adds the seeded air.
//!
//! The stage goes after the stages that move metal (`fill_inflow`, `flow_step`) and
//! before `thermal_step`: between them, metal sits on air it has just passed over,
//! and conduction across such a pair grows without bound as the two meet (the first
//! layer of the fast 3-D pour at r0 = 2 mm froze to room temperature in one step
//! that way). The chain check refuses another order ([`Field::AirSites`]).
//!
//! Moved air keeps its enthalpy (air carries its heat with it); vented, removed and
//! seeded air change the total energy, and all three are counted in the figures. Ids are never
//! reused, so the particles this stage may add over the run are budgeted up front
//! (`reserve` × the number of sites) for the result file; past the budget the top is
//! no longer re-seeded and the figures say so.

use serde::{Deserialize, Serialize};

use mpscast_pipeline::config::{BoxSpec, KernelConfig};
use mpscast_pipeline::material::Material;
use mpscast_pipeline::stage::{BuildContext, Figures, ParamError, AIR_FIELDS};
use mpscast_pipeline::table::Particle;
use mpscast_pipeline::{Field, Kind, ParticleTable, Stage, StageError, StepContext};

use crate::neighbour::CellList;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirParams {
    /// Name of the air material.
    pub material: String,
    /// Temperature of re-seeded air, K.
    pub temperature: f64,
    /// Where air may be (default: the domain).
    #[serde(default)]
    pub region: Option<BoxSpec>,
    /// A site is blocked by a metal or mold particle closer than this × r0.
    #[serde(default = "d_clearance")]
    pub clearance: f64,
    /// Budget of seeded particles over the run, as a multiple of the site count.
    #[serde(default = "d_reserve")]
    pub reserve: f64,
    /// Spacing of the sites and of seeded air, m: the case's r0 (the default) or the
    /// spacing of the air's region (`regions[*].r0`).
    #[serde(default)]
    pub r0: Option<f64>,
    /// N: the air is moved and re-seeded on every N-th step only (the steps whose
    /// index N divides), as for a `thermal_step` with the same `every_steps`: the air
    /// matters to the heat alone. Default 1.
    #[serde(default)]
    pub every_steps: Option<u64>,
}

fn d_clearance() -> f64 {
    0.9
}
fn d_reserve() -> f64 {
    2.0
}

pub struct AirCoupling {
    material: u8,
    temperature: f64,
    lo: [i64; 3],
    size: [usize; 3],
    clearance: f64,
    budget: u64,
    dim: usize,
    r0: f64,
    every: u64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct AirState {
    pub seeded: u64,
    pub removed: u64,
    pub moved: u64,
    /// Ids of air that left (the top was full), to come back in before new ids are
    /// spent on seeding.
    pub reservoir: Vec<u32>,
    /// Pushed-out particles that came back in at the top.
    pub vented: u64,
    /// Σ m h of removed and of seeded air, J (per unit depth in 2-D).
    pub energy_removed: f64,
    pub energy_seeded: f64,
    /// Open top sites left empty because the budget was spent.
    pub seeds_skipped: u64,
}

impl AirCoupling {
    pub fn build(p: AirParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        let c = ctx.config;
        let d = c.dimension;
        let r0 = p.r0.unwrap_or(c.r0);
        if mpscast_pipeline::config::spacing_ratio(r0, c.r0).is_none() {
            return Err((
                "r0".into(),
                mpscast_pipeline::config::spacing_error(r0, c.r0),
            ));
        }
        let Some(material) = c.material_index(&p.material) else {
            return Err((
                "material".into(),
                format!(
                    "unknown material `{}` (known: {})",
                    p.material,
                    c.material_names().join(", ")
                ),
            ));
        };
        if !(p.temperature > 0.0) {
            return Err(("temperature".into(), "must be > 0 K".into()));
        }
        if !(p.clearance > 0.0 && p.clearance <= 2.0) {
            return Err(("clearance".into(), "must lie in (0, 2]".into()));
        }
        if !(p.reserve >= 0.0) {
            return Err(("reserve".into(), "must be >= 0".into()));
        }
        let every = mpscast_pipeline::stage::every_steps(p.every_steps)?;
        let region = match p
            .region
            .clone()
            .or_else(|| c.domain.as_ref().map(|d| d.bounds()))
        {
            Some(b) => b,
            None => {
                return Err((
                    "region".into(),
                    "give `region` (or the case's `domain`): the box air may fill".into(),
                ))
            }
        };
        if region.min.len() != d || region.max.len() != d {
            return Err(("region".into(), format!("needs {d} coordinates per corner")));
        }
        let mut lo = [0i64; 3];
        let mut size = [1usize; 3];
        for a in 0..d {
            // sites (i + ½) r0 inside [min, max]
            let i0 = (region.min[a] / r0 - 0.5).ceil() as i64;
            let i1 = (region.max[a] / r0 - 0.5).floor() as i64;
            if i1 < i0 {
                return Err(("region".into(), "holds no lattice site".into()));
            }
            lo[a] = i0;
            size[a] = (i1 - i0 + 1) as usize;
        }
        let sites: usize = size.iter().product();
        Ok(AirCoupling {
            material,
            temperature: p.temperature,
            lo,
            size,
            clearance: p.clearance,
            budget: (p.reserve * sites as f64).ceil() as u64,
            dim: d,
            r0,
            every,
        })
    }

    fn sites(&self) -> usize {
        self.size.iter().product()
    }

    /// Lattice index of site s, per axis.
    fn ijk(&self, s: usize) -> [i64; 3] {
        let mut k = [0i64; 3];
        let mut r = s;
        for a in 0..3 {
            k[a] = (r % self.size[a]) as i64;
            r /= self.size[a];
        }
        k
    }

    fn site(&self, k: [i64; 3]) -> Option<usize> {
        let mut s = 0usize;
        for a in (0..3).rev() {
            if k[a] < 0 || k[a] >= self.size[a] as i64 {
                return None;
            }
            s = s * self.size[a] + k[a] as usize;
        }
        Some(s)
    }

    fn centre(&self, s: usize, out: &mut [f64]) {
        let k = self.ijk(s);
        for a in 0..self.dim {
            out[a] = ((self.lo[a] + k[a]) as f64 + 0.5) * self.r0;
        }
    }

    /// The site a position sits on, if inside the region.
    fn site_of(&self, x: &[f64]) -> Option<usize> {
        let mut k = [0i64; 3];
        for a in 0..self.dim {
            k[a] = (x[a] / self.r0 - 0.5).round() as i64 - self.lo[a];
        }
        self.site(k)
    }

    /// Whether each site has a metal or mold particle of `t` within the clearance.
    fn blocked(&self, t: &ParticleTable) -> Vec<bool> {
        let d = self.dim;
        let solid: Vec<bool> = t.kind.iter().map(|k| *k != Kind::Air).collect();
        let reach = self.clearance * self.r0;
        // Its own grid, not the step's shared one: the test needs cells of
        // `clearance` · r0, and the shared grid's cells are the Laplacian radius
        // (4 r0 by default), which would give each site (4 / 0.8)^d times as many
        // candidates to look at.
        let cl = CellList::build(&t.position, d, reach, Some(&solid));
        let mut x = vec![0.0; d];
        (0..self.sites())
            .map(|site| {
                self.centre(site, &mut x);
                let mut hit = false;
                cl.for_candidates(&x, |j| {
                    if !hit {
                        let r2: f64 = (0..d).map(|a| (t.position[j * d + a] - x[a]).powi(2)).sum();
                        hit = r2 < reach * reach;
                    }
                });
                hit
            })
            .collect()
    }

    /// What becomes of each air particle `air` (in the order they are taken) on the
    /// sites `blocked` leaves open, and the air seeded at the open top (steps 1–3 of
    /// the module's doc); the counters of `s` as it goes.
    fn plan(&self, blocked: &[bool], air: &[AirRow], s: &mut AirState, m: &Material) -> Plan {
        let d = self.dim;
        let up = d - 1;
        let ns = self.sites();
        // occupants, as indices into `air`
        let mut occupant: Vec<u32> = vec![u32::MAX; ns];
        let mut homeless = Vec::new();
        for (k, a) in air.iter().enumerate() {
            match a.site {
                Some(site) if occupant[site] == u32::MAX && !blocked[site] => {
                    occupant[site] = k as u32
                }
                _ => homeless.push(k),
            }
        }
        let mut fates = vec![Fate::Stay; air.len()];
        // 1'. displaced air: to a free open neighbour, upward first, else out
        let mut moved = vec![false; air.len()];
        let mut vented = Vec::new();
        let deltas = neighbour_offsets(d, up);
        for &k in &homeless {
            let target = air[k].site.and_then(|site| {
                deltas.iter().find_map(|&dl| {
                    self.offset(site, dl)
                        .filter(|&n| !blocked[n] && occupant[n] == u32::MAX)
                })
            });
            match target {
                Some(n) => {
                    occupant[n] = k as u32;
                    moved[k] = true;
                }
                None => vented.push(k),
            }
        }
        // 2. fill open empty sites level by level from the bottom
        let levels = self.size[up];
        let per_level = ns / levels;
        let mut side = Vec::new();
        for a in 0..d {
            if a != up {
                let mut o = [0i64; 3];
                o[a] = -1;
                side.push(o);
                o[a] = 1;
                side.push(o);
            }
        }
        let mut above = [0i64; 3];
        above[up] = 1;
        for site in 0..ns {
            if blocked[site] || occupant[site] != u32::MAX {
                continue;
            }
            let donor = match self.offset(site, above) {
                Some(a) if !blocked[a] => {
                    Some(a).filter(|&a| occupant[a] != u32::MAX && !moved[occupant[a] as usize])
                }
                // under an overhang: from a side neighbour
                _ => side.iter().find_map(|&dl| {
                    self.offset(site, dl).filter(|&n| {
                        !blocked[n] && occupant[n] != u32::MAX && !moved[occupant[n] as usize]
                    })
                }),
            };
            if let Some(from) = donor {
                let k = occupant[from] as usize;
                occupant[from] = u32::MAX;
                occupant[site] = k as u32;
                moved[k] = true;
            }
        }
        // pushed-out air re-enters at the top as fresh air, while there is room
        let fresh_h = m.enthalpy(self.temperature, true);
        let top_sites = (levels - 1) * per_level..ns;
        let mut free_top = top_sites
            .clone()
            .filter(|&site| !blocked[site] && occupant[site] == u32::MAX)
            .collect::<Vec<_>>()
            .into_iter();
        let mut vents = vec![false; air.len()];
        for &k in &vented {
            s.energy_removed += air[k].energy;
            match free_top.next() {
                Some(site) => {
                    occupant[site] = k as u32;
                    moved[k] = true;
                    vents[k] = true;
                    s.vented += 1;
                    s.energy_seeded += air[k].mass * fresh_h;
                }
                None => {
                    fates[k] = Fate::Remove;
                    s.removed += 1;
                    s.reservoir.push(air[k].id);
                }
            }
        }
        for site in 0..ns {
            let k = occupant[site];
            if k != u32::MAX && moved[k as usize] {
                let k = k as usize;
                fates[k] = if vents[k] {
                    Fate::Vent(site)
                } else {
                    Fate::Move(site)
                };
                s.moved += 1;
            }
        }
        // 3. re-seed the open top
        let mut seeds = Vec::new();
        let mut x = vec![0.0; d];
        for site in top_sites {
            if blocked[site] || occupant[site] != u32::MAX {
                continue;
            }
            let returning = if s.reservoir.is_empty() {
                None
            } else {
                Some(s.reservoir.remove(0))
            };
            if returning.is_none() && s.seeded >= self.budget {
                s.seeds_skipped += 1;
                continue;
            }
            self.centre(site, &mut x);
            let p = Particle::at_temperature(
                Kind::Air,
                self.material,
                m,
                self.temperature,
                x.clone(),
                vec![0.0; d],
                self.r0,
            );
            if returning.is_none() {
                s.seeded += 1;
            }
            s.energy_seeded += p.mass * p.enthalpy;
            seeds.push((p, returning));
        }
        Plan {
            fates,
            seeds,
            fresh_h,
        }
    }

    fn offset(&self, s: usize, delta: [i64; 3]) -> Option<usize> {
        let mut k = self.ijk(s);
        for a in 0..3 {
            k[a] += delta[a];
        }
        self.site(k)
    }
}

impl Stage for AirCoupling {
    type State = AirState;
    type Scratch = ();

    fn name(&self) -> &'static str {
        "air_coupling"
    }
    fn reads(&self) -> &'static [Field] {
        // mass and enthalpy: the energy of the air it removes and re-seeds
        &[
            Field::Kind,
            Field::Position,
            Field::R0,
            Field::Mass,
            Field::Enthalpy,
        ]
    }
    fn reach(&self, _kernel: &KernelConfig) -> f64 {
        // a site is blocked by metal or mold within the clearance
        self.clearance
    }
    fn every_steps(&self) -> u64 {
        self.every
    }
    fn idle_on(&self, step: u64) -> bool {
        !step.is_multiple_of(self.every)
    }
    fn writes(&self) -> &'static [Field] {
        // it creates and moves particles (every field the scene sets) and puts the
        // air back on sites clear of the metal
        AIR_FIELDS
    }

    fn capacity(&self) -> usize {
        self.budget as usize
    }

    fn over_ranks(&self) -> bool {
        true
    }
    fn over_own_rows(&self) -> bool {
        // it moves air anywhere on the lattice, removes and adds it
        true
    }

    fn apply(
        &self,
        t: &mut ParticleTable,
        s: &mut AirState,
        _scratch: &mut (),
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        if !ctx.step.is_multiple_of(self.every) {
            return Ok(());
        }
        let d = self.dim;
        // blocked sites, from this rank's metal and mold (over ranks, any rank's)
        let mut blocked = self.blocked(t);
        if let Some(r) = ctx.ranks {
            blocked = r.any_each(&blocked);
        }
        // the air, in table order (over ranks, every rank's in id order)
        let rows: Vec<usize> = (0..t.len()).filter(|&i| t.kind[i] == Kind::Air).collect();
        let mine: Vec<AirRow> = rows
            .iter()
            .map(|&i| AirRow {
                id: t.id[i],
                site: self.site_of(t.pos(i)),
                energy: t.mass[i] * t.enthalpy[i],
                mass: t.mass[i],
            })
            .collect();
        let air = match ctx.ranks {
            None => mine,
            Some(r) => {
                let bytes = bincode::serde::encode_to_vec(&mine, bincode::config::standard())
                    .expect("air rows encode");
                let mut all: Vec<AirRow> = r
                    .gather_all(bytes)
                    .iter()
                    .flat_map(|b| {
                        bincode::serde::decode_from_slice::<Vec<AirRow>, _>(
                            b,
                            bincode::config::standard(),
                        )
                        .expect("another rank's air rows decode")
                        .0
                    })
                    .collect();
                all.sort_by_key(|a| a.id);
                all
            }
        };
        let m = ctx.materials.get(self.material);
        let plan = self.plan(&blocked, &air, s, m);
        // this rank's rows of the plan
        let row_of: std::collections::HashMap<u32, usize> =
            rows.iter().map(|&i| (t.id[i], i)).collect();
        let mut keep = vec![true; t.len()];
        let mut x = vec![0.0; d];
        for (a, fate) in air.iter().zip(&plan.fates) {
            let Some(&i) = row_of.get(&a.id) else {
                continue;
            };
            match *fate {
                Fate::Stay => {}
                Fate::Remove => keep[i] = false,
                Fate::Move(site) | Fate::Vent(site) => {
                    if matches!(fate, Fate::Vent(_)) {
                        t.enthalpy[i] = plan.fresh_h;
                        t.temperature[i] = self.temperature;
                    }
                    self.centre(site, &mut x);
                    t.position[i * d..(i + 1) * d].copy_from_slice(&x);
                    t.velocity[i * d..(i + 1) * d].fill(0.0);
                }
            }
        }
        if keep.iter().any(|k| !k) {
            t.retain(&keep);
        }
        // the seeds: ids are the first rank's to give, the others keep count
        let first = ctx.ranks.is_none_or(|r| r.first());
        for (p, returning) in plan.seeds {
            match (first, returning) {
                (true, Some(id)) => t.push_returning(id, p),
                (true, None) => {
                    t.push(p);
                }
                (false, Some(_)) => {}
                (false, None) => t.next_id += 1,
            }
        }
        Ok(())
    }

    fn figures(&self, s: &AirState, _scratch: &()) -> Figures {
        let mut f = Figures::new();
        f.insert("sites".into(), self.sites().into());
        f.insert("seeded".into(), s.seeded.into());
        f.insert("seed_budget".into(), self.budget.into());
        f.insert("seeds_skipped".into(), s.seeds_skipped.into());
        f.insert("removed".into(), s.removed.into());
        f.insert("moves".into(), s.moved.into());
        f.insert("vented".into(), s.vented.into());
        f.insert("energy_removed".into(), s.energy_removed.into());
        f.insert("energy_seeded".into(), s.energy_seeded.into());
        f
    }
}

/// What the plan knows of an air particle.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct AirRow {
    id: u32,
    /// The site it sits on, if inside the region.
    site: Option<usize>,
    mass: f64,
    /// m h, J (per unit depth in 2-D).
    energy: f64,
}

/// What becomes of an air particle this step.
#[derive(Clone, Copy, Debug)]
enum Fate {
    Stay,
    /// To a site.
    Move(usize),
    /// Out through the top and back in, as fresh air, on a top site.
    Vent(usize),
    /// Out through the top, which is full.
    Remove,
}

/// A step of the air: each particle's fate, in the order they were given, and the
/// particles seeded at the top (with the id they come back with, if any).
struct Plan {
    fates: Vec<Fate>,
    seeds: Vec<(Particle, Option<u32>)>,
    /// The enthalpy of fresh air, J/kg.
    fresh_h: f64,
}

/// Neighbour offsets for displaced air: straight up, then the upper diagonals, then
/// sideways, then the lower ones, each group in a fixed order.
fn neighbour_offsets(d: usize, up: usize) -> Vec<[i64; 3]> {
    let mut all = Vec::new();
    let r = |a: usize| if a < d { -1i64..=1 } else { 0..=0 };
    for z in r(2) {
        for y in r(1) {
            for x in r(0) {
                let o = [x, y, z];
                if o != [0, 0, 0] {
                    all.push(o);
                }
            }
        }
    }
    all.sort_by_key(|o| {
        let lateral: i64 = (0..3).filter(|&a| a != up).map(|a| o[a].abs()).sum();
        (-o[up], lateral)
    });
    all
}
