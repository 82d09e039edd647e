//! Runs a prepared case to its end: result file, frames on the `output.every` grid,
//! checkpoints every N steps or T seconds and at the end, Ctrl-C handling, and
//! `summary.json`. The only module besides the sinks that writes files.
//!
//! Output folder: `result.nc`, `summary.json`, `checkpoints/step_NNNNNNNNNN.ckpt`.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::budget::Limits;
use crate::chain::{RunSetup, RunState, StepError, Workspace};
use crate::checkpoint::{self, CheckpointError, Snapshot};
use crate::config::Format;
use crate::config::{load_str, ConfigErrors, Override};
use crate::lock::RunLock;
use crate::sink::netcdf::{FileInfo, NetcdfSink, SinkError};
use crate::sink::VtuSink;
use crate::stage::StageRegistry;
use crate::table::Kind;

/// How many checkpoints a run keeps.
pub const KEEP_CHECKPOINTS: usize = 3;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Config(#[from] ConfigErrors),
    #[error("{dir}: holds the result of another run ({what}); choose another --out or pass --force to replace it")]
    Occupied { dir: PathBuf, what: String },
    #[error(transparent)]
    Locked(#[from] crate::lock::LockError),
    #[error("{path}: {message}: {cause}")]
    Io {
        path: PathBuf,
        message: String,
        cause: std::io::Error,
    },
    #[error(transparent)]
    Sink(#[from] SinkError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("{error}\nthe last good step is saved in {checkpoint}")]
    Failed {
        error: StepError,
        checkpoint: PathBuf,
    },
    #[error("interrupted at step {step} (t = {time:.6e} s); checkpoint written to {checkpoint}\nresume with: mpscast resume {checkpoint}")]
    Interrupted {
        step: u64,
        time: f64,
        checkpoint: PathBuf,
    },
    #[error("resume: {0}")]
    Resume(String),
}

/// Progress of a run, for the progress bar or log lines.
pub struct Progress {
    pub step: u64,
    pub time: f64,
    pub end: f64,
    pub dt: f64,
    pub wall_seconds: f64,
    /// With `time.until_solid`: the metal's mass-weighted solid fraction, the run's
    /// progress towards its end (which comes before `time.end`).
    pub solid_fraction: Option<f64>,
}

/// How the run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Finished,
    /// `time.until_solid`: every metal particle froze before `time.end`.
    Solidified,
    MaxSteps,
    Interrupted,
    Failed,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub status: Status,
    pub case: String,
    pub config_file: String,
    pub steps: u64,
    pub simulated_time: f64,
    pub wall_seconds: f64,
    pub threads: usize,
    pub particles: std::collections::BTreeMap<String, usize>,
    pub particles_total: usize,
    pub capacity: usize,
    /// Σ m over metal, kg (kg/m in 2-D).
    pub total_mass: f64,
    /// Σ m h over all particles, J (J/m in 2-D).
    pub total_energy: f64,
    /// Σ r0^d over metal, m³ (m² in 2-D).
    pub metal_volume: f64,
    /// Particles deleted for leaving the domain (`domain.on_exit: remove`), with
    /// their mass (not in `total_mass`).
    pub removed: crate::chain::Removed,
    pub dt: DtStats,
    /// Frames in the result file.
    pub frames: u64,
    pub result: PathBuf,
    pub last_checkpoint: Option<PathBuf>,
    pub stages: std::collections::BTreeMap<String, crate::stage::Figures>,
    pub error: Option<String>,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct DtStats {
    pub min: f64,
    pub max: f64,
    pub last: f64,
}

/// What takes a run's steps when one process does not hold all of it (a run split
/// over ranks): the first rank's runner hands each step and each checkpoint to it,
/// and asks for the whole table only when it reads it (a frame, a probe,
/// `until_solid`, the end).
pub trait Engine: Send {
    /// One step of `state`, in place: its step, time, removed count and stage
    /// states; its table is the run's as last gathered. On error `state` is the
    /// last good one.
    fn step(
        &mut self,
        setup: &RunSetup,
        state: &mut RunState,
        ws: &mut Workspace,
    ) -> Result<f64, StepError>;
    /// Makes `state.table` the run's whole table as of its last good step.
    fn gather(&mut self, state: &mut RunState);
    /// Writes the checkpoint `snap` describes into `dir`, keeping the newest `keep`:
    /// `snap` is the run's but for its table, which has no rows; the rows are the
    /// engine's (a run over ranks writes each rank's in a piece of its own, with the
    /// split, so that a run resumed from it takes the same steps).
    fn checkpoint(
        &mut self,
        dir: &Path,
        snap: Snapshot,
        keep: usize,
    ) -> Result<PathBuf, CheckpointError>;
    /// The run takes no more steps.
    fn finish(&mut self) {}
}

/// A run in an output folder: machinery, state, and where it writes.
pub struct Runner {
    /// Takes the steps instead of [`RunSetup::step`] (a run over ranks).
    engine: Option<Box<dyn Engine>>,
    pub setup: RunSetup,
    pub state: RunState,
    /// The stages' scratch (not checkpointed).
    workspace: Workspace,
    /// The buffers of the state before the last step, reused for the next.
    spare: Option<RunState>,
    dir: PathBuf,
    run_id: String,
    capacity: usize,
    sink: Option<NetcdfSink>,
    vtu: Option<VtuSink>,
    frames_on_grid: u64,
    /// The time of the next probe sample (with `output.probes_every`; without,
    /// every step takes one).
    next_probe_time: f64,
    next_checkpoint_time: f64,
    wall_before: f64,
    dt_stats: (f64, f64, f64),
    last_checkpoint: Option<PathBuf>,
    /// The folder's lock, held while the runner lives.
    _lock: RunLock,
}

fn io(path: &Path, message: &str) -> impl FnOnce(std::io::Error) -> RunError {
    let path = path.to_path_buf();
    let message = message.to_string();
    move |source| RunError::Io {
        path,
        message,
        cause: source,
    }
}

fn result_path(dir: &Path) -> PathBuf {
    dir.join("result.nc")
}

/// The step in a checkpoint's file name (`step_NNNNNNNNNN.ckpt`).
fn checkpoint_step(p: &Path) -> Option<u64> {
    p.file_name()?
        .to_str()?
        .strip_prefix("step_")?
        .strip_suffix(".ckpt")?
        .parse()
        .ok()
}

fn checkpoint_dir(dir: &Path) -> PathBuf {
    dir.join("checkpoints")
}

/// Refuses a folder that holds another run's files (unless `force`) or that cannot
/// be written. Writes nothing but a probe file it removes again.
fn claim_dir(dir: &Path, force: bool) -> Result<RunLock, RunError> {
    fs::create_dir_all(dir).map_err(io(dir, "cannot create the output folder"))?;
    // a live run's folder is refused before anything in it is looked at, with
    // --force too
    let lock = RunLock::acquire(dir)?;
    let result = result_path(dir);
    let ckpts = checkpoint::list(&checkpoint_dir(dir));
    let mut found = vec![];
    if result.exists() {
        found.push("result.nc".to_string());
    }
    for f in ["result.pvd", "summary.json"] {
        if dir.join(f).exists() {
            found.push(f.to_string());
        }
    }
    if !ckpts.is_empty() {
        found.push(format!("{} checkpoint(s)", ckpts.len()));
    }
    if !found.is_empty() && !force {
        return Err(RunError::Occupied {
            dir: dir.to_path_buf(),
            what: found.join(", "),
        });
    }
    let probe = dir.join(".mpscast-write-probe");
    fs::write(&probe, b"probe").map_err(io(dir, "the output folder cannot be written"))?;
    fs::remove_file(&probe).map_err(io(dir, "the output folder cannot be written"))?;
    if force {
        if result.exists() {
            fs::remove_file(&result).map_err(io(&result, "cannot remove the old result"))?;
        }
        for p in ckpts {
            checkpoint::remove(&p).map_err(io(&p, "cannot remove the old checkpoint"))?;
        }
        let _ = fs::remove_file(dir.join("summary.json"));
        let _ = fs::remove_file(dir.join("result.pvd"));
        let _ = fs::remove_dir_all(dir.join("vtu"));
    }
    fs::create_dir_all(checkpoint_dir(dir))
        .map_err(io(dir, "cannot create the checkpoint folder"))?;
    Ok(lock)
}

fn vtu_sink(setup: &RunSetup, dir: &Path) -> Result<Option<VtuSink>, RunError> {
    if setup.case.config.output.format.contains(&Format::Vtu) {
        Ok(Some(
            VtuSink::open(
                dir,
                &setup
                    .materials
                    .list
                    .iter()
                    .map(|m| m.name.clone())
                    .collect::<Vec<_>>(),
            )
            .map_err(io(dir, "cannot create the vtu folder"))?,
        ))
    } else {
        Ok(None)
    }
}

fn make_run_id(text: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let mut h = crc32fast::Hasher::new();
    h.update(text.as_bytes());
    h.update(&nanos.to_le_bytes());
    h.update(&std::process::id().to_le_bytes());
    format!("{:08x}-{:x}", h.finalize(), nanos)
}

impl Runner {
    /// Starts a new run of `setup` in `dir`: claims the folder, creates the result
    /// file and writes the initial frame.
    pub fn start(
        setup: RunSetup,
        table: crate::table::ParticleTable,
        dir: &Path,
        force: bool,
    ) -> Result<Runner, RunError> {
        let lock = claim_dir(dir, force)?;
        let capacity = setup.capacity(table.len());
        let case = &setup.case;
        let run_id = make_run_id(&case.text);
        let overrides: Vec<String> = case.overrides.iter().map(|o| o.to_string()).collect();
        let materials: Vec<String> = setup
            .materials
            .list
            .iter()
            .map(|m| m.name.clone())
            .collect();
        let state = setup.initial_state(table);
        let sink = NetcdfSink::create(
            &result_path(dir),
            &FileInfo {
                capacity,
                dim: case.config.dimension,
                config_text: &case.text,
                config_file: &case.file,
                overrides: &overrides.join("\n"),
                run_id: &run_id,
                title: &case.config.name,
                materials: &materials,
                series: &crate::series::sample(&setup, &state),
                probes: &case.config.probes,
            },
        )?;
        let vtu = vtu_sink(&setup, dir)?;
        let mut r = Runner {
            engine: None,
            next_checkpoint_time: setup
                .case
                .config
                .checkpoint
                .every_time
                .unwrap_or(f64::INFINITY),
            workspace: setup.workspace(),
            setup,
            state,
            spare: None,
            dir: dir.to_path_buf(),
            run_id,
            capacity,
            sink: Some(sink),
            vtu,
            frames_on_grid: 0,
            next_probe_time: 0.0,
            wall_before: 0.0,
            dt_stats: (f64::INFINITY, 0.0, 0.0),
            last_checkpoint: None,
            _lock: lock,
        };
        r.write_frame(0)?;
        r.frames_on_grid = 1;
        r.sample_probes()?;
        Ok(r)
    }

    /// Resumes the run saved in `checkpoint`, writing on into the same folder.
    /// `overrides` may change only `time.*`, `output.every` and `checkpoint.*` (for
    /// example to run further); anything else would not be the same run.
    pub fn resume(
        path: &Path,
        overrides: &[Override],
        registry: &StageRegistry,
        limits: &Limits,
    ) -> Result<Runner, RunError> {
        for o in overrides {
            let ok = o.path.starts_with("time.") || o.path.starts_with("checkpoint.");
            if !ok {
                return Err(RunError::Resume(format!(
                    "--set {o}: only time.* and checkpoint.* can change when resuming"
                )));
            }
        }
        let (setup, state, snap) = restore_within(path, overrides, registry, limits)?;
        let ckdir = path.parent().unwrap_or(Path::new("."));
        let dir = ckdir.parent().unwrap_or(Path::new(".")).to_path_buf();
        let lock = RunLock::acquire(&dir)?;
        // The frames and checkpoints after this checkpoint belong to the run this
        // one replaces: they go, so that whenever the resumed run ends its result,
        // checkpoints and summary tell of it alone.
        let keep = snap.frames_on_grid as usize;
        let sink = NetcdfSink::reopen(
            &result_path(&dir),
            &snap.run_id,
            &snap.config_text,
            snap.capacity,
            snap.table.dim,
            keep,
            snap.time,
        )?;
        let next_probe_time = match setup.case.config.output.probes_every {
            Some(every) => crate::chain::next_grid_time(snap.time, every),
            None => 0.0,
        };
        for p in checkpoint::list(ckdir) {
            if checkpoint_step(&p).is_some_and(|s| s > snap.step) {
                checkpoint::remove(&p).map_err(io(&p, "cannot remove a later checkpoint"))?;
            }
        }
        let mut vtu = vtu_sink(&setup, &dir)?;
        if let Some(v) = vtu.as_mut() {
            v.keep_frames(keep)
                .map_err(io(&dir, "cannot remove the later VTU frames"))?;
        }
        let next_checkpoint_time = match setup.case.config.checkpoint.every_time {
            Some(_) => snap.next_checkpoint_time,
            None => f64::INFINITY,
        };
        Ok(Runner {
            engine: None,
            workspace: setup.workspace(),
            setup,
            state,
            spare: None,
            dir,
            run_id: snap.run_id,
            capacity: snap.capacity,
            sink: Some(sink),
            vtu,
            frames_on_grid: snap.frames_on_grid,
            next_probe_time,
            next_checkpoint_time,
            wall_before: snap.wall_seconds,
            dt_stats: snap.dt_stats,
            last_checkpoint: Some(path.to_path_buf()),
            _lock: lock,
        })
    }

    /// Steps with `engine` from now on.
    pub fn with_engine(mut self, engine: Box<dyn Engine>) -> Runner {
        self.engine = Some(engine);
        self
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn result_path(&self) -> PathBuf {
        result_path(&self.dir)
    }

    fn write_frame(&mut self, index: u64) -> Result<(), RunError> {
        let sink = self.sink.as_mut().expect("sink open");
        let series = crate::series::sample(&self.setup, &self.state);
        sink.write_frame(index as usize, self.state.time, &self.state.table, &series)?;
        if let Some(v) = self.vtu.as_mut() {
            v.write_frame(index as usize, self.state.time, &self.state.table)
                .map_err(io(&self.dir, "cannot write the VTU frame"))?;
        }
        Ok(())
    }

    /// The run's snapshot with `table` for its table.
    fn snapshot(&self, wall: f64, table: crate::table::ParticleTable) -> Snapshot {
        let case = &self.setup.case;
        Snapshot {
            config_text: case.text.clone(),
            config_file: case.file.clone(),
            overrides: case.overrides.clone(),
            run_id: self.run_id.clone(),
            step: self.state.step,
            time: self.state.time,
            table,
            stage_states: self
                .setup
                .stages
                .iter()
                .zip(&self.state.stage_states)
                .map(|(s, ss)| s.encode_state(ss))
                .collect(),
            frames_on_grid: self.frames_on_grid,
            next_checkpoint_time: self.next_checkpoint_time,
            capacity: self.capacity,
            wall_seconds: wall,
            dt_stats: self.dt_stats,
            removed: self.state.removed,
            stage_layouts: self
                .setup
                .stages
                .iter()
                .map(|s| (s.name().to_string(), s.layout()))
                .collect(),
            format_version: checkpoint::FORMAT_VERSION,
        }
    }

    /// Reads the probes into the result when a sample is due: every step, or at
    /// the first step at or past each multiple of `output.probes_every`.
    fn sample_probes(&mut self) -> Result<(), RunError> {
        let c = &self.setup.case.config;
        if c.probes.is_empty() {
            return Ok(());
        }
        if let Some(every) = c.output.probes_every {
            if self.state.time + 1e-9 * every < self.next_probe_time {
                return Ok(());
            }
            self.next_probe_time = crate::chain::next_grid_time(self.state.time, every);
        }
        let readings = crate::probes::read(&self.state.table, &c.probes);
        let sink = self.sink.as_mut().expect("sink open");
        sink.write_probes(sink.probe_samples(), self.state.time, &readings)?;
        Ok(())
    }

    /// Writes a checkpoint of the current state.
    pub fn checkpoint(&mut self, wall: f64) -> Result<PathBuf, RunError> {
        // the result holds everything up to the checkpoint before it is written
        if let Some(s) = self.sink.as_mut() {
            s.sync()?;
        }
        let dir = checkpoint_dir(&self.dir);
        if let Some(last) = self.last_checkpoint.as_ref() {
            // the state is the one it was resumed from, no step later: that
            // checkpoint holds it (a run over other ranks would write other pieces
            // over its pieces)
            if checkpoint_step(last) == Some(self.state.step) && last.exists() {
                return Ok(last.clone());
            }
        }
        let p = if self.engine.is_some() {
            let mut rows = crate::table::ParticleTable::new(self.state.table.dim);
            rows.next_id = self.state.table.next_id;
            let snap = self.snapshot(wall, rows);
            let e = self.engine.as_mut().expect("an engine");
            e.checkpoint(&dir, snap, KEEP_CHECKPOINTS)?
        } else {
            let snap = self.snapshot(wall, self.state.table.clone());
            checkpoint::write(&dir, &snap, KEEP_CHECKPOINTS)?
        };
        self.last_checkpoint = Some(p.clone());
        Ok(p)
    }

    /// Runs until the end time (or `time.max_steps`), Ctrl-C (`interrupt`), or a
    /// failure. Always leaves a checkpoint and a closed result file.
    pub fn run(
        &mut self,
        interrupt: &AtomicBool,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Summary, RunError> {
        let t0 = Instant::now();
        let wall = |me: &Runner| me.wall_before + t0.elapsed().as_secs_f64();
        let cfg = self.setup.case.config.clone();
        let every = cfg.output.every;
        let eps = 1e-9 * every;
        let mut last_frame_time = self.state.time;
        let end_reached = |s: &RunState| s.time >= cfg.time.end - 1e-12 * cfg.time.end;
        let outcome: Result<Status, RunError> = loop {
            if end_reached(&self.state) {
                break Ok(Status::Finished);
            }
            if cfg.time.until_solid && self.setup.all_solid(&self.state) {
                break Ok(Status::Solidified);
            }
            if cfg.time.max_steps.is_some_and(|m| self.state.step >= m) {
                break Ok(Status::MaxSteps);
            }
            if interrupt.load(Ordering::SeqCst) {
                break Ok(Status::Interrupted);
            }
            let stepped = match self.engine.as_mut() {
                Some(e) => e.step(&self.setup, &mut self.state, &mut self.workspace),
                None => {
                    let mut next = self.spare.take().unwrap_or_else(|| RunState {
                        step: 0,
                        time: 0.0,
                        table: crate::table::ParticleTable::new(cfg.dimension),
                        stage_states: vec![],
                        removed: Default::default(),
                    });
                    let r = self.setup.step(&self.state, &mut next, &mut self.workspace);
                    if r.is_ok() {
                        std::mem::swap(&mut self.state, &mut next);
                    }
                    self.spare = Some(next);
                    r
                }
            };
            match stepped {
                Ok(dt) => {
                    self.dt_stats = (self.dt_stats.0.min(dt), self.dt_stats.1.max(dt), dt);
                }
                Err(e) => {
                    break Err(RunError::Failed {
                        error: e,
                        checkpoint: PathBuf::new(),
                    });
                }
            }
            let frame_due =
                self.state.time + eps >= crate::chain::grid_time(self.frames_on_grid, every);
            let by_steps = cfg
                .checkpoint
                .every_steps
                .is_some_and(|n| self.state.step.is_multiple_of(n));
            let by_time = self.state.time + eps >= self.next_checkpoint_time;
            if let Some(e) = self.engine.as_mut() {
                // what follows reads the table (the engine writes the checkpoints)
                if !cfg.probes.is_empty() || frame_due || cfg.time.until_solid {
                    e.gather(&mut self.state);
                }
            }
            if let Err(e) = self.sample_probes() {
                break Err(e);
            }
            if frame_due {
                if let Err(e) = self.write_frame(self.frames_on_grid) {
                    break Err(e);
                }
                last_frame_time = self.state.time;
                self.frames_on_grid += 1;
            }
            if by_time {
                let every_t = cfg.checkpoint.every_time.unwrap_or(f64::INFINITY);
                while self.next_checkpoint_time <= self.state.time + eps {
                    self.next_checkpoint_time += every_t;
                }
            }
            if by_steps || by_time {
                if let Err(e) = self.checkpoint(wall(self)) {
                    break Err(e);
                }
            }
            progress(&Progress {
                step: self.state.step,
                time: self.state.time,
                end: cfg.time.end,
                dt: self.dt_stats.2,
                wall_seconds: wall(self),
                solid_fraction: cfg
                    .time
                    .until_solid
                    .then(|| crate::series::metal_solid_fraction(&self.state.table).unwrap_or(0.0)),
            });
        };
        if let Some(e) = self.engine.as_mut() {
            // the last good step's whole table, for the end frame
            e.gather(&mut self.state);
        }
        // Whatever happened, the current state is a good one: save it and close the file.
        let status = match &outcome {
            Ok(s) => *s,
            Err(_) => Status::Failed,
        };
        let mut extra_frame = None;
        if matches!(
            status,
            Status::Finished | Status::Solidified | Status::MaxSteps
        ) && self.state.time > last_frame_time
        {
            // An end frame off the output grid; a resumed run writes over it.
            extra_frame = Some(self.write_frame(self.frames_on_grid));
        }
        let ck = self.checkpoint(wall(self));
        if let Some(e) = self.engine.as_mut() {
            e.finish();
        }
        // series.csv from the file's series, so that it holds a resumed run's
        // earlier frames too
        let series_write = self.sink.as_ref().map(|s| {
            let path = self.dir.join("series.csv");
            s.series().map_err(RunError::from).and_then(|c| {
                checkpoint::write_atomic(&path, crate::series::to_csv(&c).as_bytes())
                    .map_err(io(&path, "cannot write the time series"))
            })
        });
        let probes_write = self.sink.as_ref().map(|s| {
            let path = self.dir.join("probes.csv");
            s.probes_csv()
                .map_err(RunError::from)
                .and_then(|c| match c {
                    Some(text) => checkpoint::write_atomic(&path, text.as_bytes())
                        .map_err(io(&path, "cannot write the probe samples")),
                    None => Ok(()),
                })
        });
        let close = self.sink.take().map(|s| s.close()).unwrap_or(Ok(()));
        let error = outcome.as_ref().err().map(|e| match (e, &ck) {
            (RunError::Failed { error, .. }, Ok(p)) => {
                format!("{error}\nthe last good step is saved in {}", p.display())
            }
            (e, _) => e.to_string(),
        });
        // the end frame off the output grid is in the file too
        let frames = self.frames_on_grid + extra_frame.is_some() as u64;
        let summary = self.summary(status, wall(self), error, frames);
        let summary_write = serde_json::to_vec_pretty(&summary)
            .map_err(std::io::Error::other)
            .and_then(|b| checkpoint::write_atomic(&self.dir.join("summary.json"), &b));
        let ck = ck?;
        if let Some(Err(e)) = extra_frame {
            return Err(e);
        }
        close?;
        series_write.unwrap_or(Ok(()))?;
        probes_write.unwrap_or(Ok(()))?;
        summary_write.map_err(io(
            &self.dir.join("summary.json"),
            "cannot write the summary",
        ))?;
        match outcome {
            Ok(Status::Interrupted) => Err(RunError::Interrupted {
                step: self.state.step,
                time: self.state.time,
                checkpoint: ck,
            }),
            Ok(_) => Ok(summary),
            Err(RunError::Failed { error, .. }) => Err(RunError::Failed {
                error,
                checkpoint: ck,
            }),
            Err(e) => Err(e),
        }
    }

    /// Wall seconds each stage took in this session's steps, by name, in chain order.
    pub fn stage_seconds(&self) -> Vec<(&'static str, f64)> {
        self.setup
            .stages
            .iter()
            .map(|s| s.name())
            .zip(self.workspace.stage_seconds().iter().copied())
            .collect()
    }

    /// The run's figures as they stand, with the frames its result file holds.
    pub fn summary(
        &self,
        status: Status,
        wall: f64,
        error: Option<String>,
        frames: u64,
    ) -> Summary {
        let t = &self.state.table;
        let counts = t.count_by_kind();
        let particles = Kind::ALL
            .iter()
            .map(|k| (k.name().to_string(), counts[*k as usize]))
            .collect();
        let stages = self
            .setup
            .stages
            .iter()
            .zip(&self.state.stage_states)
            .enumerate()
            .map(|(i, (s, ss))| {
                (
                    s.name().to_string(),
                    s.figures(ss, self.workspace.scratch(i)),
                )
            })
            .collect();
        Summary {
            status,
            case: self.setup.case.config.name.clone(),
            config_file: self.setup.case.file.clone(),
            steps: self.state.step,
            simulated_time: self.state.time,
            wall_seconds: wall,
            threads: rayon::current_num_threads(),
            particles,
            particles_total: t.len(),
            capacity: self.capacity,
            total_mass: t.metal_mass(),
            total_energy: t.total_energy(),
            metal_volume: t.metal_volume(),
            removed: self.state.removed,
            dt: DtStats {
                min: self.dt_stats.0,
                max: self.dt_stats.1,
                last: self.dt_stats.2,
            },
            frames,
            result: self.result_path(),
            last_checkpoint: self.last_checkpoint.clone(),
            stages,
            error,
        }
    }
}

/// Each stage's state from a checkpoint, by the format policy (checkpoint.rs): a
/// format-2 state resumes only into a stage of the same name whose state has the
/// layout it was written with, or one the stage migrates from; a format-1 state goes
/// through the stage's migration.
/// Any other is refused, naming the stage.
pub fn restore_states(
    setup: &RunSetup,
    snap: &Snapshot,
    path: &Path,
) -> Result<Vec<crate::stage::StageState>, RunError> {
    let refuse = |name: &str, message: String| {
        RunError::Checkpoint(CheckpointError::Decode {
            path: path.to_path_buf(),
            message: format!("state of stage `{name}`: {message}"),
        })
    };
    let mut out = Vec::new();
    for (i, (st, bytes)) in setup.stages.iter().zip(&snap.stage_states).enumerate() {
        let bytes = if snap.format_version == 1 {
            st.migrate_state(1, bytes)
                .map_err(|m| refuse(st.name(), m))?
        } else {
            match snap.stage_layouts.get(i) {
                Some((name, layout)) if name == st.name() && *layout == st.layout() => {
                    bytes.clone()
                }
                Some((name, layout)) if name == st.name() => match st.migrate_layout(*layout, bytes) {
                    Some(migrated) => migrated.map_err(|m| refuse(st.name(), m))?,
                    None => return Err(refuse(
                        st.name(),
                        format!(
                            "written with state layout {layout:016x}, this build's is {:016x}: the stage's state changed and no migration reads the old one (regenerate the checkpoint, or resume it with the version that wrote it)",
                            st.layout()
                        ),
                    )),
                },
                other => {
                    return Err(refuse(
                        st.name(),
                        format!(
                            "the checkpoint has stage {:?} at position {i}",
                            other.map(|o| &o.0)
                        ),
                    ))
                }
            }
        };
        out.push(st.decode_state(&bytes).map_err(|m| refuse(st.name(), m))?);
    }
    Ok(out)
}

/// A decoded checkpoint's table against its case: a checksum proves the bytes are
/// the ones written, not that whoever wrote them wrote a state this case can step.
fn check_restored(setup: &RunSetup, snap: &Snapshot) -> Result<(), String> {
    let t = &snap.table;
    let c = &setup.case.config;
    if t.dim != c.dimension {
        return Err(format!(
            "its table is {}-D, its case {}-D",
            t.dim, c.dimension
        ));
    }
    if t.next_id as usize > snap.capacity {
        return Err(format!(
            "particle ids reach {}, beyond its capacity {}",
            t.next_id, snap.capacity
        ));
    }
    let materials = setup.materials.list.len();
    let dm = &setup.domain;
    for i in 0..t.len() {
        let bad = |what: String| Err(format!("particle {} {what}", t.id[i]));
        if t.material[i] as usize >= materials {
            return bad(format!("has material {} of {materials}", t.material[i]));
        }
        let x = t.pos(i);
        if !(0..t.dim).all(|a| x[a] >= dm.min[a] && x[a] <= dm.max[a]) {
            return bad(format!("is at {x:?} m, outside the domain"));
        }
        let positive = [t.mass[i], t.r0[i], t.density[i], t.temperature[i]];
        if !positive.iter().all(|v| v.is_finite() && *v > 0.0)
            || !t.velocity[t.dim * i..t.dim * (i + 1)]
                .iter()
                .all(|v| v.is_finite())
            || !(t.enthalpy[i].is_finite() && (0.0..=1.0).contains(&t.solid_fraction[i]))
        {
            return bad("has a state no run writes (a mass, r0, density or temperature not positive, or a value not finite)".into());
        }
    }
    if !(snap.time.is_finite() && snap.time >= 0.0) {
        return Err(format!("its time is {}", snap.time));
    }
    Ok(())
}

/// The run saved in a checkpoint, rebuilt without its output folder: the chain, its
/// state and the rest of the snapshot (whose table is moved into the state). For
/// resuming it in a folder ([`Runner::resume`]) or in memory (the golden-checkpoint
/// test, `checkpoint info`). `overrides` as for [`Runner::resume`].
pub fn restore(
    path: &Path,
    overrides: &[Override],
    registry: &StageRegistry,
) -> Result<(RunSetup, RunState, Snapshot), RunError> {
    restore_within(path, overrides, registry, &Limits::machine())
}

/// [`restore`] with the case held to `limits` (as [`RunSetup::prepare_within`]).
pub fn restore_within(
    path: &Path,
    overrides: &[Override],
    registry: &StageRegistry,
    limits: &Limits,
) -> Result<(RunSetup, RunState, Snapshot), RunError> {
    restore_snapshot(checkpoint::read(path)?, path, overrides, registry, limits)
}

/// What rank `rank` of a run over `ranks` ranks resumes from a checkpoint: its own
/// piece when as many ranks wrote it, else the whole table.
pub struct Share {
    pub setup: RunSetup,
    pub state: RunState,
    /// The split the checkpoint's ranks ran with (a manifest's), as the split
    /// encodes it.
    pub split: Option<Vec<u8>>,
    /// Whether `state.table` holds this rank's piece alone.
    pub piece: bool,
}

/// [`restore_within`] for rank `rank` of `ranks`: reads the manifest and this rank's
/// piece only, when the checkpoint has `ranks` pieces.
pub fn restore_share(
    path: &Path,
    overrides: &[Override],
    registry: &StageRegistry,
    limits: &Limits,
    rank: usize,
    ranks: usize,
) -> Result<Share, RunError> {
    let manifest = checkpoint::read_manifest(path)?;
    let split = manifest.as_ref().map(|m| m.split.clone());
    let (snap, piece) = match manifest {
        Some(m) if m.pieces.len() == ranks => {
            let rows = checkpoint::read_piece(path, &m, rank)?;
            let mut snap = m.snapshot;
            snap.table = rows;
            (snap, true)
        }
        _ => (checkpoint::read(path)?, false),
    };
    let (setup, state, _) = restore_snapshot(snap, path, overrides, registry, limits)?;
    Ok(Share {
        setup,
        state,
        split,
        piece,
    })
}

/// The run of snapshot `snap`, read from `path`, as [`restore_within`] gives it.
fn restore_snapshot(
    snap: Snapshot,
    path: &Path,
    overrides: &[Override],
    registry: &StageRegistry,
    limits: &Limits,
) -> Result<(RunSetup, RunState, Snapshot), RunError> {
    let mut all = snap.overrides.clone();
    all.extend_from_slice(overrides);
    let case = load_str(&snap.config_text, &snap.config_file, &all)?;
    let (setup, _) = RunSetup::prepare_within(case, registry, limits)?;
    if setup.stages.len() != snap.stage_states.len() {
        return Err(RunError::Resume(
            "the checkpoint's stage count differs from its case".into(),
        ));
    }
    check_restored(&setup, &snap).map_err(|message| {
        RunError::Checkpoint(CheckpointError::Decode {
            path: path.to_path_buf(),
            message,
        })
    })?;
    let stage_states = restore_states(&setup, &snap, path)?;
    let mut snap = snap;
    let dim = snap.table.dim;
    let state = RunState {
        step: snap.step,
        time: snap.time,
        table: std::mem::replace(&mut snap.table, crate::table::ParticleTable::new(dim)),
        stage_states,
        removed: snap.removed,
    };
    // `snap` keeps everything but the table, which is the state's now
    Ok((setup, state, snap))
}
