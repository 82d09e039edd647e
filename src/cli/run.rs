//! `mpscast run` and `mpscast resume`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use mpscast_pipeline::comm::{Comm, ThreadComm};
use mpscast_pipeline::config::{load_str, parse_override, Case, Override};
use mpscast_pipeline::{RunError, RunSetup, Runner, Status};
use mpscast_stages::decompose::split::{self, SplitRun};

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

/// How a run goes on from a checkpoint: over as many ranks as it ran on.
fn resume_command(spread: &Spread, checkpoint: &Path) -> String {
    match spread {
        Spread::Comm(c) if c.size() > 1 => format!(
            "mpirun -np {} mpscast resume {}",
            c.size(),
            checkpoint.display()
        ),
        Spread::Threads(n) if *n > 1 => {
            format!("mpscast resume {} --split {n}", checkpoint.display())
        }
        _ => format!("mpscast resume {}", checkpoint.display()),
    }
}

fn finish(runner: &mut Runner, spread: &Spread) -> Result<ExitCode> {
    let what = "finished";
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
                        "to go on: {} --set time.max_steps=N",
                        resume_command(spread, ck)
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
            if let (
                RunError::Interrupted { checkpoint, .. },
                Spread::Comm(_) | Spread::Threads(_),
            ) = (&e, spread)
            {
                let _ = writeln!(
                    std::io::stderr(),
                    "over as many ranks (each reads its own piece): {}",
                    resume_command(spread, checkpoint)
                );
            }
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e.into()),
    }
}

/// Over how many ranks a run goes.
pub enum Spread {
    /// One process holds every row.
    One,
    /// N ranks as threads of this process (`--split N`).
    Threads(usize),
    /// This process is one rank of a group launched by mpirun (the `mpi` build).
    Comm(Arc<dyn Comm>),
}

pub fn run(
    config: Option<PathBuf>,
    out: Option<PathBuf>,
    set: &[String],
    force: bool,
    spread: Spread,
    caps: &Caps,
) -> Result<ExitCode> {
    let case = load_case(config.as_deref(), set)?;
    let registry = mpscast_stages::registry();
    let dir = out.unwrap_or_else(|| default_dir(config.as_deref()));
    let limits = caps.limits(Some(&dir));
    let (setup, table) = RunSetup::prepare_within(case.clone(), &registry, &limits)?;
    let ranks = match &spread {
        Spread::One => 1,
        Spread::Threads(n) => *n,
        Spread::Comm(c) => c.size(),
    };
    if ranks == 0 {
        anyhow::bail!("--split: give 1 or more ranks");
    }
    if ranks > 1 {
        split::check(&setup).context("a run over ranks")?;
    }
    let first = match &spread {
        Spread::Comm(c) => c.rank() == 0,
        _ => true,
    };
    if config.is_none() && first {
        eprintln!(
            "no case given: running the embedded default case ({DEFAULT_CASE_NAME}) into {}",
            dir.display()
        );
    }
    // the scene built above goes to the first taker: this process's rank (the first
    // rank's runner, or an MPI rank's share); a thread's rank builds its own
    let built = Arc::new(std::sync::Mutex::new(Some((setup, table))));
    let taken = built.clone();
    let follow = move |comm: Arc<dyn Comm>| -> Result<Follower> {
        let (setup, table) = match taken.lock().expect("not poisoned").take() {
            Some(built) => built,
            None => RunSetup::prepare_within(case.clone(), &mpscast_stages::registry(), &limits)?,
        };
        let state = setup.initial_state(table);
        Ok((SplitRun::new(comm, &setup, &state)?, setup))
    };
    over_ranks(
        spread,
        move || {
            let (setup, table) = built.lock().expect("not poisoned").take().expect("built");
            Runner::start(setup, table, &dir, force)
        },
        |comm, runner| Ok(SplitRun::new(comm, &runner.setup, &runner.state)?),
        follow,
    )
}

/// A rank other than the first: its share of the run, and the chain it steps.
type Follower = (SplitRun, RunSetup);

