//! `flow_step`, the semi-implicit step (design §3) in its phases: [`predictor`]
//! (eq. 9), [`surface`] (number density, walls, free surface), [`ppe`] (eq. 10) with
//! [`pockets`] (sealed liquid held at its top), the PCG solve, [`corrector`]
//! (eq. 11), and [`collision`]. `corrections` > 1 repeats the phases from the
//! predictor's on from the corrected state (Hirata & Anzai 2017); the step's
//! pressure is the sum of the passes'. Air is absent for the flow; p < 0 is clamped
//! to 0.
//!
//! [`predictor`]: super::predictor
//! [`surface`]: super::surface
//! [`ppe`]: super::ppe
//! [`pockets`]: super::pockets
//! [`corrector`]: super::corrector
//! [`collision`]: super::collision

use std::time::Instant;

use mpscast_pipeline::config::KernelConfig;
use mpscast_pipeline::stage::{BuildContext, Figures, HaloExchange, ParamError, Times};
use mpscast_pipeline::{Field, Kind, ParticleTable, Stage, StageError, StepContext};

use super::params::{FlowParams, PpeSource, SurfaceTest};
use super::state::{figures, FlowScratch, FlowState};
use super::surface::{free_surface, number_density, pair_volumes, Kernels, Reachable};
use super::{collision, corrector, pockets, ppe, predictor, shifting};
use crate::decompose::{Method, Partition};
use crate::neighbour::NeighbourList;
use crate::operators::MixedKernel;
use crate::solver::ranks::{RankedSystem, UnknownHalo};
use crate::solver::Stop;

pub struct FlowStep {
    p: FlowParams,
    dim: usize,
}

impl FlowStep {
    pub fn build(p: FlowParams, ctx: &BuildContext) -> Result<Self, ParamError> {
        Ok(FlowStep {
            p: p.validate()?,
            dim: ctx.config.dimension,
        })
    }
}

/// What every pass of a step reads: the table as the step found it and its constants.
struct StepInputs<'a> {
    t: &'a ParticleTable,
    ctx: &'a StepContext<'a>,
    k: Kernels,
    /// Particles the flow sees (all but air), and the liquid among them.
    flow: Vec<bool>,
    liquid: Vec<bool>,
    /// V_i = r0_i^d.
    vol: Vec<f64>,
    max_r0: f64,
    source: PpeSource,
}

impl StepInputs<'_> {
    /// What the step's searches are over.
    fn reachable(&self) -> Reachable<'_> {
        Reachable {
            t: self.t,
            flow: &self.flow,
            liquid: &self.liquid,
            k: &self.k,
            max_r0: self.max_r0,
        }
    }
}

impl Stage for FlowStep {
    type State = FlowState;
    type Scratch = FlowScratch;

