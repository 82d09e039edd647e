//! What a chain's halo exchanges cost a step on a partition: each exchange sends its
//! bytes per particle for every halo row, one message per (receiver, sender) pair,
//! as many times a step as the stage makes it; the particles that leave their box
//! migrate with their whole row. The sums are over ranks; the busiest rank's share
//! is what a step waits for.

use mpscast_pipeline::stage::HaloExchange;

use super::{Halo, Partition};

/// One exchange of the chain with its mean count per step.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Rate {
    pub stage: &'static str,
    pub what: &'static str,
    pub bytes_per_particle: usize,
    pub reductions: u32,
    /// Mean times per step of the run.
    pub per_step: f64,
}

impl Rate {
    /// `x` of a stage with `bytes` its bytes per particle (the caller leaves out the
    /// columns no stage changes: a halo row keeps them until it leaves the halo).
    pub fn new(stage: &'static str, x: &HaloExchange, bytes: usize, per_step: f64) -> Self {
        Rate {
            stage,
            what: x.what,
            bytes_per_particle: bytes + 8 * x.values,
            reductions: x.reductions,
            per_step,
        }
    }
}

/// A step's traffic on a partition.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Traffic {
    pub ranks: usize,
    pub method: &'static str,
    /// Rows of the busiest rank over the mean, less 1.
    pub imbalance: f64,
    /// Liquid rows of the busiest rank over the mean, less 1: the flow's work is in
    /// the liquid, which a split by count does not balance.
    pub liquid_imbalance: f64,
    /// The work of the busiest rank over the mean, less 1, a row's work being its
    /// weight (the count's imbalance when every row weighs 1).
    pub work_imbalance: f64,
    /// Halo rows summed over ranks, over all rows.
    pub halo_fraction: f64,
    /// The largest halo of a rank, over that rank's own rows.
    pub halo_fraction_max: f64,
    /// The most ranks one rank receives from.
    pub neighbours_max: usize,
    /// Halo refreshes a step (Σ per_step over the exchanges).
    pub exchanges: f64,
    /// Bytes sent a step, all ranks, and by the busiest receiver.
    pub bytes: f64,
    pub bytes_max: f64,
    /// Messages a step, all ranks, and by the busiest receiver.
    pub messages: f64,
    pub messages_max: f64,
    /// Global sums a step.
    pub reductions: f64,
    /// The imbalance by count and by work of the state after the steps, each row
    /// owned by the box it lies in then (None without steps): the split's drift.
    pub drift: Option<(f64, f64)>,
    /// Rows leaving their box a step, and their bytes.
    pub migrants: f64,
    pub migrant_bytes: f64,
}

/// The traffic of `rates` over `halo`, with `migrants` rows a step of `row_bytes` each;
/// `liquid` marks the rows that flow, `work` is each row's weight.
pub fn traffic(
    part: &Partition,
    halo: &Halo,
    rates: &[Rate],
    liquid: &[bool],
    work: &[f64],
    migrants: f64,
    row_bytes: usize,
) -> Traffic {
    let counts = part.counts();
    let sizes = halo.sizes();
    let n: usize = counts.iter().sum();
    let total: usize = sizes.iter().sum();
    let per_byte: f64 = rates
        .iter()
        .map(|r| r.per_step * r.bytes_per_particle as f64)
        .sum();
    let exchanges: f64 = rates.iter().map(|r| r.per_step).sum();
    let busiest = sizes.iter().copied().max().unwrap_or(0);
    let senders = halo.from.iter().map(Vec::len).max().unwrap_or(0);
    Traffic {
        ranks: part.ranks(),
        method: part.method.name(),
        imbalance: part.imbalance(),
        liquid_imbalance: super::imbalance(&part.sums_of(|i| f64::from(u8::from(liquid[i])))),
        work_imbalance: super::imbalance(&part.sums_of(|i| work[i])),
        halo_fraction: if n > 0 { total as f64 / n as f64 } else { 0.0 },
        halo_fraction_max: sizes
            .iter()
            .zip(&counts)
            .map(|(&h, &c)| if c > 0 { h as f64 / c as f64 } else { 0.0 })
            .fold(0.0, f64::max),
        neighbours_max: senders,
        exchanges,
        bytes: total as f64 * per_byte,
        bytes_max: busiest as f64 * per_byte,
        messages: halo.messages() as f64 * exchanges,
        messages_max: senders as f64 * exchanges,
        reductions: rates.iter().map(|r| r.per_step * r.reductions as f64).sum(),
        drift: None,
        migrants,
        migrant_bytes: migrants * row_bytes as f64,
    }
}
