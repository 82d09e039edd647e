//! The stage chain and one time step of it: the clock picks Δt (design eq. 12), every
//! stage runs in order on a copy of the state, and the result is checked for
//! non-finite values and particles outside the domain (which stop the run, or with
//! `domain.on_exit: remove` are deleted and counted). A failed step leaves the
//! previous state untouched, so the last good step can always be checkpointed.
//!
//! The stages' scratch lives in a [`Workspace`] beside the state; in debug builds
//! (and so in `cargo test`) every stage's run is audited against its declarations
//! (`pipeline/src/audit.rs`).

use rayon::prelude::*;

use crate::budget::{Estimate, Limits};
use crate::config::{BoxSpec, Case, Config, ConfigErrors, OnExit};
use crate::material::Materials;
use crate::scene;
use crate::shared::Shared;
use crate::stage::{
    BuildContext, DynStage, Field, StageRegistry, StageScratch, StageState, StepContext,
    SCENE_FIELDS,
};
use crate::table::{Kind, ParticleTable};

/// The default domain extends the regions' bounds by this × r0 on every side: the
/// default Laplacian radius (`kernel.re_laplacian` 4), the farthest any operator
/// reaches, so that a particle that leaves its region by less than a kernel radius
/// (the top of a melt that rises, a splash) is still inside, while one that flies off
/// stops the run early.
const DOMAIN_MARGIN: f64 = 4.0;

/// Everything about a run that does not change while it runs: the case and the
/// machinery built from it. All that changes is in [`RunState`].
pub struct RunSetup {
    pub case: Case,
    pub materials: Materials,
    pub domain: BoxSpec,
    pub on_exit: OnExit,
    pub gravity: Vec<f64>,
    pub stages: Vec<Box<dyn DynStage>>,
}

/// Time of output frame `k`: k·every rounded to 12 significant digits, which is the
/// double nearest the decimal a case writes (k·0.1 is 0.30000000000000004 for k = 3;
/// this gives 0.3).
pub fn grid_time(k: u64, every: f64) -> f64 {
    let t = k as f64 * every;
    format!("{t:.12e}").parse().unwrap_or(t)
}

/// The first output time after `time` by more than 1e-9 of `every` (a frame time
/// the run has reached, give or take round-off, is behind it).
pub fn next_grid_time(time: f64, every: f64) -> f64 {
    let eps = 1e-9 * every;
    let mut k = ((time + eps) / every).floor().max(0.0) as u64;
    while grid_time(k, every) <= time + eps {
        k += 1;
    }
    grid_time(k, every)
}

/// The state of a run: plain data, checkpointed whole.
#[derive(Debug)]
pub struct RunState {
    pub step: u64,
    pub time: f64,
    pub table: ParticleTable,
    pub stage_states: Vec<StageState>,
    pub removed: Removed,
}

/// The particles deleted for leaving the domain (`domain.on_exit: remove`) since
/// t = 0, and their mass.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Removed {
    pub particles: u64,
    /// kg (per metre of depth in 2-D).
    pub mass: f64,
}

/// The machinery beside a run's state: each stage's scratch (caches, solver
/// workspaces, timings). Not checkpointed; a fresh one gives the same results.
pub struct Workspace {
    scratch: Vec<StageScratch>,
    /// What the stages of a step share; emptied when positions change.
    shared: Shared,
    /// Whether stages see `shared` (false: each derives its own, for showing that
    /// sharing changes no bits).
    share: bool,
    /// Wall seconds each stage's `apply` took over the steps so far.
    seconds: Vec<f64>,
    /// What the audit keeps of the input of the stage it audits (debug builds).
    #[cfg(debug_assertions)]
    before: crate::audit::Before,
}

impl Workspace {
    /// Stage `i`'s scratch.
    pub fn scratch(&self, i: usize) -> &StageScratch {
        &self.scratch[i]
    }

    /// Whether the stages of a step share what they derive from the positions
    /// (default true); results are the same bits either way.
    pub fn share_neighbours(&mut self, share: bool) {
        self.share = share;
    }

    /// How many shared entries (neighbour grids) the steps so far have built.
    pub fn shared_builds(&self) -> u64 {
        self.shared.builds()
    }

    /// Wall seconds each stage took over the steps so far, in chain order.
    pub fn stage_seconds(&self) -> &[f64] {
        &self.seconds
    }
}