    fn name(&self) -> &'static str {
        "flow_step"
    }
    fn reads(&self) -> &'static [Field] {
        use Field::*;
        &[
            Kind, Material, Position, Velocity, Pressure, Mass, Density, R0,
        ]
    }
    fn writes(&self) -> &'static [Field] {
        &[Field::Position, Field::Velocity, Field::Pressure]
    }
    fn spoils(&self) -> &'static [Field] {
        // the flow ignores the air and moves metal onto its sites
        &[Field::AirSites]
    }
    fn reach(&self, kernel: &KernelConfig) -> f64 {
        // the PND and Laplacian pairs, and the shifting's; the collision guard and
        // the surface test reach no farther than the PND radius
        let shift = self.p.shifting.map_or(0.0, |s| s.radius_in(self.dim));
        kernel.re_pnd.max(kernel.re_laplacian).max(shift)
    }
    fn halo_exchanges(&self, s: &FlowState, _k: &KernelConfig, d: usize) -> Vec<HaloExchange> {
        let passes = Times::EachStep(self.p.corrections as u32);
        let mut x = vec![
            HaloExchange::at_start("the step's start", self.reads()),
            // n* and the source at the predicted positions (the last pass's: the
            // corrected ones)
            HaloExchange::of_values("predicted positions and velocities", 2 * d, 0, passes),
            // which rows are cut off from every free surface: components labelled
            // across ranks (one global reduction of the labels a pass)
            HaloExchange::of_values("sealed pockets' labels", 1, 1, passes),
            // the matrix-vector product each iteration, and the two dot products
            HaloExchange::of_values(
                "PCG search direction",
                1,
                2,
                Times::Total(s.iterations as f64),
            ),
            HaloExchange::of_fields("pressure for the corrector", &[Field::Pressure], passes),
        ];
        if self.p.shifting.is_some() {
            x.push(HaloExchange::of_values(
                "corrected positions for the shifting",
                d,
                0,
                Times::EachStep(1),
            ));
        }
        // the collision guard's pairs
        x.push(HaloExchange::of_values(
            "positions and velocities for the collision guard",
            2 * d,
            0,
            Times::EachStep(1),
        ));
        x
    }

    fn over_ranks(&self) -> bool {
        true
    }

    fn max_dt(&self, t: &ParticleTable, _s: &FlowState, ctx: &StepContext) -> Option<f64> {
        let nu = (0..t.len())
            .filter(|&i| t.kind[i] == Kind::Liquid)
            .map(|i| ctx.materials.get(t.material[i]).kinematic_viscosity)
            .fold(0.0, f64::max);
        (nu > 0.0).then(|| self.p.viscous_number * ctx.r0 * ctx.r0 / nu)
    }

    fn apply(
        &self,
        t: &mut ParticleTable,
        s: &mut FlowState,
        sc: &mut FlowScratch,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let clock = Instant::now();
        let mut timer = [0.0f64; 4];
        let (d, dt) = (t.dim, ctx.dt);
        let liquid: Vec<bool> = t.kind.iter().map(|k| *k == Kind::Liquid).collect();
        // over ranks, every rank takes the step if any has liquid (its solve is theirs)
        if ctx.max(liquid.iter().any(|&l| l) as u8 as f64) == 0.0 {
            s.steps += 1;
            return Ok(());
        }
        let creep = self.p.creeps_at(ctx.time);
        let flow: Vec<bool> = t.kind.iter().map(|k| *k != Kind::Air).collect();
        let k = kernels(ctx, d, &self.p);
        let max_r0 = reach_r0(t, &flow, &liquid, ctx.r0, k.reach_ratio());
        let inp = StepInputs {
            t,
            ctx,
            k,
            vol: t.volumes(),
            flow,
            liquid,
            max_r0,
            // the creeping melt's source: see FlowParams::creep_source
            source: if creep {
                self.p.creep_source
            } else {
                self.p.ppe_source
            },
        };
        // 1. explicit viscosity and gravity at the current positions (the viscous
        // term needs the liquid rows' pairs only)
        let t0 = Instant::now();
        let skin = self.p.neighbour_skin * ctx.r0;
        let nl0 = inp
            .reachable()
            .liquid_pairs(&t.position, skin, &mut sc.candidates);
        timer[0] += t0.elapsed().as_secs_f64();
        let kappa = self.p.gravity_share(ctx.time, dt, ctx.gravity, ctx.r0);
        if creep {
            sc.last_gravity_scale = Some(kappa);
        }
        let g: Vec<f64> = ctx.gravity.iter().map(|x| x * kappa).collect();
        let (liq, k, vol) = (&inp.liquid, &inp.k, &inp.vol);
        let mut vel =
            predictor::predict_velocity(t, liq, &nl0, k, vol, ctx.materials, dt, creep, &g);
        // the pairs borrow the kept candidates, which the pass searches again
        drop(nl0);
        let mut pos = predictor::predict_position(&t.position, &vel, liq, d, dt);
        if let Some(r) = ctx.ranks {
            // a ghost's prediction is its owner's (its own neighbourhood is not whole)
            r.refresh_values(&mut vel, d);
            r.refresh_values(&mut pos, d);
        }
        let mut pressure = t.pressure.clone();
        // each pass after the first solves for the pressure that removes what the
        // passes before it left: the step's pressure is the sum of the passes'
        let mut total = (self.p.corrections > 1).then(|| vec![0.0; t.len()]);
        let mut last_nl = NeighbourList::default();
        let (mut whole, mut surface) = (None, vec![]);
        for pass in 0..self.p.corrections {
            if pass > 0 {
                pressure.iter_mut().for_each(|p| *p = 0.0);
            }
            (last_nl, whole, surface) =
                self.pass(&inp, s, sc, &mut timer, &mut pos, &mut vel, &mut pressure)?;
            if let Some(sum) = total.as_mut() {
                sum.iter_mut().zip(&pressure).for_each(|(a, p)| *a += p);
            }
        }
        // 5b. shifting, over the whole lists (they reach its radius)
        if let (Some(sp), Some(sk)) = (self.p.shifting, k.shift) {
            let nl = whole.as_ref().unwrap_or(&last_nl);
            shifting::shift(t, liq, &surface, nl, &sk, vol, sp.coefficient, &mut pos);
            if let Some(r) = ctx.ranks {
                r.refresh_values(&mut pos, d);
            }
        }
        // 6. collision guard
        let before = pos.clone();
        let (alpha, e) = (self.p.collision_distance, self.p.restitution);
        let owned = ctx.owned(t.len());
        let hits = collision::guard(
            t, &before, &mut vel, &last_nl, alpha, e, dt, &mut pos, owned,
        );
        s.collisions += ctx.sum(hits as f64) as u64;
        let StepInputs { liquid, .. } = inp;
        for i in (0..t.len()).filter(|&i| liquid[i]) {
            t.position[i * d..(i + 1) * d].copy_from_slice(&pos[i * d..(i + 1) * d]);
            t.velocity[i * d..(i + 1) * d].copy_from_slice(&vel[i * d..(i + 1) * d]);
        }
        t.pressure
            .copy_from_slice(total.as_deref().unwrap_or(&pressure));
        s.steps += 1;
        timer[3] = clock.elapsed().as_secs_f64() - timer[0] - timer[1] - timer[2];
        for (acc, x) in sc.seconds.iter_mut().zip(timer) {
            *acc += x;
        }
        Ok(())
    }

    fn figures(&self, s: &FlowState, sc: &FlowScratch) -> Figures {
        figures(s, sc)
    }

    fn migrate_state(&self, from: u32, bytes: &[u8]) -> Result<Vec<u8>, String> {
        // format 1 kept the wall seconds in the state
        match from {
            1 => super::state::migrate_v1(bytes),
            _ => Err(format!(
                "no migration of its state from checkpoint format {from}"
            )),
        }
    }
}

