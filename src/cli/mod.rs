//! The command line: parses arguments, sets up logging and threads, and maps the
//! library's typed errors to messages and exit codes.

mod bench;
mod check;
mod checkpoint;
#[cfg(feature = "mpi")]
mod mpi;
mod new;
mod partition;
mod progress;
mod ranks;
mod render;
mod report;
mod run;
mod sweep;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The embedded default case run by `mpscast run` without a config.
pub const DEFAULT_CASE: &str = include_str!("../../configs/default.yaml");
pub const DEFAULT_CASE_NAME: &str = "configs/default.yaml (embedded)";

#[derive(Parser)]
#[command(
    name = "mpscast",
    version,
    about = "Casting simulation (pouring, flow, freezing, shrinkage) by the MPS particle method"
)]
struct Cli {
    /// Worker threads (default: RAYON_NUM_THREADS or all cores; at most 4 × the cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(flatten)]
    caps: Caps,
    #[command(subcommand)]
    command: Command,
}

/// The limits a case is held to before it runs (`pipeline::budget`).
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct Caps {
    /// Refuse a case of more particles than this.
    #[arg(long, global = true, default_value_t = mpscast_pipeline::budget::DEFAULT_MAX_PARTICLES)]
    max_particles: u64,
    /// Refuse a case whose run needs more memory than this, MiB (default: the
    /// machine's available memory).
    #[arg(long, global = true, value_name = "MiB")]
    max_memory: Option<f64>,
    /// Refuse a case whose result files and checkpoints take more than this, MiB
    /// (default: the free space of the output folder's disk).
    #[arg(long, global = true, value_name = "MiB")]
    max_output: Option<f64>,
}

