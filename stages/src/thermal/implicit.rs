//! The implicit heat step (`thermal_step: {scheme: implicit}`): design eq. (8) by
//! backward Euler over the same pair conductances as the explicit step,
//!
//! ```text
//! m_i (h_i − h_i⁰)/τ = Σ_j G_ij (T_j(h_j) − T_i(h_i)),   G_ij = (2d/n0) k_ij S_ij/r²,
//! ```
//!
//! with T(h) the material's enthalpy relation (design §4), and k_ij from the solid
//! fractions at the end of the step (taken from the iterate, as in a Picard step).
//!
//! T(h) is piecewise linear ([`Material::piece`]), so the equation is solved by a
//! semi-smooth Newton iteration in the enthalpy (Nochetto, Paolini & Verdi 1991; the
//! linearisation of Swaminathan & Voller 1992): on a piece with capacity C_i the
//! unknown is δT_i = δh_i / C_i; where T stays at a melting point (C infinite) δT_i is
//! zero and δh_i follows from its row after the solve. The δT rows form the symmetric
//! system
//!
//! ```text
//! (m_i C_i/τ + Σ_j G_ij) δT_i − Σ_{j free} G_ij δT_j = −R_i,
//! ```
//!
//! solved by the project's PCG. The iteration stops when no particle changed piece in
//! the last one and every row's residual R_i, in temperature (|R_i| τ/(m_i c_i)), is
//! within `newton_tolerance`: latent heat is taken up or given off only by particles
//! at their melting point, never smeared over a range.
//!
//! The step ends with the explicit form of the same update at the solved
//! temperatures, h_i = h_i⁰ + τ Σ_j G_ij (T_j − T_i)/m_i: the flows are pairwise, so
//! Σ m h is conserved to round-off whatever the solver's tolerance, and what the
//! tolerance leaves shows as the step's residual in temperature instead.

use rayon::prelude::*;
use serde::Deserialize;

use mpscast_pipeline::material::Materials;
use mpscast_pipeline::{ParticleTable, StageError};

use super::conduction::{RowPairs, MIN_LEN};
use super::pair::{half_resistances, series};
use crate::neighbour::row_blocks;
use crate::solver::ranks::RankedSystem;
use crate::solver::{Csr, Pcg, Preconditioner};
use mpscast_pipeline::comm::Ranks;

/// Rows per block when filling the matrix in parallel.
const BLOCK: usize = 1024;

/// Step halvings tried when the Newton iteration does not settle.
const MAX_HALVINGS: u32 = 6;

/// The implicit scheme's keys of `thermal_step`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImplicitParams {
    /// Relative residual ‖r‖/‖b‖ at which each PCG solve stops. Default 1e-10.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// PCG iterations before a solve counts as failed. Default 1000.
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: usize,
    /// The PCG's preconditioner. Default `jacobi`: the mass term makes the matrix
    /// diagonally dominant, and the moment correction's negative pairs can break an
    /// incomplete factorisation down.
    #[serde(default = "default_preconditioner")]
    pub preconditioner: Preconditioner,
    /// Newton iterations before the step is halved. Default 30.
    #[serde(default = "default_newton_iterations")]
    pub newton_iterations: usize,
    /// The largest residual of a row, in temperature, at which the Newton iteration
    /// stops, K. Default 1e-6.
    #[serde(default = "default_newton_tolerance")]
    pub newton_tolerance: f64,
}

impl Default for ImplicitParams {
    fn default() -> Self {
        ImplicitParams {
            tolerance: default_tolerance(),
            solver_iterations: default_solver_iterations(),
            preconditioner: default_preconditioner(),
            newton_iterations: default_newton_iterations(),
            newton_tolerance: default_newton_tolerance(),
        }
    }
}

fn default_tolerance() -> f64 {
    1e-10
}
fn default_solver_iterations() -> usize {
    1000
}
fn default_preconditioner() -> Preconditioner {
    Preconditioner::Jacobi
}
fn default_newton_iterations() -> usize {
    30
}
fn default_newton_tolerance() -> f64 {
    1e-6
}

impl ImplicitParams {
    /// The key and message of the first value out of range.
    pub fn check(&self) -> Result<(), (String, String)> {
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err((
                "tolerance".into(),
                format!("must lie in (0, 1), not {}", self.tolerance),
            ));
        }
        if !(self.newton_tolerance > 0.0 && self.newton_tolerance.is_finite()) {
            return Err((
                "newton_tolerance".into(),
                format!(
                    "must be a positive number of kelvin, not {}",
                    self.newton_tolerance
                ),
            ));
        }
        for (key, v) in [
            ("solver_iterations", self.solver_iterations),
            ("newton_iterations", self.newton_iterations),
        ] {
            if v == 0 {
                return Err((key.into(), "must be at least 1".into()));
            }
        }
        Ok(())
    }
}