/// The r0 the flow's search cells are sized by: the case's r0 (or the liquid's, if
/// larger), and the largest r0 of the flow particles that can pair with a liquid
/// one. A pair has a weight within c_k max(r0_i, r0_j), so a particle farther than
/// c_k r0_j from the liquid's bounding box (and a spacing more, for the step's move)
/// has none: the coarse mold behind the wall layer (`regions[*].r0`) does not widen
/// the cells. `c` is the widest kernel's c_k (`Kernels::reach_ratio`).
fn reach_r0(t: &ParticleTable, flow: &[bool], liquid: &[bool], case_r0: f64, c: f64) -> f64 {
    let d = t.dim;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let mut base = case_r0;
    for i in (0..t.len()).filter(|&i| liquid[i]) {
        base = base.max(t.r0[i]);
        for a in 0..d {
            lo[a] = lo[a].min(t.position[i * d + a]);
            hi[a] = hi[a].max(t.position[i * d + a]);
        }
    }
    (0..t.len())
        .filter(|&i| flow[i] && t.r0[i] > base)
        .filter(|&i| {
            let reach = c * t.r0[i] + base;
            (0..d).all(|a| {
                let x = t.position[i * d + a];
                x >= lo[a] - reach && x <= hi[a] + reach
            })
        })
        .map(|i| t.r0[i])
        .fold(base, f64::max)
}

/// The kernels of the step on the scene's lattice.
fn kernels(ctx: &StepContext, d: usize, p: &FlowParams) -> Kernels {
    let pnd = MixedKernel::new(ctx.kernel.weight, ctx.kernel.re_pnd, d);
    let lap = MixedKernel::new(ctx.kernel.weight, ctx.kernel.re_laplacian, d);
    let (lp, ll) = (pnd.lattice(ctx.r0), lap.lattice(ctx.r0));
    Kernels {
        pnd,
        lap,
        n0_pnd: lp.n0,
        n0_lap: ll.n0,
        lambda_lap: ll.lambda,
        r0: ctx.r0,
        shift: p
            .shifting
            .map(|s| shifting::ShiftKernel::new(ctx.kernel.weight, s.radius_in(d), d)),
    }
}

