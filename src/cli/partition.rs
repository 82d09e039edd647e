//! `mpscast partition CASE`: splits a case's particles over ranks as a run spread over
//! them would, and prints what a step's halo exchanges would cost on each split:
//! the halo (rows of other ranks within the chain's reach), bytes and messages a
//! step, global sums, and the particles that migrate. The exchanges are those the
//! stages declare, counted over `--steps` steps of the case (its solver iterations
//! and sub-steps as they come); nothing is sent anywhere: this measures the
//! decomposition on one machine.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Result;
use mpscast_pipeline::budget::Limits;
use mpscast_pipeline::config::KernelConfig;
use mpscast_pipeline::stage::{HaloExchange, Times};
use mpscast_pipeline::{DynStage, Field, Kind, ParticleTable, RunSetup};
use mpscast_stages::decompose::traffic::{traffic, Rate, Traffic};
use mpscast_stages::decompose::{HaloSearch, Method, Partition};

use super::bench::start_at;
use super::run::load_case;

pub struct PartitionArgs<'a> {
    pub config: &'a Path,
    pub set: &'a [String],
    pub ranks: &'a [usize],
    pub methods: &'a [Method],
    pub after: Option<f64>,
    pub steps: u64,
    pub json: bool,
    /// A liquid row's work against another row's, for the work's balance.
    pub liquid_weight: f64,
    /// Split by that work instead of by count.
    pub by_work: bool,
}

pub fn partition(a: PartitionArgs) -> Result<ExitCode> {
    if let Some(&r) = a.ranks.iter().find(|&&r| r == 0 || r > 1 << 16) {
        anyhow::bail!("--ranks {r}: a split has 1 to 65536 ranks");
    }
    if !(a.liquid_weight.is_finite() && a.liquid_weight > 0.0) {
        anyhow::bail!(
            "--liquid-weight {}: must be a positive number",
            a.liquid_weight
        );
    }
    if a.steps == 0 {
        // the scene only: a case too large to step here can still be split
        if a.after.is_some() {
            anyhow::bail!("--after needs steps to reach it: give --steps 1 or more");
        }
        let registry = mpscast_stages::registry();
        let (setup, table) =
            RunSetup::prepare_within(load_case(Some(a.config), a.set)?, &registry, &Limits::NONE)?;
        let split = Split {
            before: &table,
            time: 0.0,
            reach: halo_reach(&setup.stages, &setup.case.config.kernel),
            rates: vec![],
            stepped: None,
        };
        return split.print(&a, setup.case.config.r0);
    }
    let mut set = a.set.to_vec();
    set.push("output.every=1e9".into());
    let tmp = std::env::temp_dir().join(format!("mpscast-partition-{}", std::process::id()));
    let (mut runner, from, _) = start_at(a.config, &set, a.steps, a.after, &tmp)?;
    let (before, t_split) = (runner.state.table.clone(), runner.state.time);
    let states = runner.setup.clone_states(&runner.state.stage_states);
    let summary = runner.run(&AtomicBool::new(false), &mut |_| {});
    let _ = std::fs::remove_dir_all(&tmp);
    let summary = summary?;
    let (to, steps) = (summary.steps, summary.steps - from);
    let (stages, after) = (&runner.setup.stages, &runner.state);
    let config = &runner.setup.case.config;
    let (d, kernel) = (before.dim, &config.kernel);
    // each stage's exchanges with the counts before and after the steps
    let exchanges: Vec<(Vec<HaloExchange>, Vec<HaloExchange>)> = stages
        .iter()
        .zip(&states)
        .zip(&after.stage_states)
        .map(|((s, st0), st1)| {
            (
                s.halo_exchanges(st0, kernel, d),
                s.halo_exchanges(st1, kernel, d),
            )
        })
        .collect();
    let fresh = start_bytes(stages, &exchanges, d, from, to);
    let mut rates = Vec::new();
    for ((s, (x0, x1)), start) in stages.iter().zip(&exchanges).zip(&fresh) {
        let worked = (from + 1..=to)
            .filter(|k| k.is_multiple_of(s.every_steps()))
            .count();
        for (e0, e1) in x0.iter().zip(x1) {
            let times = match (e0.times, e1.times) {
                (Times::EachStep(n), _) => n as f64 * worked as f64,
                (Times::Total(a), Times::Total(b)) => b - a,
                (Times::Total(_), _) => 0.0,
            };
            let bytes = if e1.at_start {
                *start
            } else {
                e1.fields.iter().map(|f| f.bytes(d)).sum()
            };
            rates.push(Rate::new(s.name(), e1, bytes, times / steps as f64));
        }
    }
    let split = Split {
        before: &before,
        time: t_split,
        reach: halo_reach(stages, kernel),
        rates,
        stepped: Some(Stepped {
            after: &after.table,
            until: after.time,
            steps,
            moved: moved_rows(&before, &after.table),
        }),
    };
    split.print(&a, config.r0)
}