/// Why a step failed.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    #[error(
        "step {step} (t = {time:.6e} s): stage `{stage}` failed: {message}{}",
        ids(particles)
    )]
    Stage {
        step: u64,
        time: f64,
        stage: String,
        message: String,
        particles: Vec<u32>,
    },
    #[error(
        "step {step} (t = {time:.6e} s): unstable: {message}{}",
        ids(particles)
    )]
    Unstable {
        step: u64,
        time: f64,
        message: String,
        particles: Vec<u32>,
    },
}

fn ids(p: &[u32]) -> String {
    if p.is_empty() {
        String::new()
    } else {
        let shown: Vec<String> = p.iter().take(8).map(|i| i.to_string()).collect();
        let more = if p.len() > 8 {
            format!(" and {} more", p.len() - 8)
        } else {
            String::new()
        };
        format!(" (particle ids {}{more})", shown.join(", "))
    }
}

impl RunSetup {
    /// Builds materials, stages and the domain, checks the chain's field flow and
    /// builds the initial table. Every error is positioned in the case.
    pub fn prepare(
        case: Case,
        registry: &StageRegistry,
    ) -> Result<(RunSetup, ParticleTable), ConfigErrors> {
        Self::prepare_within(case, registry, &Limits::machine())
    }

    /// [`RunSetup::prepare`] with the case's size held to `limits`: a case over them
    /// is refused, with the numbers, before its scene is built.
    pub fn prepare_within(
        case: Case,
        registry: &StageRegistry,
        limits: &Limits,
    ) -> Result<(RunSetup, ParticleTable), ConfigErrors> {
        let c = &case.config;
        let materials = Materials::from_config(c);
        let bctx = BuildContext {
            config: c,
            materials: &materials,
        };
        let mut errors = Vec::new();
        let mut stages: Vec<Box<dyn DynStage>> = Vec::new();
        for (i, (name, params)) in c.stage_list().into_iter().enumerate() {
            match registry.build(name, params, &bctx) {
                None => errors.push(case.error_at(
                    &format!("stages[{i}].{name}"),
                    format!(
                        "unknown stage `{name}` (known: {})",
                        registry.names().join(", ")
                    ),
                )),
                Some(Err((key, msg))) => {
                    let path = if key.is_empty() {
                        format!("stages[{i}].{name}")
                    } else {
                        format!("stages[{i}].{name}.{key}")
                    };
                    errors.push(case.error_at(&path, msg));
                }
                Some(Ok(s)) => stages.push(s),
            }
        }
        if errors.is_empty() {
            // the scene's air sits on lattice sites clear of metal and mold; a case
            // without air has no air sites to spoil
            let has_air = c.regions.iter().any(|r| r.kind == Kind::Air)
                || stages.iter().any(|s| s.writes().contains(&Field::AirSites));
            let mut have: Vec<Field> = SCENE_FIELDS.to_vec();
            have.push(Field::AirSites);
            // which stage left a field spoiled, and which wrote each field last
            let mut spoiled: Vec<(Field, usize)> = Vec::new();
            let mut writer: Vec<(Field, usize)> = Vec::new();
            let spoilt_by_some = |f: &Field| {
                stages
                    .iter()
                    .any(|x| x.spoils().contains(f) && !x.writes().contains(f))
            };
            for (i, s) in stages.iter().enumerate() {
                for f in s.reads() {
                    if s.writes().contains(f) {
                        continue;
                    }
                    if have.contains(f) {
                        // a field that a stage spoils is fresh on the reader's steps
                        // only if its restorer works on all of them
                        let w = writer.iter().rev().find(|(g, _)| g == f).map(|&(_, j)| j);
                        if let Some(j) = w.filter(|_| spoilt_by_some(f)) {
                            let (n, m) = (s.every_steps(), stages[j].every_steps());
                            if !n.is_multiple_of(m) {
                                errors.push(case.error_at(
                                    &format!("stages[{i}].{}", s.name()),
                                    format!(
                                        "stage `{}` works every {n} steps and reads `{}`, which `{}` (stages[{j}]) restores only every {m} steps: its every_steps must be a multiple of {m} (or `{}`'s divide {n})",
                                        s.name(),
                                        f.name(),
                                        stages[j].name(),
                                        stages[j].name()
                                    ),
                                ));
                            }
                        }
                        continue;
                    }
                    let msg = match spoiled.iter().find(|(g, _)| g == f) {
                        Some(&(_, j)) => format!(
                            "stage `{}` reads `{}`, which `{}` (stages[{j}]) leaves stale and no stage between them restores{}",
                            s.name(),
                            f.name(),
                            stages[j].name(),
                            match stages.iter().find(|w| w.writes().contains(f)) {
                                Some(w) => format!(": put `{}` between them", w.name()),
                                None => String::new(),
                            }
                        ),
                        None => format!(
                            "stage `{}` reads `{}`, which neither the scene nor an earlier stage provides",
                            s.name(),
                            f.name()
                        ),
                    };
                    errors.push(case.error_at(&format!("stages[{i}].{}", s.name()), msg));
                }
                for f in s.writes() {
                    if !have.contains(f) {
                        have.push(*f);
                    }
                    spoiled.retain(|(g, _)| g != f);
                    writer.push((*f, i));
                }
                for f in s.spoils() {
                    if (*f == Field::AirSites && !has_air) || s.writes().contains(f) {
                        continue;
                    }
                    have.retain(|g| g != f);
                    spoiled.retain(|(g, _)| g != f);
                    spoiled.push((*f, i));
                }
            }
        }
        // a stage that models the whole run may appear once
        for (i, s) in stages.iter().enumerate().filter(|(_, s)| !s.repeatable()) {
            if let Some(j) = stages[..i].iter().position(|t| t.name() == s.name()) {
                errors.push(case.error_at(
                    &format!("stages[{i}].{}", s.name()),
                    format!(
                        "stage `{}` is already stages[{j}]; it may appear once",
                        s.name()
                    ),
                ));
            }
        }
        let domain = domain_of(c);
        errors.extend(
            outside_domain(c, &domain, &stages)
                .into_iter()
                .map(|(k, m)| case.error_at(&k, m)),
        );
        let added = stages.iter().map(|s| s.capacity()).sum();
        let too_big = Estimate::of(c, added).refusals(c, limits);
        let sized = too_big.is_empty();
        errors.extend(too_big.into_iter().map(|(k, m)| case.error_at(&k, m)));
        // the scene is built only when its size is within the limits
        let table = if sized {
            match scene::build(c, &materials) {
                Ok(t) => Some(t),
                Err(es) => {
                    errors.extend(es.into_iter().map(|(k, m)| case.error_at(&k, m)));
                    None
                }
            }
        } else {
            None
        };
        if !errors.is_empty() {
            return Err(ConfigErrors(errors));
        }
        let gravity = c.gravity();
        let on_exit = c.domain.as_ref().map_or(OnExit::Stop, |d| d.on_exit);
        let setup = RunSetup {
            case,
            materials,
            domain,
            on_exit,
            gravity,
            stages,
        };
        Ok((setup, table.expect("no errors")))
    }