impl FlowStep {
    /// Steps 2–5 from the predicted (or last corrected) `pos`, `vel`; returns the
    /// neighbour lists at `pos` before the correction (the PND radius's pairs and,
    /// when the step shifts, the whole lists) and the rows held at p = 0.
    #[allow(clippy::too_many_arguments)]
    fn pass(
        &self,
        inp: &StepInputs,
        s: &mut FlowState,
        sc: &mut FlowScratch,
        timer: &mut [f64; 4],
        pos: &mut [f64],
        vel: &mut [f64],
        pressure: &mut [f64],
    ) -> Result<(NeighbourList, Option<NeighbourList>, Vec<bool>), StageError> {
        let (t, k, liquid) = (inp.t, &inp.k, &inp.liquid);
        let (n, d) = (t.len(), t.dim);
        // 2–3. number density, free surface, walls at the predicted positions
        let t0 = Instant::now();
        let skin = self.p.neighbour_skin * inp.ctx.r0;
        let (nl, wall) = inp.reachable().search(pos, true, skin, &mut sc.candidates);
        timer[0] += t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let row_of = |i: usize| liquid[i] || wall[i];
        let pv = pair_volumes(t, pos, &nl, k, &inp.vol);
        let asymmetry = self.p.surface_test == SurfaceTest::NeighbourDistribution;
        let n_star = number_density(pos, d, &nl, &pv, &inp.vol, row_of, k.n0_pnd, asymmetry);
        let mut surface = free_surface(&self.p, t, &n_star, row_of, k.n0_pnd);
        let mut unknown: Vec<bool> = (0..n).map(|i| row_of(i) && !surface[i]).collect();
        let rows: Vec<usize> = (0..n).filter(|&i| unknown[i]).collect();
        let mut index = vec![u32::MAX; n];
        for (r, &i) in rows.iter().enumerate() {
            index[i] = r as u32;
        }
        // 4. the PPE, with sealed pockets held at p = 0 at their top
        let (mut b, anchored, row_mass) = ppe::Ppe {
            t,
            pos,
            vel,
            nl: &nl,
            pv: &pv,
            vol: &inp.vol,
            liquid,
            wall: &wall,
            unknown: &unknown,
            index: &index,
            n_star: &n_star,
            k,
            p: &self.p,
            source: inp.source,
            dt: inp.ctx.dt,
        }
        .assemble(&rows, &mut sc.csr);
        let mut x: Vec<f64> = rows.iter().map(|&i| pressure[i]).collect();
        let ranks = inp.ctx.ranks;
        // a rank's own unknowns come first (its rows do)
        let m_own = ranks.map_or(rows.len(), |r| rows.partition_point(|&i| i < r.owned));
        let halo = ranks.map(|r| UnknownHalo::of_unknowns(r, &unknown, &index));
        let up = pockets::unit_up(inp.ctx.gravity, d);
        // the rows held at p = 0, and how many groups over every rank
        let (tops, groups) = match (ranks, &halo) {
            (Some(r), Some(h)) => {
                let ids = pockets::pocket_tops_over_ranks(
                    &sc.csr, &anchored, m_own, h, r.comm, &rows, &t.id, liquid, pos, d, &up,
                );
                // a rank holds its own rows and its ghosts' of the tops
                let tops: Vec<usize> = (0..rows.len())
                    .filter(|&q| ids.binary_search(&t.id[rows[q]]).is_ok())
                    .collect();
                (tops, ids.len())
            }
            _ => {
                let groups = pockets::sealed_groups(&sc.csr, &anchored);
                let tops = pockets::pocket_tops(&groups, &rows, liquid, pos, d, &up);
                let n = tops.len();
                (tops, n)
            }
        };
        pockets::hold_at_zero(&mut sc.csr, &mut b, &mut x, &tops);
        for &r in &tops {
            unknown[rows[r]] = false;
            surface[rows[r]] = true;
        }
        let own_tops = tops.iter().filter(|&&q| q < m_own).count();
        s.sealed += groups as u64;
        timer[1] += t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let (tol, max_it) = (self.p.tolerance, self.p.max_iterations);
        // the volume error a residual r_i leaves: Δt² r_i / (ρ_i V_i) (a row with no
        // stencil has ρ V = 0 and r = 0)
        let dt2 = inp.ctx.dt * inp.ctx.dt;
        let scale: Vec<f64> = match self.p.volume_tolerance {
            Some(_) => row_mass[..m_own]
                .iter()
                .map(|&m| if m > 0.0 { dt2 / m } else { 0.0 })
                .collect(),
            None => vec![],
        };
        let stop = Stop {
            relative: tol,
            scaled: self.p.volume_tolerance.map(|v| (&scale[..], v)),
        };
        let kind = self.p.preconditioner;
        let rep = match (ranks, &halo) {
            (Some(r), Some(h)) => {
                let exchange = |v: &mut [f64]| h.exchange(r.comm, v);
                let sys = RankedSystem::new(&sc.csr, m_own, &exchange, r.comm);
                let (b, x) = (&b[..m_own], &mut x[..m_own]);
                sc.pcg.solve_with(&sys, None, b, x, &stop, max_it, kind)
            }
            _ => {
                // a preconditioner local to each of N blocks of rows, as on N ranks
                let local = self.p.preconditioner_blocks.filter(|&n| n > 1).map(|n| {
                    let at: Vec<f64> = rows
                        .iter()
                        .flat_map(|&i| pos[i * d..(i + 1) * d].iter().copied())
                        .collect();
                    let part = Partition::new(&at, d, n, Method::Bisection, None);
                    sc.csr.within_blocks(&part.rank)
                });
                sc.pcg
                    .solve_with(&sc.csr, local.as_ref(), &b, &mut x, &stop, max_it, kind)
            }
        };
        timer[2] += t2.elapsed().as_secs_f64();
        let m = rows.len();
        // A converged solve whose iterate is not finite, or (debug builds: one more
        // product a solve) whose true residual is far above the recursive one: the
        // matrix is not the SPD one eq. (10) gives, from a state no run reaches.
        let finite = x[..m_own].iter().all(|v| v.is_finite());
        let finite = ranks.map_or(finite, |r| !r.comm.any(!finite));
        // (over ranks the check would need every rank's rows)
        #[cfg(debug_assertions)]
        let finite = finite
            && (ranks.is_some() || {
                let bn = b.iter().map(|v| v * v).sum::<f64>().sqrt();
                let recursive = rep.relative_residual.max(tol);
                sc.csr.true_residual(&x, &b) <= 10.0 * recursive * bn.max(f64::MIN_POSITIVE)
            });
        if rep.converged && !finite {
            return Err(StageError::new(format!(
                "the pressure solve ended with a pressure that does not satisfy its equations ({m} unknowns): the state is not one the flow step can solve (non-finite or extreme positions, masses or sizes)"
            )));
        }
        s.solves += 1;
        s.iterations += rep.iterations as u64;
        s.max_iterations = s.max_iterations.max(rep.iterations as u64);
        s.last_iterations = rep.iterations as u64;
        s.last_residual = rep.relative_residual;
        let own = inp.ctx.owned(n);
        s.last_unknowns = inp.ctx.sum((m_own - own_tops) as f64) as u64;
        s.last_surface =
            inp.ctx
                .sum(surface[..own].iter().filter(|&&x| x).count() as f64) as u64;
        s.last_walls = inp
            .ctx
            .sum(wall[..own].iter().filter(|&&x| x).count() as f64) as u64;
        if !rep.converged {
            return Err(StageError::new(format!(
                "the pressure solve did not converge: relative residual {:.3e} after {} iterations (tolerance {tol:.1e}, {m} unknowns)",
                rep.relative_residual, rep.iterations
            )));
        }
        for i in 0..n {
            pressure[i] = if unknown[i] {
                x[index[i] as usize].max(0.0)
            } else {
                0.0
            };
        }
        if let Some(r) = ranks {
            r.refresh_values(pressure, 1);
        }
        // 5. corrector with the minimum-pressure gradient
        let corrected = self.p.corrected_gradient;
        let (vol, n0) = (&inp.vol, k.n0_pnd);
        corrector::correct(
            t,
            liquid,
            row_of,
            pv.near(&nl),
            &pv.pnd,
            vol,
            pressure,
            n0,
            corrected,
            inp.ctx.dt,
            pos,
            vel,
        );
        if let Some(r) = ranks {
            r.refresh_values(pos, d);
            r.refresh_values(vel, d);
        }
        // the collision guard reaches α r0 < the PND radius: the near pairs hold all
        // it can find
        let (near, whole) = pv.into_lists(nl);
        Ok((near, whole, surface))
    }
}