impl Caps {
    /// The limits for a run writing into `dir`; with None (a resume, whose result
    /// is partly on the disk already) the output is held only to `--max-output`.
    pub fn limits(&self, dir: Option<&std::path::Path>) -> mpscast_pipeline::budget::Limits {
        let machine = match dir {
            Some(d) => mpscast_pipeline::budget::Limits::machine_for(d),
            None => mpscast_pipeline::budget::Limits::machine(),
        };
        let bytes = |mib: f64| (mib * 1024.0 * 1024.0).min(u64::MAX as f64) as u64;
        mpscast_pipeline::budget::Limits {
            max_particles: self.max_particles,
            max_memory: self.max_memory.map(bytes).unwrap_or(machine.max_memory),
            max_output: self.max_output.map(bytes).unwrap_or(machine.max_output),
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run a case (the embedded default case when CONFIG is omitted).
    Run {
        config: Option<PathBuf>,
        /// Output folder (default: runs/<case file name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a YAML value: --set time.end=2.0 (the value is YAML).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Replace the result of another run in the output folder.
        #[arg(long)]
        force: bool,
        /// Split the run over N ranks in this process (threads exchanging messages as
        /// MPI ranks do): the decomposition checked without an MPI installation.
        #[arg(long, value_name = "N", default_value_t = 1)]
        split: usize,
    },
    /// Continue a run from one of its checkpoints, into the same output folder.
    Resume {
        checkpoint: PathBuf,
        /// Change time.* or checkpoint.* (for example --set time.end=10).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Go on split over N ranks in this process (any N: the rows are split
        /// again from the checkpoint's state).
        #[arg(long, value_name = "N", default_value_t = 1)]
        split: usize,
    },
    /// Time a case for a number of steps (written to a scratch folder, then removed).
    Bench {
        config: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[arg(long, default_value_t = 100)]
        steps: u64,
        /// Time the steps from this simulated time on, s (reached first, untimed:
        /// a pour's first steps have no metal in the mold).
        #[arg(long)]
        after: Option<f64>,
    },
    /// Split a case's particles over ranks and measure what a step's halo exchanges
    /// would cost on each split (halo rows, bytes, messages, global sums, migrants).
    Partition {
        config: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Rank counts to split over.
        #[arg(long, value_delimiter = ',', default_value = "2,3,4")]
        ranks: Vec<usize>,
        /// bisection (recursive coordinate bisection), slabs, or both.
        #[arg(long, default_value = "both")]
        method: PartitionMethod,
        /// Split the state at this simulated time, s (reached first).
        #[arg(long)]
        after: Option<f64>,
        /// Steps over which the exchanges and the migrants are counted (0: split the
        /// scene only, take no step).
        #[arg(long, default_value_t = 20)]
        steps: u64,
        /// A liquid row's work against another row's (the flow works on the
        /// liquid): the balance of the work is reported with it.
        #[arg(long, default_value_t = 1.0)]
        liquid_weight: f64,
        /// Split by that work instead of by the rows' count.
        #[arg(long)]
        by_work: bool,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Shrinkage report of a result: pipe, internal cavities, freezing time, Niyama,
    /// and the volume balance.
    Report {
        result: PathBuf,
        /// Print JSON (SI units) instead of text.
        #[arg(long)]
        json: bool,
        /// Voxel side as a fraction of r0.
        #[arg(long, default_value_t = 0.25)]
        voxel: f64,
    },
    /// Section pictures (PNG montage) and the casting's surface mesh (PLY) of a
    /// result; with no options a six-time montage and surface.ply next to the result.
    Render {
        result: PathBuf,
        /// The PNG to write (default: montage_<field>.png next to the result).
        #[arg(short = 'o', long = "out")]
        out: Option<PathBuf>,
        /// Times to show, s (the nearest frames); default six from first to last.
        #[arg(long = "time", num_args = 1..)]
        times: Vec<f64>,
        /// solid_fraction, temperature, feeding (solid blue, liquid open to a free
        /// surface red, liquid cut off from every free surface magenta) or kind.
        #[arg(long, default_value = "solid_fraction")]
        field: String,
        /// Size of each panel, pixels (default 360x360; the whole picture with
        /// `--probes`, default 900x640).
        #[arg(long)]
        size: Option<String>,
        /// Where to write the surface mesh, .ply or .stl (default: beside the picture,
        /// named as it; surface.ply next to the result without -o).
        #[arg(long)]
        mesh: Option<PathBuf>,
        /// Do not write the surface mesh.
        #[arg(long)]
        no_mesh: bool,
        /// Draw the cooling curves at the case's probes instead (temperature and
        /// solid fraction over time; default file: probes.png next to the result).
        #[arg(long)]
        probes: bool,
        /// Colour range LOW HIGH (K for temperature; default: solid fraction 0 1,
        /// temperature from the coldest particle at t = 0 to the pour temperature).
        #[arg(long, num_args = 2, value_names = ["LOW", "HIGH"], allow_negative_numbers = true)]
        range: Option<Vec<f64>>,
        /// Show every particle, not the casting and a margin.
        #[arg(long)]
        whole: bool,
        /// Do not outline the report's pipe and cavities on the last frame.
        #[arg(long)]
        no_outline: bool,
        /// An animated GIF of the field over all frames (default file:
        /// animation_<field>.gif next to the result).
        #[arg(long)]
        animate: bool,
    },
    /// Inspect a checkpoint, or write the golden checkpoints anew.
    Checkpoint {
        #[command(subcommand)]
        action: CheckpointAction,
    },
    /// Write a new case from a template, commented, that runs as written:
    /// sand-casting, pour-2d, pour-3d or die-casting.
    New {
        template: String,
        /// The case file to write (FILE.yaml).
        file: PathBuf,
        /// Write over FILE if it exists.
        #[arg(long)]
        force: bool,
    },
    /// A parameter study: one case per point of SWEEP.yaml (`base: CASE.yaml` and
    /// `grid: {KEY: [values]}` or `points: [{KEY: value}]`), run here N at a time
    /// or written as a Slurm job array; `sweep report DIR` gathers the reports.
    #[command(args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        action: Option<SweepAction>,
        /// The sweep file.
        sweep: Option<PathBuf>,
        /// The sweep's folder (default: runs/<sweep file name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write the points as a job array of this scheduler and submit it (each task
        /// with --threads CPUs, default 1).
        #[arg(long, value_enum)]
        scheduler: Option<sweep::Scheduler>,
        /// Write the cases (and the job array) but run or submit nothing.
        #[arg(long)]
        dry_run: bool,
        /// Points run at a time here.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Write over a sweep in the folder (and the points' results).
        #[arg(long)]
        force: bool,
    },
    /// Validate a case and print what it would run.
    Check {
        config: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

/// How `mpscast partition` splits.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum PartitionMethod {
    Bisection,
    Slabs,
    Both,
}

#[derive(Subcommand)]
enum SweepAction {
    /// One CSV row per point: its values and its report (default DIR/sweep.csv).
    Report {
        dir: PathBuf,
        #[arg(short = 'o', long = "out")]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum CheckpointAction {
    /// Format, layouts, case, step, time, particles, stages and their state sizes,
    /// and whether this build can resume it.
    Info { checkpoint: PathBuf },
    /// Write the golden checkpoints listed in DIR/golden.json anew from their cases
    /// and record the digests their resumption reaches (after a deliberate change of
    /// a state's layout or of the physics; say why in the commit).
    Regenerate {
        #[arg(long, default_value = "checkpoints")]
        dir: PathBuf,
    },
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    progress::init_logging();
    // The command runs on a worker of its own pool rather than on the main thread: a
    // parallel loop called from outside a pool hands its work to a worker and sleeps
    // until it is done, two thread wake-ups per loop. The pressure solve runs a few
    // loops per CG iteration, so on a 5k-particle case that hand-over cost more than
    // the loops themselves. Inside the pool a 1-thread run has no hand-over at all.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = match cli.threads {
        Some(n) if n > 4 * cores => {
            tracing::warn!(
                "--threads {n} is more than 4 × the {cores} cores; running {} threads",
                4 * cores
            );
            4 * cores
        }
        Some(0) => {
            eprintln!("error: --threads must be at least 1");
            return ExitCode::from(2);
        }
        Some(n) => n,
        None => 0,
    };
    let caps = cli.caps;
    let asked_threads = cli.threads;
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool,
        Err(e) => {
            eprintln!("error: cannot start the worker threads: {e}");
            return ExitCode::from(2);
        }
    };
    let world = ranks::world();
    let result = pool.install(|| match cli.command {
        Command::Run {
            config,
            out,
            set,
            force,
            split,
        } => run::run(
            config,
            out,
            &set,
            force,
            ranks::spread(split, &world),
            &caps,
        ),
        Command::Resume {
            checkpoint,
            set,
            split,
        } => run::resume(&checkpoint, &set, ranks::spread(split, &world), &caps),
        Command::Check { config, set } => check::check(&config, &set, &caps),
        Command::Sweep {
            action,
            sweep,
            out,
            scheduler,
            dry_run,
            jobs,
            force,
        } => match (action, sweep) {
            (Some(SweepAction::Report { dir, out }), _) => sweep::report(&dir, out.as_deref()),
            (None, Some(file)) => sweep::sweep(sweep::SweepArgs {
                sweep: file,
                out,
                scheduler,
                dry_run,
                jobs,
                force,
                threads: asked_threads,
            }),
            (None, None) => Err(anyhow::anyhow!(
                "sweep: give a sweep file (mpscast sweep SWEEP.yaml) or `report DIR`"
            )),
        },
        Command::New {
            template,
            file,
            force,
        } => new::new(&template, &file, force),
        Command::Checkpoint { action } => match action {
            CheckpointAction::Info { checkpoint } => checkpoint::info(&checkpoint),
            CheckpointAction::Regenerate { dir } => checkpoint::regenerate(&dir),
        },
        Command::Bench {
            config,
            set,
            steps,
            after,
        } => bench::bench(&config, &set, steps, after),
        Command::Partition {
            config,
            set,
            ranks,
            method,
            after,
            steps,
            liquid_weight,
            by_work,
            json,
        } => {
            use mpscast_stages::decompose::Method;
            let methods: &[Method] = match method {
                PartitionMethod::Bisection => &[Method::Bisection],
                PartitionMethod::Slabs => &[Method::Slabs],
                PartitionMethod::Both => &[Method::Bisection, Method::Slabs],
            };
            partition::partition(partition::PartitionArgs {
                config: &config,
                set: &set,
                ranks: &ranks,
                methods,
                after,
                steps,
                json,
                liquid_weight,
                by_work,
            })
        }
        Command::Report {
            result,
            json,
            voxel,
        } => report::report(&result, json, voxel),
        Command::Render {
            result,
            out,
            times,
            field,
            size,
            mesh,
            no_mesh,
            probes,
            range,
            whole,
            no_outline,
            animate,
        } => render::render(render::RenderArgs {
            result,
            out,
            times,
            field,
            size,
            mesh,
            no_mesh,
            probes,
            range,
            whole,
            no_outline,
            animate,
        }),
    });
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
