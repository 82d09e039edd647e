//! `mpscast sweep`: a parameter study over `--set` values. It writes one case per
//! point (`DIR/point_NNN/case.yaml`) and a manifest (`DIR/sweep.json`), then runs the
//! points here N at a time (each `mpscast run` and `mpscast report --json` as a
//! child process), or writes a Slurm job array (`DIR/sweep.slurm`, one point per
//! array task) and submits it. `mpscast sweep report DIR` gathers the points'
//! reports into one CSV table.

mod slurm;
mod spec;
mod table;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};

pub use spec::Sweep;
pub use table::report;

/// The scheduler a sweep is written for.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Scheduler {
    Slurm,
}

pub struct SweepArgs {
    pub sweep: PathBuf,
    pub out: Option<PathBuf>,
    pub scheduler: Option<Scheduler>,
    pub dry_run: bool,
    pub jobs: usize,
    pub force: bool,
    /// `--threads`: each point's threads (default: here, this machine's cores shared
    /// among the jobs; in a job array, one CPU a task).
    pub threads: Option<usize>,
}

/// The manifest's name in a sweep's folder.
pub const MANIFEST: &str = "sweep.json";

pub fn sweep(a: SweepArgs) -> Result<ExitCode> {
    if a.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let sw = Sweep::read(&a.sweep)?;
    let dir = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .sweep
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("sweep");
        PathBuf::from("runs").join(stem)
    });
    let manifest = dir.join(MANIFEST);
    if manifest.exists() && !a.force {
        bail!(
            "{} holds a sweep already ({}); nothing was written (--force writes over it)",
            dir.display(),
            manifest.display()
        );
    }
    write(&sw, &dir)?;
    eprintln!(
        "sweep {}: {} points of {} written to {}",
        sw.name,
        sw.points.len(),
        sw.base.display(),
        dir.display()
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = a.threads.unwrap_or_else(|| (cores / a.jobs).max(1));
    match a.scheduler {
        Some(Scheduler::Slurm) => {
            // the cluster's nodes are not this machine: its cores say nothing there
            let cpus = a.threads.unwrap_or(1);
            let script = slurm::write(&sw, &dir, cpus, a.force)?;
            if a.dry_run {
                eprintln!("dry run: submit with `sbatch {}`", script.display());
                return Ok(ExitCode::SUCCESS);
            }
            let status = Command::new("sbatch")
                .arg(&script)
                .status()
                .with_context(|| {
                    format!(
                        "cannot start sbatch (is Slurm installed here?); the job array is written at {}",
                        script.display()
                    )
                })?;
            if !status.success() {
                bail!("sbatch {} failed: {status}", script.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        None if a.dry_run => {
            for p in &sw.points {
                let pd = dir.join(&p.folder);
                eprintln!(
                    "dry run: {} --threads {threads} run {} --out {}",
                    exe()?.display(),
                    pd.join("case.yaml").display(),
                    pd.join("run").display()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        None => run_here(&sw, &dir, a.jobs, threads, a.force),
    }
}

fn exe() -> Result<PathBuf> {
    std::env::current_exe().context("cannot find this program's own path")
}

/// Writes every point's case and the manifest.
fn write(sw: &Sweep, dir: &Path) -> Result<()> {
    let what = |p: &Path| format!("cannot write {}", p.display());
    for p in &sw.points {
        let pd = dir.join(&p.folder);
        std::fs::create_dir_all(&pd).with_context(|| what(&pd))?;
        let case = pd.join("case.yaml");
        std::fs::write(&case, &p.case_text).with_context(|| what(&case))?;
    }
    let points: Vec<serde_json::Value> = sw
        .points
        .iter()
        .map(|p| {
            serde_json::json!({
                "point": p.index,
                "folder": p.folder,
                "set": p.own.iter().map(|(k, v)| serde_json::json!([k, v])).collect::<Vec<_>>(),
            })
        })
        .collect();
    let m = serde_json::json!({
        "name": sw.name,
        "sweep": sw.file.display().to_string(),
        "base": sw.base.display().to_string(),
        "keys": sw.keys,
        "points": points,
    });
    let path = dir.join(MANIFEST);
    let text = serde_json::to_string_pretty(&m).expect("JSON");
    std::fs::write(&path, text + "\n").with_context(|| what(&path))
}

/// Runs the points here, `jobs` at a time, each with `threads` threads; a point that
/// fails does not stop the others. Exits 1 if any failed.
fn run_here(sw: &Sweep, dir: &Path, jobs: usize, threads: usize, force: bool) -> Result<ExitCode> {
    let exe = exe()?;
    let next = AtomicUsize::new(0);
    let failed = Mutex::new(vec![]);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(sw.points.len()) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(p) = sw.points.get(k) else { break };
                let label = spec::describe(&p.own);
                tracing::info!("point {} ({label}): running", p.index);
                match run_point(&exe, &dir.join(&p.folder), threads, force) {
                    Ok(()) => tracing::info!("point {} ({label}): done", p.index),
                    Err(e) => {
                        tracing::error!("point {} ({label}): {e:#}", p.index);
                        failed.lock().unwrap().push(p.index);
                    }
                }
            });
        }
    });
    let mut failed = failed.into_inner().unwrap();
    failed.sort_unstable();
    let table = dir.join("sweep.csv");
    report(dir, Some(&table))?;
    if failed.is_empty() {
        eprintln!(
            "sweep {}: {} points run; table {}",
            sw.name,
            sw.points.len(),
            table.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "sweep {}: {} of {} points failed ({:?}); their logs are run.log in their folders; table {}",
            sw.name,
            failed.len(),
            sw.points.len(),
            failed,
            table.display()
        );
        Ok(ExitCode::from(1))
    }
}

/// `run` then `report --json` of one point's folder, as child processes.
fn run_point(exe: &Path, pd: &Path, threads: usize, force: bool) -> Result<()> {
    let log = std::fs::File::create(pd.join("run.log")).context("cannot write run.log")?;
    let mut run = Command::new(exe);
    run.arg("--threads")
        .arg(threads.to_string())
        .arg("run")
        .arg(pd.join("case.yaml"))
        .arg("--out")
        .arg(pd.join("run"));
    if force {
        run.arg("--force");
    }
    let status = run
        .stdout(log.try_clone()?)
        .stderr(log)
        .status()
        .context("cannot start the run")?;
    if !status.success() {
        bail!(
            "the run failed ({status}); see {}",
            pd.join("run.log").display()
        );
    }
    let out = Command::new(exe)
        .arg("report")
        .arg(pd.join("run").join("result.nc"))
        .arg("--json")
        .stderr(Stdio::piped())
        .output()
        .context("cannot start the report")?;
    if !out.status.success() {
        bail!(
            "the report failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    std::fs::write(pd.join("report.json"), &out.stdout).context("cannot write report.json")
}
