//! `mpscast bench CASE`: runs a case for a number of steps into a scratch folder and
//! prints the cost per step, split by part (from the stages' own timings), with the
//! particle-steps per second. Speed is measured here, never in tests.

use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, Result};
use mpscast_pipeline::budget::Limits;
use mpscast_pipeline::{RunSetup, Runner, Summary};

use super::run::{load_case, overrides};

/// Times `steps` steps of a case; with `after`, from the state at that simulated
/// time (reached first, untimed: a pour's first steps have no metal to time).
pub fn bench(config: &Path, set: &[String], steps: u64, after: Option<f64>) -> Result<ExitCode> {
    if steps == 0 {
        anyhow::bail!("--steps 0: time at least one step");
    }
    let tmp = std::env::temp_dir().join(format!("mpscast-bench-{}", std::process::id()));
    let (mut runner, from, solves) = start_at(config, set, steps, after, &tmp)?;
    let (particles, t_start) = (runner.state.table.len(), runner.state.time);
    let clock = Instant::now();
    let s = runner.run(&AtomicBool::new(false), &mut |_| {})?;
    let wall = clock.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&tmp);
    let timed = s.steps - from;
    let per = |x: f64| 1e3 * x / timed as f64;
    println!(
        "case {}: {particles} particles, {timed} steps from t = {t_start:.6} s, {} threads",
        config.display(),
        s.threads
    );
    println!(
        "  wall {wall:.3} s, {:.3} ms/step, {:.0} particle-steps/s",
        per(wall),
        timed as f64 * particles as f64 / wall
    );
    let stages: Vec<String> = runner
        .stage_seconds()
        .iter()
        .map(|(name, sec)| format!("{name} {:.3}", per(*sec)))
        .collect();
    println!("  ms/step by stage: {}", stages.join(", "));
    if let Some(f) = s.stages.get("flow_step") {
        let sec = &f["seconds"];
        let g = |k: &str| sec[k].as_f64().unwrap_or(0.0);
        // this session's solves only: the counters run from t = 0
        let (total, count) = solve_counts(&s);
        let (its, n) = (total - solves.0, count - solves.1);
        println!(
            "  flow_step ms/step: neighbour search {:.3}, PPE assembly {:.3}, PPE solve {:.3}, rest {:.3}; CG iterations per solve {:.1}",
            per(g("neighbour_search")),
            per(g("ppe_assembly")),
            per(g("ppe_solve")),
            per(g("rest")),
            if n > 0.0 { its / n } else { 0.0 }
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A runner at the state `steps` steps are to be taken from, writing to `tmp`, set to
/// stop after them: the case's start, or with `after` the state at that simulated
/// time (reached by a run first). Also the step it starts from and the flow's CG
/// iterations and solves to then.
pub(super) fn start_at(
    config: &Path,
    set: &[String],
    steps: u64,
    after: Option<f64>,
    tmp: &Path,
) -> Result<(Runner, u64, (f64, f64))> {
    let mut set = set.to_vec();
    set.push("output.every=1e9".into());
    let registry = mpscast_stages::registry();
    Ok(match after {
        None => {
            set.push(format!("time.max_steps={steps}"));
            let (setup, table) = RunSetup::prepare(load_case(Some(config), &set)?, &registry)?;
            (Runner::start(setup, table, tmp, true)?, 0, (0.0, 0.0))
        }
        Some(t0) => {
            let end = load_case(Some(config), &set)?.config.time.end;
            if !(t0 > 0.0 && t0 < end) {
                anyhow::bail!("--after {t0}: must lie between 0 and the case's time.end ({end} s)");
            }
            let mut first = set.clone();
            first.push(format!("time.end={t0}"));
            let (setup, table) = RunSetup::prepare(load_case(Some(config), &first)?, &registry)?;
            let mut r = Runner::start(setup, table, tmp, true)?;
            let s = r.run(&AtomicBool::new(false), &mut |_| {})?;
            let solves = solve_counts(&s);
            let ck = s
                .last_checkpoint
                .context("the run to --after left no checkpoint")?;
            let more = overrides(&[
                format!("time.end={end}"),
                format!("time.max_steps={}", s.steps + steps),
            ])?;
            drop(r);
            let r = Runner::resume(&ck, &more, &registry, &Limits::machine())?;
            (r, s.steps, solves)
        }
    })
}

/// The flow step's CG iterations and pressure solves since t = 0 (0 without one).
fn solve_counts(s: &Summary) -> (f64, f64) {
    let count = |k: &str| {
        s.stages
            .get("flow_step")
            .and_then(|f| f[k].as_f64())
            .unwrap_or(0.0)
    };
    (count("cg_iterations_total"), count("pressure_solves"))
}