/// The solver's buffers, kept between steps (scratch: nothing in them carries over).
#[derive(Default)]
pub struct Solver {
    pcg: Pcg,
    /// The δT system: the pattern of every row's pairs (diagonal first) and its values.
    matrix: Csr,
    /// G_ij at the iterate's solid fractions, per entry of `matrix` (0 on the
    /// diagonal).
    conductance: Vec<f64>,
}

/// What one step took.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepReport {
    pub substeps: u64,
    pub newton_iterations: u64,
    pub solver_iterations: u64,
    /// The largest row residual |R_i| τ/(m_i c_i) with which a Newton iteration
    /// stopped, K: what the conservative update at its end moves the state by.
    pub residual_kelvin: f64,
}

/// The fixed inputs of one step.
pub(super) struct Step<'a> {
    /// The step's pairs: their geometry (2d/n0) S_ij/r² and R_ij/r.
    pub rows: &'a RowPairs<'a>,
    pub materials: &'a Materials,
    pub held: &'a [bool],
    pub params: &'a ImplicitParams,
    /// The rank the step runs on (None: one process holds every row).
    pub ranks: Option<Ranks<'a>>,
}

/// Advances the enthalpies over `dt` by backward Euler: returns the step's figures
/// and the heat that flowed into each material's held particles (J, by material
/// index); writes h, T and f_s of every particle that is not held.
pub(super) fn advance(
    step: &Step,
    t: &mut ParticleTable,
    dt: f64,
    solver: &mut Solver,
) -> Result<(StepReport, Vec<f64>), StageError> {
    let table: &ParticleTable = t;
    assemble_pattern(table, step.rows, solver);
    let h0 = table.enthalpy.clone();
    let mut report = StepReport::default();
    for halving in 0..=MAX_HALVINGS {
        let nsub = 1u64 << halving;
        let tau = dt / nsub as f64;
        let mut h = h0.clone();
        let mut held_heat = vec![0.0; step.materials.list.len()];
        let mut settled = true;
        for _ in 0..nsub {
            match substep(
                step,
                table,
                solver,
                &mut h,
                tau,
                &mut held_heat,
                &mut report,
            )? {
                true => {}
                false => {
                    settled = false;
                    break;
                }
            }
        }
        if settled {
            report.substeps += nsub;
            let (tt, ff) = (&mut t.temperature, &mut t.solid_fraction);
            let (held, material) = (step.held, &t.material);
            t.enthalpy
                .par_iter_mut()
                .zip(tt.par_iter_mut())
                .zip(ff.par_iter_mut())
                .with_min_len(MIN_LEN)
                .enumerate()
                .for_each(|(i, ((hi, ti), fi))| {
                    if !held[i] {
                        *hi = h[i];
                        (*ti, *fi) = step.materials.get(material[i]).state(h[i]);
                    }
                });
            return Ok((report, held_heat));
        }
        tracing::debug!(
            sub_steps = 2 * nsub,
            "thermal_step: the Newton iteration did not settle; the step is halved"
        );
    }
    Err(StageError::new(format!(
        "the implicit heat step did not settle in {} Newton iterations even at 1/{} of the step of {dt:.3e} s: particles keep moving between the pieces of their enthalpy relation; lower time.dt_max or raise newton_iterations",
        step.params.newton_iterations,
        1u64 << MAX_HALVINGS
    )))
}

/// The pattern of the δT system: every row's pairs, diagonal first.
fn assemble_pattern(t: &ParticleTable, rows: &RowPairs, s: &mut Solver) {
    let n = t.len();
    let a = &mut s.matrix;
    a.clear(n);
    for i in 0..n {
        let len = rows.row(i).0.len();
        a.row_ptr.push(a.row_ptr[i] + 1 + len);
    }
    let total = a.row_ptr[n];
    a.col.resize(total, 0);
    a.val.resize(total, 0.0);
    s.conductance.clear();
    s.conductance.resize(total, 0.0);
    let ptr = &a.row_ptr;
    row_blocks(ptr, &mut a.col, BLOCK)
        .into_par_iter()
        .for_each(|(range, col)| {
            let base = ptr[range.start];
            for i in range {
                let nb = rows.row(i).0;
                let e = ptr[i] - base;
                col[e] = i as u32;
                col[e + 1..e + 1 + nb.len()].copy_from_slice(nb);
            }
        });
}