/// Runs the runner `start` makes over the ranks of `spread`. The first rank leads with
/// the share `lead` makes of the runner's state. Every other rank, an MPI process or a
/// thread of this one, builds its share with `follow` (each builds the scene or reads
/// the checkpoint for itself, as MPI ranks do) and steps it as the first asks.
fn over_ranks(
    spread: Spread,
    start: impl FnOnce() -> Result<Runner, RunError>,
    lead: impl FnOnce(Arc<dyn Comm>, &Runner) -> Result<SplitRun>,
    follow: impl Fn(Arc<dyn Comm>) -> Result<Follower> + Clone + Send + 'static,
) -> Result<ExitCode> {
    match &spread {
        Spread::Comm(comm) if comm.size() > 1 => {
            let comm = comm.clone();
            if comm.rank() == 0 {
                let runner = agree_started(&*comm, start())?;
                let split = lead(comm, &runner)?;
                finish(&mut runner.with_engine(split.lead()), &spread)
            } else {
                agree_started(&*comm, Ok(()))?;
                let (split, setup) = follow(comm)?;
                // a signal to every rank stops the run through the first rank, after
                // its step (a second one stops this rank at once)
                let _flag = interrupt_flag();
                split.serve(&setup);
                Ok(ExitCode::SUCCESS)
            }
        }
        Spread::Threads(n) if *n > 1 => {
            let runner = start()?;
            let mut comms = ThreadComm::group(*n).into_iter();
            let first: Arc<dyn Comm> = Arc::new(comms.next().expect("a first rank"));
            let others: Vec<_> = comms
                .map(|comm| {
                    let follow = follow.clone();
                    rank_thread(move || -> Result<()> {
                        let (split, setup) = follow(Arc::new(comm))?;
                        split.serve(&setup);
                        Ok(())
                    })
                })
                .collect();
            let split = lead(first, &runner)?;
            let mut runner = runner.with_engine(split.lead());
            let done = finish(&mut runner, &spread);
            join(others)?;
            done
        }
        _ => finish(&mut start()?, &spread),
    }
}

/// The first rank's start (its output folder, its first frame) told to every rank,
/// so that none waits for a step that will not come.
fn agree_started<T>(comm: &dyn Comm, started: Result<T, RunError>) -> Result<T> {
    let failed = comm.any(started.is_err());
    match started {
        Err(e) => Err(e.into()),
        Ok(_) if failed => Err(anyhow::anyhow!(
            "the first rank could not start the run (its error is in its output)"
        )),
        Ok(v) => Ok(v),
    }
}

/// `runs/<case file name>`, where `run` writes without `--out`.
pub fn default_dir(config: Option<&Path>) -> PathBuf {
    let stem = config
        .and_then(|p| p.file_stem())
        .and_then(|s| s.to_str())
        .unwrap_or("default");
    PathBuf::from("runs").join(stem)
}

pub fn resume(checkpoint: &Path, set: &[String], spread: Spread, caps: &Caps) -> Result<ExitCode> {
    let ov = overrides(set)?;
    let registry = mpscast_stages::registry();
    let limits = caps.limits(None);
    let (overrides_first, limits_first) = (ov.clone(), limits.clone());
    let path = checkpoint.to_path_buf();
    let follow = move |comm: Arc<dyn Comm>| -> Result<Follower> {
        // each rank reads its own piece of the checkpoint (or the whole, and takes
        // its share of it)
        let registry = mpscast_stages::registry();
        let (rank, size) = (comm.rank(), comm.size());
        let share =
            mpscast_pipeline::driver::restore_share(&path, &ov, &registry, &limits, rank, size)?;
        split::check(&share.setup).context("a run over ranks")?;
        Ok((SplitRun::resumed(comm, &share)?, share.setup))
    };
    over_ranks(
        spread,
        || {
            let runner = Runner::resume(checkpoint, &overrides_first, &registry, &limits_first)?;
            eprintln!(
                "resuming at step {} (t = {:.6} s) into {}",
                runner.state.step,
                runner.state.time,
                runner.dir().display()
            );
            Ok(runner)
        },
        |comm, runner| {
            split::check(&runner.setup).context("a run over ranks")?;
            let regions = split::saved_split(checkpoint);
            Ok(SplitRun::with_regions(
                comm,
                &runner.setup,
                &runner.state,
                regions,
            )?)
        },
        follow,
    )
}

/// A thread that runs one rank of a `--split` run. A rank that panics or fails
/// ends the process: the others would wait for it for ever.
fn rank_thread(
    f: impl FnOnce() -> Result<()> + Send + 'static,
) -> std::thread::JoinHandle<Result<()>> {
    std::thread::spawn(
        move || match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => {
                let _ = writeln!(
                    std::io::stderr(),
                    "error: a rank of the split run failed: {e:#}"
                );
                std::process::exit(1);
            }
            Err(_) => {
                let _ = writeln!(std::io::stderr(), "error: a rank of the split run panicked");
                std::process::exit(101);
            }
        },
    )
}

/// Waits for the threads of the other ranks of a `--split` run.
fn join(others: Vec<std::thread::JoinHandle<Result<()>>>) -> Result<()> {
    for t in others {
        t.join()
            .map_err(|_| anyhow::anyhow!("a rank's thread panicked"))??;
    }
    Ok(())
}