    /// Metal present, none of it liquid, and no stage waiting to add more.
    pub fn all_solid(&self, s: &RunState) -> bool {
        let c = s.table.count_by_kind();
        c[Kind::Solid as usize] > 0
            && c[Kind::Liquid as usize] == 0
            && !self
                .stages
                .iter()
                .zip(&s.stage_states)
                .any(|(st, ss)| st.pending(ss))
    }

    /// Particles the result file must have room for.
    pub fn capacity(&self, initial: usize) -> usize {
        initial + self.stages.iter().map(|s| s.capacity()).sum::<usize>()
    }

    pub fn context(&self, step: u64, time: f64, dt: f64) -> StepContext<'_> {
        let c = &self.case.config;
        StepContext {
            step,
            time,
            dt,
            dim: c.dimension,
            r0: c.r0,
            courant: c.time.courant,
            gravity: &self.gravity,
            kernel: &c.kernel,
            materials: &self.materials,
            domain: &self.domain,
            shared: None,
            ranks: None,
        }
    }

    /// A fresh workspace for this chain.
    pub fn workspace(&self) -> Workspace {
        Workspace {
            scratch: self.stages.iter().map(|s| s.new_scratch()).collect(),
            shared: Shared::default(),
            share: true,
            seconds: vec![0.0; self.stages.len()],
            #[cfg(debug_assertions)]
            before: Default::default(),
        }
    }

    /// The state at t = 0.
    pub fn initial_state(&self, table: ParticleTable) -> RunState {
        let ctx = self.context(0, 0.0, 0.0);
        let stage_states = self
            .stages
            .iter()
            .map(|s| s.initial_state(&table, &ctx))
            .collect();
        RunState {
            step: 0,
            time: 0.0,
            table,
            stage_states,
            removed: Removed::default(),
        }
    }

    /// Δt for the next step from the Courant condition, dt_max, the stages' limits
    /// and the end time (design eq. 12). Below `time.dt_min` is an error.
    pub fn next_dt(&self, s: &RunState) -> Result<f64, StepError> {
        let (dt, limiter, umax) = self.dt_limit(s);
        if !(dt >= self.case.config.time.dt_min) {
            return Err(self.dt_too_small(s, dt, &limiter, fastest(&s.table, umax)));
        }
        Ok(dt)
    }

    /// The error of a Δt under `time.dt_min`.
    pub fn dt_too_small(
        &self,
        s: &RunState,
        dt: f64,
        limiter: &str,
        particles: Vec<u32>,
    ) -> StepError {
        StepError::Unstable {
            step: s.step + 1,
            time: s.time,
            message: format!(
                "Δt = {dt:.3e} s fell below time.dt_min = {:.3e} s, limited by {limiter}",
                self.case.config.time.dt_min
            ),
            particles,
        }
    }

    /// The largest Δt the state allows, what sets it, and the largest speed.
    pub fn dt_limit(&self, s: &RunState) -> (f64, String, f64) {
        let t = &self.case.config.time;
        let r0 = self.case.config.r0;
        let umax = max_speed(&s.table);
        let mut dt = t.dt_max;
        let mut limiter = "time.dt_max".to_string();
        if umax > 0.0 && t.courant * r0 / umax < dt {
            dt = t.courant * r0 / umax;
            limiter = format!("Courant (|u|max = {umax:.4e} m/s)");
        }
        let ctx = self.context(s.step + 1, s.time, 0.0);
        for (st, ss) in self.stages.iter().zip(&s.stage_states) {
            if let Some(lim) = st.max_dt(&s.table, ss, &ctx) {
                if lim < dt {
                    dt = lim;
                    limiter = format!("stage `{}`", st.name());
                }
            }
        }
        (dt, limiter, umax)
    }

    /// The step from `time` with Δt at most `dt`: it ends exactly on the next output
    /// time or the end time when it would pass one, so that frames sit at the
    /// output grid's times (`ds.sel(time=0.5)` finds them). A step that would leave
    /// less than itself before that time takes half the gap instead, so no sliver of
    /// a step follows. Returns Δt and the time at its end.
    pub fn landing(&self, time: f64, dt: f64) -> (f64, f64) {
        let c = &self.case.config;
        let target = next_grid_time(time, c.output.every).min(c.time.end);
        let gap = target - time;
        if gap <= dt {
            (gap, target)
        } else if gap < 2.0 * dt {
            (0.5 * gap, time + 0.5 * gap)
        } else {
            (dt, time + dt)
        }
    }

    /// One step from `from` into `to` (whose buffers are reused), with the stages'
    /// scratch in `ws`. On error `from` is still the last good state.
    pub fn step(
        &self,
        from: &RunState,
        to: &mut RunState,
        ws: &mut Workspace,
    ) -> Result<f64, StepError> {
        let (dt, end) = self.landing(from.time, self.next_dt(from)?);
        to.table.clone_from(&from.table);
        to.stage_states = self.clone_states(&from.stage_states);
        to.removed = from.removed;
        let ctx = self.context(from.step + 1, from.time, dt);
        // what the last step derived from its positions is stale
        ws.shared.clear();
        self.apply_stages(
            &mut to.table,
            &mut to.stage_states,
            ws,
            &ctx,
            |_| true,
            |_, _| {},
        )?;
        to.step = from.step + 1;
        to.time = end;
        self.check_state(to)?;
        Ok(dt)
    }

    /// Applies the stages `k` for which `which(k)` holds, in chain order, to `table`
    /// and their states, calling `before(k, table)` ahead of each (a split run's
    /// ghost refresh).
    pub fn apply_stages(
        &self,
        table: &mut ParticleTable,
        states: &mut [StageState],
        ws: &mut Workspace,
        ctx: &StepContext,
        which: impl Fn(usize) -> bool,
        mut before: impl FnMut(usize, &mut ParticleTable),
    ) -> Result<(), StepError> {
        let failed = |st: &dyn DynStage, message: String, particles: Vec<u32>| StepError::Stage {
            step: ctx.step,
            time: ctx.time,
            stage: st.name().to_string(),
            message,
            particles,
        };
        for (k, ((st, ss), sc)) in self
            .stages
            .iter()
            .zip(states.iter_mut())
            .zip(ws.scratch.iter_mut())
            .enumerate()
        {
            if !which(k) {
                continue;
            }
            before(k, table);
            let clock = std::time::Instant::now();
            let rows = table.len();
            let ctx = StepContext {
                shared: ws.share.then_some(&ws.shared),
                ..*ctx
            };
            #[cfg(debug_assertions)]
            let audited = crate::audit::audited(ctx.step);
            #[cfg(debug_assertions)]
            if audited {
                ws.before.take(st.as_ref(), table, ss, &ctx);
            }
            st.apply(table, ss, sc, &ctx)
                .map_err(|e| failed(st.as_ref(), e.message, e.particles))?;
            ws.seconds[k] += clock.elapsed().as_secs_f64();
            #[cfg(debug_assertions)]
            if audited {
                crate::audit::stage(st.as_ref(), &ws.before, (table, ss), &ctx)
                    .map_err(|m| failed(st.as_ref(), m, vec![]))?;
            }
            if st.writes().contains(&Field::Position) || table.len() != rows {
                ws.shared.clear();
            }
        }
        Ok(())
    }

    /// A copy of the stages' states `states`.
    pub fn clone_states(&self, states: &[StageState]) -> Vec<StageState> {
        self.stages
            .iter()
            .zip(states)
            .map(|(st, ss)| st.clone_state(ss))
            .collect()
    }

    /// A copy of the run's state `s`.
    pub fn clone_run(&self, s: &RunState) -> RunState {
        RunState {
            step: s.step,
            time: s.time,
            table: s.table.clone(),
            stage_states: self.clone_states(&s.stage_states),
            removed: s.removed,
        }
    }

    /// Empties what the stages of the last step derived from the positions.
    pub fn forget_shared(&self, ws: &mut Workspace) {
        ws.shared.clear();
    }

    /// `steps` steps from `s`, in memory, with a fresh workspace (a resumed
    /// checkpoint's continuation, without an output folder).
    pub fn advance(&self, mut s: RunState, steps: u64) -> Result<RunState, StepError> {
        let mut ws = self.workspace();
        let mut next = RunState {
            step: 0,
            time: 0.0,
            table: ParticleTable::new(s.table.dim),
            stage_states: vec![],
            removed: Removed::default(),
        };
        for _ in 0..steps {
            self.step(&s, &mut next, &mut ws)?;
            std::mem::swap(&mut s, &mut next);
        }
        Ok(s)
    }

    /// Whether row i is a particle (not air) outside the domain. Air leaves by its
    /// own stage's rule; a non-finite position is never outside (the state check
    /// reports it).
    fn outside(&self, t: &ParticleTable, i: usize) -> bool {
        let (d, dom) = (t.dim, &self.domain);
        t.kind[i] != Kind::Air
            && (0..d)
                .any(|a| t.position[i * d + a] < dom.min[a] || t.position[i * d + a] > dom.max[a])
    }

    /// Deletes the rows `gone` (ascending), outside the domain, and counts them in
    /// `s.removed`.
    fn remove(&self, s: &mut RunState, gone: &[usize]) {
        let t = &s.table;
        let mut keep = vec![true; t.len()];
        for &i in gone {
            keep[i] = false;
        }
        let mass: f64 = gone.iter().map(|&i| t.mass[i]).sum();
        let ids: Vec<u32> = gone.iter().take(8).map(|&i| t.id[i]).collect();
        s.removed.particles += gone.len() as u64;
        s.removed.mass += mass;
        tracing::info!(
            step = s.step,
            time = s.time,
            removed = gone.len(),
            mass,
            ?ids,
            total = s.removed.particles,
            "particles left the domain and were removed (domain.on_exit: remove)"
        );
        s.table.retain(&keep);
    }

    /// Non-finite values stop the run; particles outside the domain stop it too, or
    /// with `domain.on_exit: remove` are deleted.
    pub fn check_state(&self, s: &mut RunState) -> Result<(), StepError> {
        let t = &s.table;
        let bad: Vec<u32> = (0..t.len())
            .into_par_iter()
            .filter(|&i| {
                t.pos(i).iter().chain(t.vel(i)).any(|x| !x.is_finite())
                    || !t.pressure[i].is_finite()
                    || !t.enthalpy[i].is_finite()
                    || !t.temperature[i].is_finite()
            })
            .map(|i| t.id[i])
            .collect();
        if !bad.is_empty() {
            return Err(StepError::Unstable {
                step: s.step,
                time: s.time,
                message: "non-finite position, velocity, pressure, enthalpy or temperature".into(),
                particles: bad,
            });
        }
        let dom = &self.domain;
        let out: Vec<usize> = (0..t.len())
            .into_par_iter()
            .filter(|&i| self.outside(t, i))
            .collect();
        if !out.is_empty() && self.on_exit == OnExit::Remove {
            self.remove(s, &out);
        } else if !out.is_empty() {
            return Err(StepError::Unstable {
                step: s.step,
                time: s.time,
                message: format!(
                    "particles left the domain {:?} .. {:?} (spray or splash that may leave: `domain: {{..., on_exit: remove}}`; a casting's metal that leaves: a domain too small, or a flow going unstable)",
                    dom.min, dom.max
                ),
                particles: out.iter().map(|&i| t.id[i]).collect(),
            });
        }
        Ok(())
    }
}