/// G_ij of every pair at the solid fractions `fs`.
fn update_conductances(step: &Step, t: &ParticleTable, fs: &[f64], s: &mut Solver) {
    let mut half = vec![0.0; t.len()];
    half_resistances(t, step.materials, fs, &mut half);
    let ptr = &s.matrix.row_ptr;
    row_blocks(ptr, &mut s.conductance, BLOCK)
        .into_par_iter()
        .for_each(|(range, g)| {
            let base = ptr[range.start];
            for i in range {
                let (nb, geom, resist) = step.rows.row(i);
                let row = &mut g[ptr[i] + 1 - base..ptr[i + 1] - base];
                for (((gij, &j), &geo), &res) in row.iter_mut().zip(nb).zip(geom).zip(resist) {
                    *gij = geo * series(half[i], half[j as usize], res);
                }
            }
        });
}

/// Σ_j G_ij (T_j − T_i) of every row, W (W/m in 2-D).
fn flows(s: &Solver, temp: &[f64], q: &mut [f64]) {
    let a = &s.matrix;
    q.par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(i, qi)| {
            let (lo, hi) = (a.row_ptr[i] + 1, a.row_ptr[i + 1]);
            let ti = temp[i];
            let mut sum = 0.0;
            for (&g, &j) in s.conductance[lo..hi].iter().zip(&a.col[lo..hi]) {
                sum += g * (temp[j as usize] - ti);
            }
            *qi = sum;
        });
}

/// Each particle's state at the enthalpies `h`.
struct Iterate {
    temp: Vec<f64>,
    fs: Vec<f64>,
    piece: Vec<u32>,
    /// The capacity of the piece; `None` on fixed rows (held, or at a melting point).
    cap: Vec<Option<f64>>,
}

/// The state at the enthalpies `h` (held particles keep the table's temperature and
/// solid fraction and count as fixed).
fn evaluate(step: &Step, t: &ParticleTable, h: &[f64]) -> Iterate {
    let rows: Vec<(f64, f64, u32, Option<f64>)> = (0..t.len())
        .into_par_iter()
        .with_min_len(MIN_LEN)
        .map(|i| {
            if step.held[i] {
                return (t.temperature[i], t.solid_fraction[i], 0, None);
            }
            let m = step.materials.get(t.material[i]);
            let (piece, cap) = m.piece(h[i]);
            let (temp, fs) = m.state(h[i]);
            (temp, fs, piece, cap)
        })
        .collect();
    let n = rows.len();
    let mut it = Iterate {
        temp: Vec::with_capacity(n),
        fs: Vec::with_capacity(n),
        piece: Vec::with_capacity(n),
        cap: Vec::with_capacity(n),
    };
    for (a, b, c, d) in rows {
        it.temp.push(a);
        it.fs.push(b);
        it.piece.push(c);
        it.cap.push(d);
    }
    it
}

