//! A symmetric system split over ranks as an [`Operator`] over one rank's rows: the
//! rank assembles its owned rows (first) and its ghosts' rows (after them; not
//! solved), a product reads the owners' current values at the ghost columns (an
//! exchange the caller gives: of the ghost rows, or of the unknowns among them,
//! [`UnknownHalo`]), and dot
//! products and convergence tests go over every rank. The preconditioner is built on
//! the owned block alone (the couplings to other ranks dropped), so IC(0), Jacobi or
//! the multigrid is each rank's own, as in block-Jacobi methods.

use std::sync::Mutex;

use mpscast_pipeline::comm::{from_bytes, to_bytes, Comm, Ranks};

use super::pcg::{Csr, Operator};
use super::reduce::dot;

/// Which unknowns of a rank's system go where in a product: `send[b]` the owned
/// unknowns rank b reads, in b's order; `recv[a]` the places of rank a's unknowns
/// in this rank's vector (`u32::MAX`: not one of its unknowns here).
#[derive(Clone, Debug, Default)]
pub struct UnknownHalo {
    pub send: Vec<Vec<u32>>,
    pub recv: Vec<Vec<u32>>,
}

impl UnknownHalo {
    /// The halo of the rows with `unknown` set, numbered by `index`: the ghosts'
    /// flags are their owners' (a ghost far from the rank's rows may see another
    /// neighbourhood), exchanged first.
    pub fn of_unknowns(r: Ranks, unknown: &[bool], index: &[u32]) -> UnknownHalo {
        let mut flag: Vec<f64> = unknown.iter().map(|&u| u as u8 as f64).collect();
        r.refresh_values(&mut flag, 1);
        let g = r.ghosts;
        UnknownHalo {
            send: g
                .send
                .iter()
                .map(|rows| {
                    rows.iter()
                        .filter(|&&i| unknown[i])
                        .map(|&i| index[i])
                        .collect()
                })
                .collect(),
            recv: g
                .recv
                .iter()
                .map(|rows| {
                    rows.clone()
                        .filter(|&i| flag[i] != 0.0)
                        .map(|i| index[i])
                        .collect()
                })
                .collect(),
        }
    }

    /// Writes the owners' values into the ghost entries of `full`.
    pub fn exchange(&self, comm: &dyn Comm, full: &mut [f64]) {
        let to = self
            .send
            .iter()
            .map(|rows| to_bytes(&rows.iter().map(|&r| full[r as usize]).collect::<Vec<_>>()))
            .collect();
        let got = comm.exchange(to);
        for (a, bytes) in got.iter().enumerate() {
            if a == comm.rank() {
                continue;
            }
            for (&r, v) in self.recv[a].iter().zip(from_bytes(bytes)) {
                if r != u32::MAX {
                    full[r as usize] = v;
                }
            }
        }
    }
}

/// One rank's share of a system split over ranks.
pub struct RankedSystem<'a> {
    a: &'a Csr,
    owned: usize,
    block: Csr,
    exchange: &'a (dyn Fn(&mut [f64]) + Sync),
    comm: &'a dyn Comm,
    full: Mutex<Vec<f64>>,
}

impl<'a> RankedSystem<'a> {
    /// `a`: the rank's rows, its `owned` unknowns first; `exchange` writes the
    /// owners' values into the ghost entries of a vector over all of them.
    pub fn new(
        a: &'a Csr,
        owned: usize,
        exchange: &'a (dyn Fn(&mut [f64]) + Sync),
        comm: &'a dyn Comm,
    ) -> Self {
        let mut block = Csr::default();
        block.clear(owned);
        for i in 0..owned {
            for k in a.row_ptr[i]..a.row_ptr[i + 1] {
                if (a.col[k] as usize) < owned {
                    block.col.push(a.col[k]);
                    block.val.push(a.val[k]);
                }
            }
            block.row_ptr.push(block.col.len());
        }
        RankedSystem {
            a,
            owned,
            block,
            exchange,
            comm,
            full: Mutex::new(vec![0.0; a.n]),
        }
    }
}

impl Operator for RankedSystem<'_> {
    fn rows(&self) -> usize {
        self.owned
    }
    fn matvec(&self, x: &[f64], y: &mut [f64]) {
        let mut full = self.full.lock().expect("one product at a time");
        full[..self.owned].copy_from_slice(x);
        (self.exchange)(&mut full);
        let a = self.a;
        for (i, yi) in y.iter_mut().enumerate() {
            let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
            *yi = a.val[s..e]
                .iter()
                .zip(&a.col[s..e])
                .map(|(v, &c)| v * full[c as usize])
                .sum();
        }
    }
    fn diagonal(&self) -> Vec<f64> {
        self.block.diagonal()
    }
    fn csr(&self) -> Option<&Csr> {
        Some(&self.block)
    }
    fn dot(&self, a: &[f64], b: &[f64]) -> f64 {
        self.comm.sum(dot(a, b))
    }
    fn all(&self, x: bool) -> bool {
        !self.comm.any(!x)
    }
}
