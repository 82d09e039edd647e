//! Step 4 of the flow step: the pressure Poisson equation, design eq. (10), with the
//! rows scaled by V_i = r0_i^d so that the matrix is symmetric with mixed sizes:
//!
//! ```text
//! C Σ_j S_ij (p_i − p_j) + V_i (ρ_i α/Δt²) p_i = V_i s_i,   C = 2d/(λ n0),
//! s_i = (ρ_i/Δt²)(n*_i − n0)/n0                                      (`pnd`)
//! s_i = −(ρ_i/Δt) ∇·u*_i + γ (ρ_i/Δt²)(n*_i − n0)/n0                  (`mixed`)
//! ```
//!
//! (the left side is −∇²p of the MPS Laplacian times V_i; S_ij the pair volume of
//! eq. (14); a particle of a coarser region's lattice has its own λ_i, and its row is
//! taken times λ_i/λ, so that C and the matrix's symmetry stay; α the artificial
//! compressibility, 0 by default; the source times the
//! `source_scale` coefficient). [`Ppe::ppe_row`] gives a row's coefficients,
//! [`Ppe::ppe_source`] its right-hand side, [`Ppe::assemble`] the whole system.
//! A neighbour that is a free-surface particle has p_j = 0 and only adds to the
//! diagonal: it anchors the row's pressure level.

use rayon::prelude::*;

use mpscast_pipeline::ParticleTable;

use super::params::{FlowParams, PpeSource};
use super::surface::{Kernels, PairVolumes};
use crate::neighbour::NeighbourList;
use crate::operators::separation;
use crate::solver::Csr;

/// Everything a row of the PPE is computed from, at the predicted positions.
pub struct Ppe<'a> {
    pub t: &'a ParticleTable,
    pub pos: &'a [f64],
    /// u* of every row.
    pub vel: &'a [f64],
    pub nl: &'a NeighbourList,
    pub pv: &'a PairVolumes,
    /// V_i = r0_i^d.
    pub vol: &'a [f64],
    pub liquid: &'a [bool],
    pub wall: &'a [bool],
    /// Rows whose pressure is solved (liquid and walls off the free surface).
    pub unknown: &'a [bool],
    /// The unknown's index of each solved row.
    pub index: &'a [u32],
    /// n*_i (and the asymmetry) of each row.
    pub n_star: &'a [(f64, f64)],
    pub k: &'a Kernels,
    pub p: &'a FlowParams,
    pub source: PpeSource,
    pub dt: f64,
}