/// One backward-Euler step of length `tau` from the enthalpies in `h`, which it
/// replaces by the step's end; `false` when the Newton iteration did not settle.
fn substep(
    step: &Step,
    t: &ParticleTable,
    s: &mut Solver,
    h: &mut [f64],
    tau: f64,
    held_heat: &mut [f64],
    report: &mut StepReport,
) -> Result<bool, StageError> {
    let n = t.len();
    let held = step.held;
    let p = step.params;
    // over ranks: the own rows decide, and the system is solved over every rank's
    let own = step.ranks.map_or(n, |r| r.owned);
    let h_start = h.to_vec();
    let mut x = evaluate(step, t, h);
    let mut q = vec![0.0; n];
    let mut b = vec![0.0; n];
    let mut dt_free = vec![0.0; n];
    let mut moved = true;
    let mut settled = false;
    let mut residual = f64::INFINITY;
    for solves in 0..=p.newton_iterations {
        update_conductances(step, t, &x.fs, s);
        flows(s, &x.temp, &mut q);
        // −R_i, the heat row i still lacks; zero on held rows
        let minus_r: Vec<f64> = (0..n)
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                if held[i] {
                    0.0
                } else {
                    q[i] - t.mass[i] * (h[i] - h_start[i]) / tau
                }
            })
            .collect();
        residual = (0..own)
            .into_par_iter()
            .with_min_len(MIN_LEN)
            .map(|i| {
                let c = step.materials.get(t.material[i]).min_specific_heat();
                minus_r[i].abs() * tau / (t.mass[i] * c)
            })
            .reduce(|| 0.0, f64::max);
        if let Some(r) = step.ranks {
            residual = r.max(residual);
        }
        if !moved && residual <= p.newton_tolerance {
            settled = true;
            break;
        }
        if solves == p.newton_iterations {
            break;
        }
        report.newton_iterations += 1;
        let free: Vec<bool> = x.cap.iter().map(|c| c.is_some()).collect();
        fill_values(s, t, &free, &x.cap, tau);
        for i in 0..n {
            b[i] = if free[i] { minus_r[i] } else { 0.0 };
        }
        dt_free.iter_mut().for_each(|v| *v = 0.0);
        let r = match step.ranks {
            Some(rk) => {
                // every row a rank holds is a row of the system
                let exchange = |v: &mut [f64]| rk.refresh_values(v, 1);
                let sys = RankedSystem::new(&s.matrix, own, &exchange, rk.comm);
                let r = s.pcg.solve(
                    &sys,
                    &b[..own],
                    &mut dt_free[..own],
                    p.tolerance,
                    p.solver_iterations,
                    p.preconditioner,
                );
                // a row at its melting point reads its neighbours' δT
                rk.refresh_values(&mut dt_free, 1);
                r
            }
            None => s.pcg.solve(
                &s.matrix,
                &b,
                &mut dt_free,
                p.tolerance,
                p.solver_iterations,
                p.preconditioner,
            ),
        };
        report.solver_iterations += r.iterations as u64;
        if !r.converged {
            return Err(StageError::new(format!(
                "the implicit heat step's solve did not converge in {} iterations (relative residual {:.2e}, tolerance {:.1e}): raise solver_iterations or try another preconditioner",
                r.iterations, r.relative_residual, p.tolerance
            )));
        }
        // the enthalpy change: C δT on a free row; on a row at its melting point, what
        // its row gives with δT_i = 0
        let a = &s.matrix;
        let (dt_free, cap) = (&dt_free, &x.cap);
        h.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, hi)| {
                if held[i] {
                    return;
                }
                match cap[i] {
                    Some(c) => *hi += c * dt_free[i],
                    None => {
                        let (lo, hi_e) = (a.row_ptr[i] + 1, a.row_ptr[i + 1]);
                        let mut sum = minus_r[i];
                        for (&g, &j) in s.conductance[lo..hi_e].iter().zip(&a.col[lo..hi_e]) {
                            sum += g * dt_free[j as usize];
                        }
                        *hi += tau * sum / t.mass[i];
                    }
                }
            });
        if let Some(r) = step.ranks {
            // a ghost's enthalpy is its owner's (its own row is not whole)
            r.refresh_values(h, 1);
        }
        let next = evaluate(step, t, h);
        moved = next.piece[..own]
            .iter()
            .zip(&x.piece[..own])
            .any(|(a, b)| a != b);
        if let Some(r) = step.ranks {
            moved = r.comm.any(moved);
        }
        x = next;
    }
    if !settled {
        tracing::debug!(
            residual_kelvin = residual,
            "thermal_step: Newton did not settle"
        );
        h.copy_from_slice(&h_start);
        return Ok(false);
    }
    // the conservative update at the solved temperatures, with the conductances they
    // were solved with
    for i in 0..n {
        if held[i] {
            if i < own {
                held_heat[t.material[i] as usize] += tau * q[i];
            }
        } else {
            h[i] = h_start[i] + tau * q[i] / t.mass[i];
        }
    }
    report.residual_kelvin = report.residual_kelvin.max(residual);
    Ok(true)
}

/// The δT system's values for this iteration: on a free row m_i C_i/τ + Σ_j G_ij on
/// the diagonal and −G_ij towards free rows; a fixed row is the identity.
fn fill_values(s: &mut Solver, t: &ParticleTable, free: &[bool], cap: &[Option<f64>], tau: f64) {
    let a = &mut s.matrix;
    let ptr = &a.row_ptr;
    let (col, g) = (&a.col, &s.conductance);
    row_blocks(ptr, &mut a.val, BLOCK)
        .into_par_iter()
        .for_each(|(range, val)| {
            let base = ptr[range.start];
            for i in range {
                let (d, end) = (ptr[i], ptr[i + 1]);
                if !free[i] {
                    val[d - base] = 1.0;
                    val[d + 1 - base..end - base]
                        .iter_mut()
                        .for_each(|v| *v = 0.0);
                    continue;
                }
                let mut diag = t.mass[i] * cap[i].expect("free") / tau;
                for e in d + 1..end {
                    let j = col[e] as usize;
                    diag += g[e];
                    val[e - base] = if free[j] { -g[e] } else { 0.0 };
                }
                val[d - base] = diag;
            }
        });
}
