//! `mpscast run` and `mpscast resume`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use mpscast_pipeline::config::{load_str, parse_override, Case, Override};
use mpscast_pipeline::{RunError, RunSetup, Runner, Status};

use super::progress::Reporter;
use super::{Caps, DEFAULT_CASE, DEFAULT_CASE_NAME};

/// Parses `--set` arguments.
pub fn overrides(set: &[String]) -> Result<Vec<Override>> {
    set.iter()
        .map(|s| parse_override(s).map_err(|e| anyhow::anyhow!("--set {e}")))
        .collect()
}

/// Reads and validates a case file (or the embedded default).
pub fn load_case(config: Option<&Path>, set: &[String]) -> Result<Case> {
    let ov = overrides(set)?;
    let (text, name) = match config {
        Some(p) => (read_case(p)?, p.display().to_string()),
        None => (DEFAULT_CASE.to_string(), DEFAULT_CASE_NAME.to_string()),
    };
    Ok(load_str(&text, &name, &ov)?)
}

/// The largest case file read: a case is a page of YAML; anything near this is not
/// one (a mesh, a device), and it would be copied into every checkpoint.
pub const MAX_CASE_BYTES: u64 = 10 << 20;

/// A case file's text, refused before it is read if it is not a regular file or is
/// larger than [`MAX_CASE_BYTES`].
pub(super) fn read_case(p: &Path) -> Result<String> {
    use std::io::Read;
    let what = || format!("cannot read the case file {}", p.display());
    let meta = std::fs::metadata(p).with_context(what)?;
    if !meta.is_file() {
        anyhow::bail!("{}: not a regular file", p.display());
    }
    let mut text = String::new();
    std::fs::File::open(p)
        .with_context(what)?
        .take(MAX_CASE_BYTES + 1)
        .read_to_string(&mut text)
        .with_context(what)?;
    if text.len() as u64 > MAX_CASE_BYTES {
        anyhow::bail!(
            "{}: larger than {} MiB, the most a case file may be",
            p.display(),
            MAX_CASE_BYTES >> 20
        );
    }
    Ok(text)
}

fn interrupt_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // SIGINT, SIGTERM and SIGHUP (ctrlc's `termination`): what Ctrl-C, `timeout`,
    // a batch scheduler and a closed terminal send. The first asks the run to stop
    // after its step, with a checkpoint. A second one stops it at once, as SIGKILL
    // would: for a step that does not end. The result file is synced after every
    // frame and checkpoints are written atomically, so what is on disk stays whole.
    let _ = ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            let _ = writeln!(
                std::io::stderr(),
                "second interrupt: stopping now, without a checkpoint of this step"
            );
            // SAFETY: _exit ends the process without running atexit handlers, which
            // could race the thread writing the result file.
            unsafe { libc::_exit(130) };
        }
    });
    flag
}

fn finish(runner: &mut Runner, what: &str) -> Result<ExitCode> {
    let flag = interrupt_flag();
    let mut rep = Reporter::new(
        runner.setup.case.config.time.end,
        runner.state.step,
        runner.state.time,
    );
    let result = runner.run(&flag, &mut |p| rep.update(p));
    rep.finish();
    match result {
        Ok(s) => {
            eprintln!(
                "{what}: {} steps to t = {:.6} s in {:.1} s wall ({} particles); results in {}",
                s.steps,
                s.simulated_time,
                s.wall_seconds,
                s.particles_total,
                runner.dir().display()
            );
            let time = &runner.setup.case.config.time;
            let why = match s.status {
                Status::Solidified => {
                    "every metal particle is solid (time.until_solid)".to_string()
                }
                Status::MaxSteps => format!(
                    "it reached time.max_steps = {}",
                    time.max_steps.unwrap_or(s.steps)
                ),
                _ => format!("it reached time.end = {} s", time.end),
            };
            eprintln!("{what}: stopped because {why}");
            if s.status == Status::MaxSteps {
                if let Some(ck) = &s.last_checkpoint {
                    eprintln!(
                        "to go on: mpscast resume {} --set time.max_steps=N",
                        ck.display()
                    );
                }
            }
            let result = runner.dir().join("result.nc");
            eprintln!(
                "next: mpscast report {r}   (pipe, cavities, volume balance)\n      mpscast render {r} --field temperature",
                r = result.display()
            );
            if s.removed.particles > 0 {
                eprintln!(
                    "{what}: {} particles ({:.4e} kg{}) left the domain and were removed (domain.on_exit: remove)",
                    s.removed.particles,
                    s.removed.mass,
                    if runner.setup.case.config.dimension == 2 { " per m" } else { "" }
                );
            }
            println!("{}", runner.dir().display());
            Ok(ExitCode::SUCCESS)
        }
        Err(e @ RunError::Interrupted { .. }) => {
            // after a SIGHUP the terminal may be gone: the checkpoint and summary are
            // written, so a failed message must not turn the exit into a panic
            let _ = writeln!(std::io::stderr(), "{e}");
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e.into()),
    }
}

pub fn run(
    config: Option<PathBuf>,
    out: Option<PathBuf>,
    set: &[String],
    force: bool,
    caps: &Caps,
) -> Result<ExitCode> {
    let case = load_case(config.as_deref(), set)?;
    let registry = mpscast_stages::registry();
    let dir = out.unwrap_or_else(|| default_dir(config.as_deref()));
    let (setup, table) = RunSetup::prepare_within(case, &registry, &caps.limits(Some(&dir)))?;
    if config.is_none() {
        eprintln!(
            "no case given: running the embedded default case ({DEFAULT_CASE_NAME}) into {}",
            dir.display()
        );
    }
    let mut runner = Runner::start(setup, table, &dir, force)?;
    finish(&mut runner, "finished")
}

/// `runs/<case file name>`, where `run` writes without `--out`.
pub fn default_dir(config: Option<&Path>) -> PathBuf {
    let stem = config
        .and_then(|p| p.file_stem())
        .and_then(|s| s.to_str())
        .unwrap_or("default");
    PathBuf::from("runs").join(stem)
}

pub fn resume(checkpoint: &Path, set: &[String], caps: &Caps) -> Result<ExitCode> {
    let ov = overrides(set)?;
    let registry = mpscast_stages::registry();
    let mut runner = Runner::resume(checkpoint, &ov, &registry, &caps.limits(None))?;
    eprintln!(
        "resuming at step {} (t = {:.6} s) into {}",
        runner.state.step,
        runner.state.time,
        runner.dir().display()
    );
    finish(&mut runner, "finished")
}
