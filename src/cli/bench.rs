//! `mpscast bench CASE`: runs a case for a number of steps into a scratch folder and
//! prints the cost per step, split by part (from the stages' own timings), with the
//! particle-steps per second. Speed is measured here, never in tests.

use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Result;
use mpscast_pipeline::{RunSetup, Runner};

use super::run::load_case;

pub fn bench(config: &Path, set: &[String], steps: u64) -> Result<ExitCode> {
    if steps == 0 {
        anyhow::bail!("--steps 0: time at least one step");
    }
    let mut set = set.to_vec();
    set.push(format!("time.max_steps={steps}"));
    set.push("output.every=1e9".into());
    let case = load_case(Some(config), &set)?;
    let registry = mpscast_stages::registry();
    let (setup, table) = RunSetup::prepare(case, &registry)?;
    let particles = table.len();
    let tmp = std::env::temp_dir().join(format!("mpscast-bench-{}", std::process::id()));
    let mut runner = Runner::start(setup, table, &tmp, true)?;
    let s = runner.run(&AtomicBool::new(false), &mut |_| {})?;
    let _ = std::fs::remove_dir_all(&tmp);
    let per = |x: f64| 1e3 * x / s.steps as f64;
    println!(
        "case {}: {particles} particles, {} steps, {} threads",
        config.display(),
        s.steps,
        s.threads
    );
    println!(
        "  wall {:.3} s, {:.3} ms/step, {:.0} particle-steps/s",
        s.wall_seconds,
        per(s.wall_seconds),
        s.steps as f64 * particles as f64 / s.wall_seconds
    );
    if let Some(f) = s.stages.get("flow_step") {
        let sec = &f["seconds"];
        let g = |k: &str| sec[k].as_f64().unwrap_or(0.0);
        println!(
            "  flow_step ms/step: neighbour search {:.3}, PPE assembly {:.3}, PPE solve {:.3}, rest {:.3}; CG iterations per solve {:.1}",
            per(g("neighbour_search")),
            per(g("ppe_assembly")),
            per(g("ppe_solve")),
            per(g("rest")),
            f["cg_iterations_mean"].as_f64().unwrap_or(0.0)
        );
    }
    Ok(ExitCode::SUCCESS)
}