impl Ppe<'_> {
    /// A particle of the pressure equation: liquid or wall.
    #[inline]
    fn row_of(&self, j: usize) -> bool {
        self.liquid[j] || self.wall[j]
    }

    /// The coefficients of row i, pushed onto `col`/`val`: the diagonal first (its
    /// Laplacian part C Σ_j S_ij), then −C S_ij of each unknown neighbour. Returns the
    /// diagonal's Laplacian part and whether a free-surface neighbour anchors the row;
    /// `None` for a particle with no neighbour in the stencil, whose row is left as
    /// p = 0 (diagonal 1).
    pub fn ppe_row(&self, i: usize, col: &mut Vec<u32>, val: &mut Vec<f64>) -> Option<(f64, bool)> {
        let c_lap = 2.0 * self.t.dim as f64 / (self.k.lambda_lap * self.k.n0_lap);
        let first = col.len();
        col.push(self.index[i]);
        val.push(0.0);
        let mut diag = 0.0;
        let mut anchored = false;
        let e0 = self.nl.start[i];
        for (e, &j) in self.nl.of(i).iter().enumerate() {
            let j = j as usize;
            if !self.row_of(j) {
                continue;
            }
            let sij = self.pv.lap()[e0 + e];
            if sij > 0.0 {
                let a = c_lap * sij;
                diag += a;
                if self.unknown[j] {
                    col.push(self.index[j]);
                    val.push(-a);
                } else {
                    anchored = true;
                }
            }
        }
        if diag == 0.0 {
            col.truncate(first + 1);
            val.truncate(first + 1);
            val[first] = 1.0;
            return None;
        }
        Some((diag, anchored))
    }

    /// ρ of row i: its own for liquid, the mean of its liquid neighbours' for a wall.
    pub fn density(&self, i: usize) -> f64 {
        if self.liquid[i] {
            return self.t.density[i];
        }
        let (mut sum, mut count) = (0.0, 0.0);
        for &j in self.nl.of(i) {
            let j = j as usize;
            if self.row_of(j) && self.liquid[j] {
                sum += self.t.density[j];
                count += 1.0;
            }
        }
        if count > 0.0 {
            sum / count
        } else {
            0.0
        }
    }

    /// The right-hand side V_i s_i of row i at density `rho`.
    pub fn ppe_source(&self, i: usize, rho: f64) -> f64 {
        let (d, dt, k) = (self.t.dim, self.dt, self.k);
        let compress = (self.n_star[i].0 - k.n0_pnd) / k.n0_pnd;
        let src = match self.source {
            PpeSource::Pnd => rho / (dt * dt) * compress,
            PpeSource::Mixed => {
                // ∇·u*_i = d/n0 Σ_j (u_j − u_i)·r_ij / |r_ij|² w_ij (fixed: u = 0)
                let mut div = 0.0;
                let near = self.pv.near(self.nl);
                let e0 = near.start[i];
                for (e, &j) in near.of(i).iter().enumerate() {
                    let j = j as usize;
                    if !self.row_of(j) {
                        continue;
                    }
                    let w = self.pv.pnd[e0 + e] / self.vol[i];
                    if w > 0.0 {
                        let (rij, r2) = separation(self.pos, d, i, j);
                        let mut du = 0.0;
                        for a in 0..d {
                            let uj = if self.liquid[j] {
                                self.vel[j * d + a]
                            } else {
                                0.0
                            };
                            let ui = if self.liquid[i] {
                                self.vel[i * d + a]
                            } else {
                                0.0
                            };
                            du += (uj - ui) * rij[a];
                        }
                        div += du / r2 * w;
                    }
                }
                -rho / dt * (d as f64 / k.n0_pnd) * div
                    + self.p.relaxation * rho / (dt * dt) * compress
            }
        };
        self.row_volume(i) * self.p.source_scale * src
    }

    /// V_i (λ_i/λ): the row of a particle on a coarser lattice is eq. (10) with its
    /// own λ_i; times λ_i/λ it keeps the one coefficient C of the symmetric matrix.
    #[inline]
    fn row_volume(&self, i: usize) -> f64 {
        self.vol[i] * self.k.lambda_scale(self.t.r0[i])
    }

    /// The matrix of the solved `rows` into `csr`, with the right-hand side, each
    /// row's anchoring and its ρ_i V_i. Rows are assembled in blocks, each into its
    /// own flat arrays, joined in order: no allocation per row, and the matrix does
    /// not depend on the thread count.
    pub fn assemble(&self, rows: &[usize], csr: &mut Csr) -> (Vec<f64>, Vec<bool>, Vec<f64>) {
        struct Block {
            col: Vec<u32>,
            val: Vec<f64>,
            /// End of each row in `col`/`val`.
            ends: Vec<usize>,
            b: Vec<f64>,
            anchored: Vec<bool>,
            mass: Vec<f64>,
        }
        let dt = self.dt;
        let m = rows.len();
        let blocks: Vec<Block> = rows
            .par_chunks(128)
            .map(|chunk| {
                // at most a diagonal and one entry per neighbour a row: no regrowth
                let cap: usize = chunk.iter().map(|&i| self.nl.of(i).len() + 1).sum();
                let mut bl = Block {
                    col: Vec::with_capacity(cap),
                    val: Vec::with_capacity(cap),
                    ends: Vec::with_capacity(chunk.len()),
                    b: Vec::with_capacity(chunk.len()),
                    anchored: Vec::with_capacity(chunk.len()),
                    mass: Vec::with_capacity(chunk.len()),
                };
                for &i in chunk {
                    let first = bl.col.len();
                    let (bi, an, rho) = match self.ppe_row(i, &mut bl.col, &mut bl.val) {
                        Some((lap, anchored)) => {
                            let rho = self.density(i);
                            bl.val[first] =
                                lap + self.row_volume(i) * rho * self.p.compressibility / (dt * dt);
                            (self.ppe_source(i, rho), anchored, rho)
                        }
                        None => (0.0, false, 0.0),
                    };
                    bl.ends.push(bl.col.len());
                    bl.b.push(bi);
                    bl.anchored.push(an);
                    bl.mass.push(rho * self.row_volume(i));
                }
                bl
            })
            .collect();
        csr.clear(m);
        let mut b = Vec::with_capacity(m);
        let mut anchored = Vec::with_capacity(m);
        let mut mass = Vec::with_capacity(m);
        for bl in blocks {
            let base = csr.col.len();
            csr.col.extend_from_slice(&bl.col);
            csr.val.extend_from_slice(&bl.val);
            csr.row_ptr.extend(bl.ends.iter().map(|e| base + e));
            b.extend_from_slice(&bl.b);
            anchored.extend_from_slice(&bl.anchored);
            mass.extend_from_slice(&bl.mass);
        }
        (b, anchored, mass)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::flow::surface::{number_density, pair_volumes, Reachable};
    use crate::operators::MixedKernel;
    use mpscast_pipeline::config::WeightKind;
    use mpscast_pipeline::{Kind, Particle};

    /// A block of `m`^d liquid particles of size `r0` at spacing `s` r0, velocity
    /// (α x, 0, 0), density ρ.
    pub(crate) fn block(
        d: usize,
        m: usize,
        r0: f64,
        s: f64,
        alpha: f64,
        rho: f64,
    ) -> ParticleTable {
        let mut t = ParticleTable::new(d);
        let count = m.pow(d as u32);
        for c in 0..count {
            let idx = [c % m, (c / m) % m, c / (m * m)];
            let x: Vec<f64> = (0..d).map(|a| (idx[a] as f64 + 0.5) * s * r0).collect();
            let mut u = vec![0.0; d];
            u[0] = alpha * x[0];
            t.push(Particle {
                kind: Kind::Liquid,
                material: 0,
                position: x,
                velocity: u,
                mass: rho * r0.powi(d as i32),
                enthalpy: 0.0,
                temperature: 0.0,
                solid_fraction: 0.0,
                density: rho,
                r0,
            });
        }
        t
    }

    /// Reference: with c_k = 1.2 and the `mps` weight only the 2d nearest neighbours
    /// are in the stencil, so eq. (10)'s row is the 5-point (7-point) difference
    /// operator times V_i/r0²: diagonal 2d w/0.2, −w/0.2 per neighbour (w = 1.2/s − 1
    /// at spacing s r0; 1 on the undisturbed lattice), and the source is
    /// V ρ/Δt² (n*/n0 − 1) with n* = 2d w (`pnd`), or −V ρ α/Δt for u = (α x, 0) on the
    /// undisturbed lattice (`mixed`: the MPS divergence of a linear field is exact
    /// there). Tolerance 1e-12 relative, interior rows, 2-D and 3-D.
    #[test]
    fn ppe_row_is_the_difference_operator_on_the_lattice() {
        let (r0, rho, dt, alpha) = (0.01, 1000.0, 1e-3, 0.3);
        for d in [2usize, 3] {
            for (spacing, source) in [
                (1.0, PpeSource::Pnd),
                (0.99, PpeSource::Pnd),
                (1.0, PpeSource::Mixed),
            ] {
                let m = 7;
                let t = block(d, m, r0, spacing, alpha, rho);
                let n = t.len();
                let kernel = MixedKernel::new(WeightKind::Mps, 1.2, d);
                let lat = kernel.lattice(r0);
                let k = Kernels {
                    pnd: kernel,
                    lap: kernel,
                    n0_pnd: lat.n0,
                    n0_lap: lat.n0,
                    lambda_lap: lat.lambda,
                    r0,
                    shift: None,
                };
                let liquid = vec![true; n];
                let reachable = Reachable {
                    t: &t,
                    flow: &liquid,
                    liquid: &liquid,
                    k: &k,
                    max_r0: r0,
                };
                let (nl, wall) = reachable.search(&t.position, true, 0.0, &mut Default::default());
                let vol = t.volumes();
                let pv = pair_volumes(&t, &t.position, &nl, &k, &vol);
                let n_star =
                    number_density(&t.position, d, &nl, &pv, &vol, |_| true, lat.n0, false);
                let index: Vec<u32> = (0..n as u32).collect();
                let mut p: FlowParams = serde_json::from_value(serde_json::json!({})).unwrap();
                p.relaxation = 0.0;
                let unknown = vec![true; n];
                let ppe = Ppe {
                    t: &t,
                    pos: &t.position,
                    vel: &t.velocity,
                    nl: &nl,
                    pv: &pv,
                    vol: &vol,
                    liquid: &liquid,
                    wall: &wall,
                    unknown: &unknown,
                    index: &index,
                    n_star: &n_star,
                    k: &k,
                    p: &p,
                    source,
                    dt,
                };
                let v = r0.powi(d as i32);
                let w = 1.2 / spacing - 1.0;
                let scale = v / (r0 * r0);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
                let mut interior = 0;
                for i in 0..n {
                    let idx = [i % m, (i / m) % m, i / (m * m)];
                    if (0..d).any(|a| idx[a] == 0 || idx[a] == m - 1) {
                        continue;
                    }
                    interior += 1;
                    let (mut col, mut val) = (vec![], vec![]);
                    let (diag, anchored) = ppe.ppe_row(i, &mut col, &mut val).unwrap();
                    assert!(!anchored);
                    assert_eq!(
                        col.len(),
                        2 * d + 1,
                        "d = {d}: the stencil is the 2d nearest"
                    );
                    assert_eq!(col[0], i as u32);
                    assert!(
                        close(diag, 2.0 * d as f64 * w / 0.2 * scale),
                        "d = {d}: diagonal {diag}"
                    );
                    for &a in &val[1..] {
                        assert!(close(a, -w / 0.2 * scale), "d = {d}: off-diagonal {a}");
                    }
                    let b = ppe.ppe_source(i, ppe.density(i));
                    let want = match source {
                        PpeSource::Pnd => v * rho / (dt * dt) * (w / 0.2 - 1.0),
                        PpeSource::Mixed => -v * rho * alpha / dt,
                    };
                    if spacing == 1.0 && source == PpeSource::Pnd {
                        // n* = n0 up to the rounding of the weight
                        let unit = v * rho / (dt * dt);
                        assert!(
                            b.abs() < 1e-12 * unit,
                            "d = {d}: source {b} on the undisturbed lattice"
                        );
                    } else {
                        assert!(
                            (b / want - 1.0).abs() < 1e-12,
                            "d = {d}, {source:?}: source {b} against {want}"
                        );
                    }
                }
                assert!(interior > 0);
            }
        }
    }
}