/// Largest speed of a moving (liquid) particle.
pub fn max_speed(t: &ParticleTable) -> f64 {
    let d = t.dim;
    (0..t.len())
        .filter(|&i| t.kind[i] == Kind::Liquid)
        .map(|i| (0..d).map(|a| t.velocity[i * d + a].powi(2)).sum::<f64>())
        .fold(0.0f64, f64::max)
        .sqrt()
}

fn fastest(t: &ParticleTable, umax: f64) -> Vec<u32> {
    let d = t.dim;
    (0..t.len())
        .filter(|&i| {
            t.kind[i] == Kind::Liquid
                && (0..d)
                    .map(|a| t.velocity[i * d + a].powi(2))
                    .sum::<f64>()
                    .sqrt()
                    >= 0.5 * umax
        })
        .map(|i| t.id[i])
        .take(8)
        .collect()
}

/// The domain of a case: `domain`, or the regions' bounds widened by
/// [`DOMAIN_MARGIN`] r0 on every side.
pub fn domain_of(c: &Config) -> BoxSpec {
    c.domain.as_ref().map(|d| d.bounds()).unwrap_or_else(|| {
        let mut b = scene::regions_bounds(c);
        for a in 0..c.dimension {
            b.min[a] -= DOMAIN_MARGIN * c.r0;
            b.max[a] += DOMAIN_MARGIN * c.r0;
        }
        b
    })
}

