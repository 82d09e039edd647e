//! A run spread over ranks (design §9): the messages ranks exchange ([`Comm`]), the
//! global sums taken in a fixed order (every rank's part gathered, then added in
//! rank order, so every rank gets the same bits whatever the transport), and what a
//! stage sees of its rank ([`Ranks`]): the rows it owns, the copies of other ranks'
//! rows near them (its ghosts), and how to refresh those copies.
//!
//! A stage that runs over ranks ([`crate::stage::Stage::over_ranks`]) computes every
//! row of its table, ghosts too, but only its owned rows' results are kept; it takes
//! any quantity that decides the step for all rows (a sub-step count, an energy
//! book) over its owned rows with a global reduction, and refreshes its ghosts
//! between inner phases that read what an earlier phase wrote.

mod ghosts;
mod threads;

pub use ghosts::{Ghosts, Ranks};
pub use threads::ThreadComm;

/// The transport between the ranks of a run: MPI in the `mpi` build, threads of one
/// process in tests ([`ThreadComm`]). Every call is collective: every rank makes the
/// same calls in the same order.
pub trait Comm: Send + Sync {
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// Every rank's `mine`, in rank order, on every rank.
    fn all_gather(&self, mine: Vec<u8>) -> Vec<Vec<u8>>;
    /// Sends `to[b]` to rank b (`to[rank]` stays here) and returns what each rank
    /// sent this one, in rank order.
    fn exchange(&self, to: Vec<Vec<u8>>) -> Vec<Vec<u8>>;
}

impl dyn Comm + '_ {
    /// Σ over ranks of each entry of `x`, added in rank order.
    pub fn sums(&self, x: &[f64]) -> Vec<f64> {
        let parts = self.all_gather(to_bytes(x));
        let mut out = vec![0.0; x.len()];
        for p in &parts {
            for (o, v) in out.iter_mut().zip(from_bytes(p)) {
                *o += v;
            }
        }
        out
    }

    pub fn sum(&self, x: f64) -> f64 {
        self.sums(&[x])[0]
    }

    /// The largest `x` of any rank (NaN if any rank's is NaN).
    pub fn max(&self, x: f64) -> f64 {
        let parts = self.all_gather(to_bytes(&[x]));
        let vals: Vec<f64> = parts.iter().map(|p| from_bytes(p)[0]).collect();
        if vals.iter().any(|v| v.is_nan()) {
            return f64::NAN;
        }
        vals.into_iter().fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether any rank's `x` is true.
    pub fn any(&self, x: bool) -> bool {
        self.all_gather(vec![x as u8]).iter().any(|b| b[0] != 0)
    }
}

/// f64 values as little-endian bytes.
pub fn to_bytes(x: &[f64]) -> Vec<u8> {
    x.iter().flat_map(|v| v.to_le_bytes()).collect()
}

pub fn from_bytes(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}
