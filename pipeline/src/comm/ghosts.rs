//! A rank's ghosts: copies of rows that other ranks own, near enough to its own rows
//! to be read by them, appended after its owned rows; and their refresh, each owner
//! sending the current values of some columns of the rows it lent.

use std::fmt;
use std::ops::Range;

use super::{from_bytes, to_bytes, Comm};
use crate::stage::Field;
use crate::table::ParticleTable;

/// Which rows go where in a refresh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ghosts {
    /// `send[b]`: this rank's rows that rank b holds copies of, in b's order.
    pub send: Vec<Vec<usize>>,
    /// `recv[a]`: the rows of this rank's table that are copies of rank a's rows.
    pub recv: Vec<Range<usize>>,
}

/// What a stage sees of the rank it runs on.
#[derive(Clone, Copy)]
pub struct Ranks<'a> {
    pub comm: &'a dyn Comm,
    /// Rows `0..owned` are this rank's; the rest are ghosts.
    pub owned: usize,
    pub ghosts: &'a Ghosts,
}

impl fmt::Debug for Ranks<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Ranks")
            .field("rank", &self.comm.rank())
            .field("size", &self.comm.size())
            .field("owned", &self.owned)
            .finish()
    }
}

impl Ranks<'_> {
    /// Sends the owners' values of the columns `fields` to every ghost.
    pub fn refresh(&self, t: &mut ParticleTable, fields: &[Field]) {
        let to: Vec<Vec<u8>> = self
            .ghosts
            .send
            .iter()
            .map(|rows| to_bytes(&t.pack(rows, fields)))
            .collect();
        let got = self.comm.exchange(to);
        for (a, bytes) in got.iter().enumerate() {
            if a == self.comm.rank() {
                continue;
            }
            let rows: Vec<usize> = self.ghosts.recv[a].clone().collect();
            t.unpack(&rows, fields, &from_bytes(bytes));
        }
    }

    /// Sends the owners' entries of `v` (`stride` values a row, over the whole
    /// table) to every ghost: a value that is not a column (a solver's vector).
    pub fn refresh_values(&self, v: &mut [f64], stride: usize) {
        let to: Vec<Vec<u8>> = self
            .ghosts
            .send
            .iter()
            .map(|rows| {
                let x: Vec<f64> = rows
                    .iter()
                    .flat_map(|&i| v[i * stride..(i + 1) * stride].iter().copied())
                    .collect();
                to_bytes(&x)
            })
            .collect();
        let got = self.comm.exchange(to);
        for (a, bytes) in got.iter().enumerate() {
            if a == self.comm.rank() {
                continue;
            }
            let r = &self.ghosts.recv[a];
            v[r.start * stride..r.end * stride].copy_from_slice(&from_bytes(bytes));
        }
    }

    pub fn sum(&self, x: f64) -> f64 {
        self.comm.sum(x)
    }

    pub fn sums(&self, x: &[f64]) -> Vec<f64> {
        self.comm.sums(x)
    }

    pub fn max(&self, x: f64) -> f64 {
        self.comm.max(x)
    }

    /// Entry by entry, whether any rank's `x` is true (every rank's `x` as long).
    pub fn any_each(&self, x: &[bool]) -> Vec<bool> {
        let mut bits = vec![0u8; x.len().div_ceil(8)];
        for (i, _) in x.iter().enumerate().filter(|(_, &b)| b) {
            bits[i / 8] |= 1 << (i % 8);
        }
        let mut out = vec![false; x.len()];
        for part in self.comm.all_gather(bits) {
            for (i, o) in out.iter_mut().enumerate() {
                *o |= part[i / 8] & (1 << (i % 8)) != 0;
            }
        }
        out
    }

    /// Every rank's `mine`, in rank order.
    pub fn gather_all(&self, mine: Vec<u8>) -> Vec<Vec<u8>> {
        self.comm.all_gather(mine)
    }

    /// Whether this is the first rank (which gives the ids of new rows).
    pub fn first(&self) -> bool {
        self.comm.rank() == 0
    }
}