/// Regions and the points stages put particles at that lie outside the domain, as
/// (key, message): a particle there would stop the run at its first step.
fn outside_domain(
    c: &Config,
    domain: &BoxSpec,
    stages: &[Box<dyn DynStage>],
) -> Vec<(String, String)> {
    let d = c.dimension;
    let mut out = Vec::new();
    let inside = |p: &[f64]| (0..d).all(|a| p[a] >= domain.min[a] && p[a] <= domain.max[a]);
    for (i, r) in c.regions.iter().enumerate() {
        let (lo, hi) = scene::bounds(&r.shape, d);
        if !(inside(&lo) && inside(&hi)) {
            out.push((
                format!("regions[{i}].shape"),
                format!(
                    "reaches outside the domain: its bounds are {lo:?} to {hi:?} m, the domain's {:?} to {:?} m",
                    domain.min, domain.max
                ),
            ));
        }
    }
    for (i, pr) in c.probes.iter().enumerate() {
        if pr.at.len() == d && !inside(&pr.at) {
            out.push((
                format!("probes[{i}].at"),
                format!(
                    "{:?} m is outside the domain {:?} to {:?} m",
                    pr.at, domain.min, domain.max
                ),
            ));
        }
    }
    for (i, s) in stages.iter().enumerate() {
        if let Some((key, p)) = s.places().into_iter().find(|(_, p)| !inside(p)) {
            out.push((
                format!("stages[{i}].{}.{key}", s.name()),
                format!(
                    "puts particles at {p:?} m, outside the domain {:?} to {:?} m",
                    domain.min, domain.max
                ),
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_times_are_the_decimals_a_case_writes() {
        assert_eq!(grid_time(3, 0.1), 0.3);
        assert_eq!(grid_time(7, 0.1), 0.7);
        assert_eq!(grid_time(0, 0.25), 0.0);
        // a time at a frame, give or take round-off, looks to the next one
        assert_eq!(next_grid_time(0.3, 0.1), 0.4);
        assert_eq!(next_grid_time(0.29999999999999, 0.1), 0.4);
        assert_eq!(next_grid_time(0.2999, 0.1), 0.3);
        assert_eq!(next_grid_time(0.0, 0.5), 0.5);
    }
}