/// Each stage's start refresh (its [`HaloExchange::at_start`] exchange, if it has
/// one), in bytes a halo row, rounded to whole bytes as an average over the times it
/// runs. Over the steps `from + 1 ..= to`, in the chain's order, a stage that works on
/// a step sends the columns of its start refresh that a stage wrote since the halo
/// last had them, and its writes leave the halo's copy stale. A halo row arrives
/// whole, so a column no stage writes never goes again. The steps are gone through
/// twice and the second pass counted, so that the first step's start does not count
/// what the window before it wrote.
fn start_bytes(
    stages: &[Box<dyn DynStage>],
    exchanges: &[(Vec<HaloExchange>, Vec<HaloExchange>)],
    d: usize,
    from: u64,
    to: u64,
) -> Vec<usize> {
    let starts: Vec<Option<&[Field]>> = exchanges
        .iter()
        .map(|(_, x)| x.iter().find(|e| e.at_start).map(|e| &e.fields[..]))
        .collect();
    let mut stale: BTreeSet<Field> = BTreeSet::new();
    let mut sent = vec![(0usize, 0usize); stages.len()];
    for pass in 0..2 {
        for k in from + 1..=to {
            for ((s, start), acc) in stages.iter().zip(&starts).zip(sent.iter_mut()) {
                if !k.is_multiple_of(s.every_steps()) {
                    continue;
                }
                if let Some(fields) = start {
                    let bytes: usize = fields
                        .iter()
                        // sent now: the halo has it
                        .filter(|f| stale.remove(f))
                        .map(|f| f.bytes(d))
                        .sum();
                    if pass == 1 {
                        *acc = (acc.0 + bytes, acc.1 + 1);
                    }
                }
                stale.extend(s.writes().iter().copied());
            }
        }
    }
    sent.iter()
        .map(|&(b, n)| {
            if n > 0 {
                (b as f64 / n as f64).round() as usize
            } else {
                0
            }
        })
        .collect()
}

/// The halo's depth: the farthest any stage reads, and the stage.
fn halo_reach(stages: &[Box<dyn DynStage>], kernel: &KernelConfig) -> (f64, &'static str) {
    stages
        .iter()
        .map(|s| (s.reach(kernel), s.name()))
        .fold((0.0, ""), |a, b| if b.0 > a.0 { b } else { a })
}

/// Each row's work: `liquid_weight` for a liquid row, 1 for any other.
fn work_of(t: &ParticleTable, liquid_weight: f64) -> Vec<f64> {
    t.kind
        .iter()
        .map(|&k| {
            if k == Kind::Liquid {
                liquid_weight
            } else {
                1.0
            }
        })
        .collect()
}

/// A state to split, the exchanges of its steps, and where its rows went.
struct Split<'a> {
    before: &'a ParticleTable,
    time: f64,
    reach: (f64, &'static str),
    rates: Vec<Rate>,
    /// None with no steps taken (the scene split alone).
    stepped: Option<Stepped<'a>>,
}

/// The state after the steps.
struct Stepped<'a> {
    after: &'a ParticleTable,
    until: f64,
    steps: u64,
    /// `before`'s rows at their positions after the steps.
    moved: Vec<f64>,
}

impl Split<'_> {
    fn print(&self, a: &PartitionArgs, case_r0: f64) -> Result<ExitCode> {
        let (before, rates, t_split) = (self.before, &self.rates, self.time);
        let (reach, widest) = self.reach;
        let d = before.dim;
        let liquid: Vec<bool> = before.kind.iter().map(|k| *k == Kind::Liquid).collect();
        let weight = work_of(before, a.liquid_weight);
        let after_weight = self
            .stepped
            .as_ref()
            .map(|s| work_of(s.after, a.liquid_weight));
        let search = HaloSearch::new(&before.position, d, &before.r0, case_r0, reach);
        let row = ParticleTable::bytes_per_row(d);
        let mut splits: Vec<Traffic> = Vec::new();
        for &n in a.ranks {
            for &m in a.methods {
                let by = a.by_work.then_some(&weight[..]);
                let part = Partition::new(&before.position, d, n, m, by);
                let h = search.halo(&part);
                let migrants = self.stepped.as_ref().map_or(0.0, |s| {
                    part.leavers(&s.moved, d).len() as f64 / s.steps as f64
                });
                let mut t = traffic(&part, &h, rates, &liquid, &weight, migrants, row);
                t.drift = self
                    .stepped
                    .as_ref()
                    .zip(after_weight.as_ref())
                    .map(|(s, w)| part.drift(&s.after.position, d, w));
                splits.push(t);
            }
        }
        let steps = self.stepped.as_ref().map_or(0, |s| s.steps);
        if a.json {
            let out = serde_json::json!({
                "case": a.config.display().to_string(),
                "particles": before.len(),
                "time": t_split,
                "until": self.stepped.as_ref().map(|s| s.until),
                "steps": steps,
                "reach": reach,
                "reach_stage": widest,
                "liquid_weight": a.liquid_weight,
                "split_by": if a.by_work { "work" } else { "count" },
                "liquid": liquid.iter().filter(|&&l| l).count(),
                "exchanges": rates,
                "splits": splits,
            });
            println!("{}", serde_json::to_string_pretty(&out)?);
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "case {}: {} particles at t = {t_split:.6} s; halo within {reach} × max(r0_i, r0_j) ({widest})",
            a.config.display(),
            before.len(),
        );
        match &self.stepped {
            None => println!("  no steps taken: the split and its halo only"),
            Some(s) => println!(
                "  exchanges a step, counted over {steps} steps (to t = {:.6} s; drift: the imbalance by count/work then):",
                s.until
            ),
        }
        for r in rates {
            println!(
                "    {:<16} {:<48} {:>3} B/particle, {} sums, {:.2} a step",
                r.stage, r.what, r.bytes_per_particle, r.reductions, r.per_step
            );
        }
        println!(
            "  {:>5} {:<9} {:>9} {:>8} {:>8} {:>8} {:>8} {:>5} {:>10} {:>10} {:>9} {:>9} {:>7} {:>9} {:>15}",
            "ranks",
            "method",
            "imbalance",
            "work",
            "liquid",
            "halo",
            "halo max",
            "nbrs",
            "MB/step",
            "MB max",
            "msgs",
            "msgs max",
            "sums",
            "migrants",
            "drift"
        );
        for t in &splits {
            println!(
                "  {:>5} {:<9} {:>8.2}% {:>7.2}% {:>7.2}% {:>7.2}% {:>7.2}% {:>5} {:>10.3} {:>10.3} {:>9.0} {:>9.0} {:>7.1} {:>9.2} {:>15}",
                t.ranks,
                t.method,
                100.0 * t.imbalance,
                100.0 * t.work_imbalance,
                100.0 * t.liquid_imbalance,
                100.0 * t.halo_fraction,
                100.0 * t.halo_fraction_max,
                t.neighbours_max,
                t.bytes / 1e6,
                t.bytes_max / 1e6,
                t.messages,
                t.messages_max,
                t.reductions,
                t.migrants,
                t.drift.map_or("-".into(), |(c, w)| format!("{:.2}%/{:.2}%", 100.0 * c, 100.0 * w))
            );
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// The positions of `before`'s rows after the steps (by id; a row gone since keeps
/// its position, and rows added since are not counted).
fn moved_rows(before: &ParticleTable, after: &ParticleTable) -> Vec<f64> {
    let d = before.dim;
    let mut moved = before.position.clone();
    let row: std::collections::HashMap<u32, usize> = before
        .id
        .iter()
        .enumerate()
        .map(|(i, &id)| (id, i))
        .collect();
    for (j, id) in after.id.iter().enumerate() {
        if let Some(&i) = row.get(id) {
            moved[i * d..(i + 1) * d].copy_from_slice(&after.position[j * d..(j + 1) * d]);
        }
    }
    moved
}
