//! A run split over ranks (design §9). Each rank holds the rows that lie in its box
//! of a bisection of the first state ([`super::Partition`]), in ascending id order.
//! A step:
//! 1. Δt: the smallest of every rank's limit (and what sets it);
//! 2. ghosts: each rank lends its neighbours its rows within the halo width of their
//!    boxes, two of the chain's reaches (a neighbour's own derived values, such as
//!    its number density or moment matrix, are then computed from a whole
//!    neighbourhood) and the way a particle can go in a step;
//! 3. the chain's stages on the rank's rows and ghosts, the columns a stage reads
//!    that an earlier stage of the step wrote refreshed before it; a stage that adds
//!    or removes rows (`Stage::over_own_rows`) runs on each rank's own rows, the
//!    rows it moved out of their box then go to their new rank, and the ghosts are
//!    made anew;
//! 4. the state check over every rank (any rank's failure fails all of them, with
//!    its diagnosis, and every rank's rows go back to the step's start), then the
//!    rows that left their box to their new owner.
//!
//! The first rank gathers every row, in id order, as one process would hold them,
//! when its runner reads the table: the runner writes its frames from that, and the
//! probes (stages that write nothing) read it there. A checkpoint is written by every
//! rank, each its own rows as a piece, then the manifest by the first rank
//! (`mpscast_pipeline::checkpoint`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mpscast_pipeline::chain::{RunSetup, RunState, StepError, Workspace};
use mpscast_pipeline::checkpoint::{self, CheckpointError, Manifest, Piece, Snapshot};
use mpscast_pipeline::comm::{from_bytes, to_bytes, Comm, Ghosts, Ranks};
use mpscast_pipeline::driver::Engine;
use mpscast_pipeline::stage::{Field, COLUMN_FIELDS};
use mpscast_pipeline::table::ParticleTable;

use super::{Method, Partition, Region};

/// Why a chain cannot be split over ranks.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SplitError(pub String);

/// One rank's share of a run.
pub struct SplitRun {
    comm: Arc<dyn Comm>,
    /// Each rank's box (they tile space).
    regions: Vec<Region>,
    /// This rank's rows and the chain's states.
    local: RunState,
    /// How far from its box a rank's ghosts reach, m.
    width: f64,
    /// Stages that write (run on every rank's rows) and those that only read (run
    /// on the gathered table of the first rank).
    writer: Vec<bool>,
}

/// Refuses a chain whose probe comes ahead of a stage that writes (over ranks it
/// would read the step's end instead of the middle), or with a stage that writes
/// and is not made for ranks.
pub fn check(setup: &RunSetup) -> Result<(), SplitError> {
    let last_writer = setup.stages.iter().rposition(|st| !st.writes().is_empty());
    for (k, st) in setup.stages.iter().enumerate() {
        if st.writes().is_empty() && last_writer.is_some_and(|w| k < w) {
            return Err(SplitError(format!(
                "probe `{}` (stages[{k}]) comes before a stage that writes; over ranks a probe reads the step's end, so it must come after the last stage that writes",
                st.name()
            )));
        }
        if !st.writes().is_empty() && !st.over_ranks() {
            return Err(SplitError(format!(
                "stage `{}` (stages[{k}]) writes the table but is not made for ranks (`Stage::over_ranks`): run the case in one process",
                st.name()
            )));
        }
    }
    Ok(())
}

const STOP: u8 = 0;
const STEP: u8 = 1;
const GATHER: u8 = 2;
const CHECKPOINT: u8 = 3;

/// A split is made again when the most rows a rank holds pass the mean by this.
pub const REBALANCE: f64 = 0.10;

impl SplitRun {
    /// This rank's share of `state`, which every rank holds whole (each built the
    /// same scene, or read the same checkpoint).
    pub fn new(
        comm: Arc<dyn Comm>,
        setup: &RunSetup,
        state: &RunState,
    ) -> Result<Self, SplitError> {
        Self::with_regions(comm, setup, state, None)
    }

    /// The same with the split `saved` if given (a checkpoint's, for as many ranks),
    /// else by bisection.
    pub fn with_regions(
        comm: Arc<dyn Comm>,
        setup: &RunSetup,
        state: &RunState,
        saved: Option<SavedSplit>,
    ) -> Result<Self, SplitError> {
        Self::build(comm, setup, state, saved, false)
    }

    /// This rank's share of a run resumed from a checkpoint (`share`, from
    /// [`mpscast_pipeline::driver::restore_share`]): its own piece with the split it
    /// was written with, or its rows of the whole table.
    pub fn resumed(
        comm: Arc<dyn Comm>,
        share: &mpscast_pipeline::driver::Share,
    ) -> Result<Self, SplitError> {
        let saved = share.split.as_deref().and_then(SavedSplit::decode);
        if share.piece
            && saved
                .as_ref()
                .is_none_or(|s| s.regions.len() != comm.size())
        {
            return Err(SplitError(
                "the checkpoint's manifest has a piece for each rank but no split that reads"
                    .into(),
            ));
        }
        Self::build(comm, &share.setup, &share.state, saved, share.piece)
    }

    /// `state`'s rows are this rank's already when `piece`.
    fn build(
        comm: Arc<dyn Comm>,
        setup: &RunSetup,
        state: &RunState,
        saved: Option<SavedSplit>,
        piece: bool,
    ) -> Result<Self, SplitError> {
        check(setup)?;
        let t = &state.table;
        let (regions, width, mine) = match saved.filter(|s| s.regions.len() == comm.size()) {
            // the split the run had, and its ghosts' width: a rank's piece need not
            // hold the largest particles the width was made for
            Some(SavedSplit { regions, width }) => {
                let mine = if piece {
                    (0..t.len()).collect()
                } else {
                    let d = t.dim;
                    let me = comm.rank();
                    (0..t.len())
                        .filter(|&i| owner(&regions, &t.position[i * d..(i + 1) * d]) == me)
                        .collect()
                };
                (regions, width, mine)
            }
            None => {
                let (part, mine) = share(&*comm, t);
                let reach = setup
                    .stages
                    .iter()
                    .filter(|s| !s.writes().is_empty())
                    .map(|s| s.reach(&setup.case.config.kernel))
                    .fold(0.0, f64::max);
                // every rank holds the whole table here
                let r0max = t.r0.iter().cloned().fold(setup.case.config.r0, f64::max);
                (part.regions, (2.0 * reach + 2.0) * r0max, mine)
            }
        };
        let local = RunState {
            step: state.step,
            time: state.time,
            table: t.select(&mine),
            stage_states: setup.clone_states(&state.stage_states),
            removed: state.removed,
        };
        tracing::info!(
            rank = comm.rank(),
            ranks = comm.size(),
            rows = local.table.len(),
            "run split over ranks by bisection"
        );
        Ok(SplitRun {
            writer: setup
                .stages
                .iter()
                .map(|s| !s.writes().is_empty())
                .collect(),
            comm,
            regions,
            local,
            width,
        })
    }

    /// Splits the rows again by bisection of where they are now.
    fn resplit(&mut self) {
        let all = self.comm.all_gather(encode(&self.local.table));
        let t = merged(self.local.table.dim, self.local.table.next_id, &all);
        let (part, mine) = share(&*self.comm, &t);
        self.local.table = t.select(&mine);
        self.regions = part.regions;
    }

    /// Whether the chain has stages that write nothing (probes): the first rank
    /// runs them over the gathered table after each step.
    fn has_probes(&self) -> bool {
        self.writer.iter().any(|&w| !w)
    }

    fn owner(&self, x: &[f64]) -> usize {
        owner(&self.regions, x)
    }

    /// This rank's rows followed by its ghosts, rank by rank, and the plan of their
    /// refresh.
    fn with_ghosts(&self) -> (ParticleTable, Ghosts) {
        let (t, me, n) = (&self.local.table, self.comm.rank(), self.comm.size());
        let d = t.dim;
        let send: Vec<Vec<usize>> = (0..n)
            .map(|b| {
                if b == me {
                    return vec![];
                }
                (0..t.len())
                    .filter(|&i| {
                        self.regions[b].distance(&t.position[i * d..(i + 1) * d]) < self.width
                    })
                    .collect()
            })
            .collect();
        let to = send.iter().map(|rows| encode(&t.select(rows))).collect();
        let got = self.comm.exchange(to);
        let mut ext = t.clone();
        let mut recv = vec![0..0; n];
        for (a, bytes) in got.iter().enumerate() {
            if a == me {
                continue;
            }
            let start = ext.len();
            ext.append(&decode::<ParticleTable>(bytes));
            recv[a] = start..ext.len();
        }
        ext.next_id = t.next_id;
        (ext, Ghosts { send, recv })
    }

    /// One step of this rank's rows; every rank calls it together. An error is every
    /// rank's (the first failing rank's diagnosis), and leaves the rows as they were.
    pub fn step_local(&mut self, setup: &RunSetup, ws: &mut Workspace) -> Result<f64, StepError> {
        let before = (setup.clone_run(&self.local), self.regions.clone());
        let r = self.try_step(setup, ws);
        if r.is_err() {
            (self.local, self.regions) = before;
        }
        r
    }

    fn try_step(&mut self, setup: &RunSetup, ws: &mut Workspace) -> Result<f64, StepError> {
        let comm_arc = self.comm.clone();
        let comm = &*comm_arc;
        let (dt, limiter, _) = setup.dt_limit(&self.local);
        let limits = comm.all_gather(encode(&(dt, limiter)));
        let (dt, limiter) = limits.iter().map(|b| decode::<(f64, String)>(b)).fold(
            (f64::INFINITY, String::new()),
            |a, b| if b.0 < a.0 { b } else { a },
        );
        if !(dt >= setup.case.config.time.dt_min) {
            return Err(setup.dt_too_small(&self.local, dt, &limiter, vec![]));
        }
        let (dt, end) = setup.landing(self.local.time, dt);
        let base = setup.context(self.local.step + 1, self.local.time, dt);
        let n_stages = setup.stages.len();
        let mut from = 0;
        while from < n_stages {
            // the stages up to the next one that runs on each rank's own rows alone
            let own = (from..n_stages)
                .find(|&k| self.writer[k] && setup.stages[k].over_own_rows())
                .unwrap_or(n_stages);
            if (from..own).any(|k| self.writer[k]) {
                self.apply_split(setup, ws, &base, from..own)?;
            }
            if own < n_stages {
                self.apply_own(setup, ws, &base, own)?;
            }
            from = own + 1;
        }
        let before = self.local.removed;
        self.local.step += 1;
        self.local.time = end;
        let checked = setup.check_state(&mut self.local);
        agree(comm, checked)?;
        let gone = [
            (self.local.removed.particles - before.particles) as f64,
            self.local.removed.mass - before.mass,
        ];
        let gone = comm.sums(&gone);
        self.local.removed.particles = before.particles + gone[0] as u64;
        self.local.removed.mass = before.mass + gone[1];
        self.migrate();
        let counts = comm.all_gather(to_bytes(&[self.local.table.len() as f64]));
        let counts: Vec<f64> = counts.iter().map(|b| from_bytes(b)[0]).collect();
        if super::imbalance(&counts) > REBALANCE {
            self.resplit();
            tracing::info!(
                step = self.local.step,
                rows = self.local.table.len(),
                "rows split over the ranks again (imbalance over {REBALANCE})"
            );
        }
        Ok(dt)
    }

    /// The stages `stages` (each made for ranks) on this rank's rows and ghosts; the
    /// columns a stage reads that an earlier one of them wrote are refreshed first.
    fn apply_split(
        &mut self,
        setup: &RunSetup,
        ws: &mut Workspace,
        base: &mpscast_pipeline::stage::StepContext,
        stages: std::ops::Range<usize>,
    ) -> Result<(), StepError> {
        let comm_arc = self.comm.clone();
        let comm = &*comm_arc;
        let (mut table, ghosts) = self.with_ghosts();
        let owned = self.local.table.len();
        let ranks = Ranks {
            comm,
            owned,
            ghosts: &ghosts,
        };
        let ctx = mpscast_pipeline::stage::StepContext {
            ranks: Some(ranks),
            ..*base
        };
        setup.forget_shared(ws);
        let mut dirty: BTreeSet<Field> = BTreeSet::new();
        let writer = &self.writer;
        let applied = setup.apply_stages(
            &mut table,
            &mut self.local.stage_states,
            ws,
            &ctx,
            |k| stages.contains(&k) && writer[k],
            |k, t| {
                let st = &setup.stages[k];
                let stale: Vec<Field> = st
                    .reads()
                    .iter()
                    .copied()
                    .filter(|f| dirty.contains(f) && COLUMN_FIELDS.contains(f))
                    .collect();
                if !stale.is_empty() {
                    ranks.refresh(t, &stale);
                }
                for f in &stale {
                    dirty.remove(f);
                }
                dirty.extend(st.writes().iter().copied());
            },
        );
        agree(comm, applied)?;
        table.truncate(owned);
        self.local.table = table;
        Ok(())
    }

    /// Stage `k` (`Stage::over_own_rows`) on each rank's own rows, without ghosts;
    /// the rows it moved out of their box then go to their new rank.
    fn apply_own(
        &mut self,
        setup: &RunSetup,
        ws: &mut Workspace,
        base: &mpscast_pipeline::stage::StepContext,
        k: usize,
    ) -> Result<(), StepError> {
        if setup.stages[k].idle_on(base.step) {
            return Ok(());
        }
        let comm_arc = self.comm.clone();
        let comm = &*comm_arc;
        let n = comm.size();
        let none = Ghosts {
            send: vec![vec![]; n],
            recv: vec![0..0; n],
        };
        let ranks = Ranks {
            comm,
            owned: self.local.table.len(),
            ghosts: &none,
        };
        let ctx = mpscast_pipeline::stage::StepContext {
            ranks: Some(ranks),
            ..*base
        };
        setup.forget_shared(ws);
        let applied = setup.apply_stages(
            &mut self.local.table,
            &mut self.local.stage_states,
            ws,
            &ctx,
            |j| j == k,
            |_, _| {},
        );
        agree(comm, applied)?;
        // a returning id may come back below the rank's others
        if self.local.table.id.windows(2).any(|w| w[0] > w[1]) {
            let next_id = self.local.table.next_id;
            self.local.table = self.local.table.sorted_by_id();
            self.local.table.next_id = next_id;
        }
        self.migrate();
        Ok(())
    }

    /// Hands each row that left this rank's box to the rank whose box holds it.
    fn migrate(&mut self) {
        let me = self.comm.rank();
        let t = &self.local.table;
        let (dim, next_id) = (t.dim, t.next_id);
        let by_box = self.by_box(t);
        let mut keep = vec![false; t.len()];
        for &i in &by_box[me] {
            keep[i] = true;
        }
        let to = by_box
            .iter()
            .enumerate()
            .map(|(b, rows)| {
                if b == me || rows.is_empty() {
                    vec![]
                } else {
                    encode(&t.select(rows))
                }
            })
            .collect();
        let mut got = self.comm.exchange(to);
        self.local.table.retain(&keep);
        if got.iter().any(|b| !b.is_empty()) {
            got[me] = encode(&self.local.table);
            self.local.table = merged(dim, next_id, &got);
        }
    }

    /// The rows of `t` in each rank's box, ascending.
    fn by_box(&self, t: &ParticleTable) -> Vec<Vec<usize>> {
        let d = t.dim;
        let mut rows = vec![vec![]; self.comm.size()];
        for i in 0..t.len() {
            rows[self.owner(&t.position[i * d..(i + 1) * d])].push(i);
        }
        rows
    }

    /// Every rank's rows, in id order, on the first rank (None on the others).
    pub fn gather(&self) -> Option<ParticleTable> {
        let (me, n) = (self.comm.rank(), self.comm.size());
        let mut to = vec![vec![]; n];
        if me != 0 {
            to[0] = encode(&self.local.table);
        }
        let mut got = self.comm.exchange(to);
        if me != 0 {
            return None;
        }
        got[0] = encode(&self.local.table);
        Some(merged(self.local.table.dim, self.local.table.next_id, &got))
    }

    /// Every rank writes its rows as its piece of the checkpoint whose manifest the
    /// first rank names (`manifest`; None on the others). The first rank gets the
    /// pieces, in rank order, or the first rank's failure to write.
    fn write_piece(&self, manifest: Option<&Path>) -> Option<Result<Vec<Piece>, String>> {
        use std::os::unix::ffi::{OsStrExt, OsStringExt};
        let named = manifest.map_or(vec![], |p| p.as_os_str().as_bytes().to_vec());
        let all = self.comm.all_gather(named);
        let path = PathBuf::from(std::ffi::OsString::from_vec(all[0].clone()));
        let me = self.comm.rank();
        let wrote =
            checkpoint::write_piece(&path, me, &self.local.table).map_err(|e| e.to_string());
        let got = self.comm.all_gather(encode(&wrote));
        (me == 0).then(|| {
            got.iter()
                .map(|b| decode::<Result<Piece, String>>(b))
                .collect()
        })
    }

    fn command(&self, c: u8) -> u8 {
        self.comm.all_gather(vec![c])[0][0]
    }

    /// The steps of a rank other than the first, as the first rank's runner asks
    /// for them, until it stops.
    pub fn serve(mut self, setup: &RunSetup) {
        let mut ws = setup.workspace();
        loop {
            match self.command(STOP) {
                STEP => {
                    if let Err(e) = self.step_local(setup, &mut ws) {
                        tracing::debug!(rank = self.comm.rank(), "step failed: {e}");
                    }
                }
                GATHER => {
                    self.gather();
                }
                CHECKPOINT => {
                    self.write_piece(None);
                }
                _ => break,
            }
        }
    }

    /// The first rank's side, for its runner.
    pub fn lead(self) -> Box<dyn Engine> {
        assert_eq!(self.comm.rank(), 0, "the first rank leads");
        Box::new(Leader(self))
    }
}

/// The rows of tables other ranks encoded (`parts`, empty ones skipped), in id order,
/// with `next_id`: a rank's rows as one process would hold them.
fn merged(dim: usize, next_id: u32, parts: &[Vec<u8>]) -> ParticleTable {
    let parts = parts.iter().filter(|b| !b.is_empty()).map(|b| decode(b));
    ParticleTable::merged(dim, next_id, parts)
}

/// The bisection of a whole table over the ranks, and this rank's rows of it.
fn share(comm: &dyn Comm, t: &ParticleTable) -> (Partition, Vec<usize>) {
    let part = Partition::new(&t.position, t.dim, comm.size(), Method::Bisection, None);
    let me = comm.rank();
    let mine = (0..t.len())
        .filter(|&i| part.rank[i] as usize == me)
        .collect();
    (part, mine)
}

/// The first rank: asks the others for each step, takes its own share, and gathers
/// the state when its runner reads it (each step when the chain has probes: they
/// read the whole table, here).
struct Leader(SplitRun);

impl Leader {
    fn gather_into(&mut self, state: &mut RunState) {
        self.0.command(GATHER);
        state.table = self.0.gather().expect("the first rank gathers");
    }
}

impl Engine for Leader {
    fn step(
        &mut self,
        setup: &RunSetup,
        state: &mut RunState,
        ws: &mut Workspace,
    ) -> Result<f64, StepError> {
        self.0.command(STEP);
        let start = self.0.local.time;
        let dt = self.0.step_local(setup, ws)?;
        let run = &self.0;
        state.step = run.local.step;
        state.time = run.local.time;
        state.removed = run.local.removed;
        state.stage_states = setup.clone_states(&run.local.stage_states);
        if !run.has_probes() {
            return Ok(dt);
        }
        self.gather_into(state);
        // the probes read the whole table
        let run = &mut self.0;
        setup.forget_shared(ws);
        let ctx = setup.context(run.local.step, start, dt);
        let writer = &run.writer;
        setup.apply_stages(
            &mut state.table,
            &mut state.stage_states,
            ws,
            &ctx,
            |k| !writer[k],
            |_, _| {},
        )?;
        for (k, st) in setup.stages.iter().enumerate() {
            if !writer[k] {
                run.local.stage_states[k] = st.clone_state(&state.stage_states[k]);
            }
        }
        Ok(dt)
    }

    fn gather(&mut self, state: &mut RunState) {
        if self.0.has_probes() {
            // gathered with each step, for its probes
            return;
        }
        self.gather_into(state);
    }

    fn checkpoint(
        &mut self,
        dir: &Path,
        mut snap: Snapshot,
        keep: usize,
    ) -> Result<PathBuf, CheckpointError> {
        self.0.command(CHECKPOINT);
        let path = checkpoint::path_of(dir, snap.step);
        let pieces = self
            .0
            .write_piece(Some(&path))
            .expect("the first rank collects the pieces")
            .map_err(|message| CheckpointError::Write {
                path: path.clone(),
                cause: std::io::Error::other(message),
            })?;
        // every rank keeps the run's id counter level (ids are given on the first)
        snap.table = ParticleTable::new(self.0.local.table.dim);
        snap.table.next_id = self.0.local.table.next_id;
        let manifest = Manifest {
            snapshot: snap,
            split: encode(&SavedSplit {
                regions: self.0.regions.clone(),
                width: self.0.width,
            }),
            pieces,
        };
        checkpoint::write_manifest(dir, &manifest, keep)
    }

    fn finish(&mut self) {
        self.0.command(STOP);
    }
}

/// A step's outcome on every rank: the first failing rank's error, or Ok.
fn agree<T>(comm: &dyn Comm, r: Result<T, StepError>) -> Result<T, StepError> {
    let mine = match &r {
        Ok(_) => vec![],
        Err(e) => encode(&Failure::of(e)),
    };
    let all = comm.all_gather(mine);
    match (r, all.iter().find(|b| !b.is_empty())) {
        (Err(e), _) => Err(e),
        (Ok(_), Some(b)) => Err(decode::<Failure>(b).error()),
        (Ok(v), None) => Ok(v),
    }
}

/// A [`StepError`] as it travels between ranks.
#[derive(serde::Serialize, serde::Deserialize)]
struct Failure {
    stage: Option<String>,
    step: u64,
    time: f64,
    message: String,
    particles: Vec<u32>,
}

impl Failure {
    fn of(e: &StepError) -> Failure {
        match e {
            StepError::Stage {
                step,
                time,
                stage,
                message,
                particles,
            } => Failure {
                stage: Some(stage.clone()),
                step: *step,
                time: *time,
                message: message.clone(),
                particles: particles.clone(),
            },
            StepError::Unstable {
                step,
                time,
                message,
                particles,
            } => Failure {
                stage: None,
                step: *step,
                time: *time,
                message: message.clone(),
                particles: particles.clone(),
            },
        }
    }

    fn error(self) -> StepError {
        match self.stage {
            Some(stage) => StepError::Stage {
                step: self.step,
                time: self.time,
                stage,
                message: self.message,
                particles: self.particles,
            },
            None => StepError::Unstable {
                step: self.step,
                time: self.time,
                message: self.message,
                particles: self.particles,
            },
        }
    }
}

/// Values as they travel between ranks: bincode, which keeps every f64's bits.
fn encode<T: serde::Serialize>(v: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(v, bincode::config::standard()).expect("encodes")
}

fn decode<T: serde::de::DeserializeOwned>(b: &[u8]) -> T {
    bincode::serde::decode_from_slice(b, bincode::config::standard())
        .expect("what another rank encoded decodes")
        .0
}

/// The rank whose box of `regions` holds `x`.
fn owner(regions: &[Region], x: &[f64]) -> usize {
    regions.iter().position(|r| r.contains(x)).unwrap_or(0)
}

/// The split a checkpoint of a run over ranks keeps, so that a run resumed on as many
/// ranks takes the same steps: the ranks' boxes and the ghosts' width, m.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SavedSplit {
    pub regions: Vec<Region>,
    pub width: f64,
}

impl SavedSplit {
    fn decode(bytes: &[u8]) -> Option<SavedSplit> {
        bincode::serde::decode_from_slice(bytes, bincode::config::standard())
            .ok()
            .map(|(s, _)| s)
    }
}

/// The split the run of checkpoint `path` was written with over ranks, if its
/// manifest has one that reads.
pub fn saved_split(path: &Path) -> Option<SavedSplit> {
    let m = checkpoint::read_manifest(path).ok()??;
    SavedSplit::decode(&m.split)
}

#[cfg(test)]
mod tests {
    use mpscast_pipeline::stage::factory;
    use mpscast_pipeline::{Field, ParticleTable, RunSetup, Stage, StageError, StepContext};

    /// A stage that writes the table and is not made for ranks.
    struct Warm;

    impl Stage for Warm {
        type State = ();
        type Scratch = ();
        fn name(&self) -> &'static str {
            "warm"
        }
        fn reads(&self) -> &'static [Field] {
            &[Field::Temperature]
        }
        fn writes(&self) -> &'static [Field] {
            &[Field::Temperature]
        }
        fn apply(
            &self,
            t: &mut ParticleTable,
            _: &mut (),
            _: &mut (),
            _: &StepContext,
        ) -> Result<(), StageError> {
            t.temperature.iter_mut().for_each(|x| *x += 1.0);
            Ok(())
        }
    }

    #[derive(serde::Deserialize)]
    struct NoParams {}

    #[test]
    fn a_stage_that_writes_and_is_not_made_for_ranks_is_refused() {
        let mut r = crate::registry();
        r.register("warm", factory(|_: NoParams, _| Ok(Warm)));
        let text = r#"
name: warm
dimension: 2
r0: 0.001
materials:
  tin: {density: 7157, conductivity: 30, specific_heat: 250, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
regions:
  - {material: tin, kind: liquid, temperature: 700, shape: {box: {min: [0, 0], max: [0.01, 0.01]}}}
domain: {min: [-0.01, -0.01], max: [0.02, 0.02]}
time: {end: 0.01, dt_max: 0.001}
stages:
  - thermal_step: {}
  - warm: {}
output: {every: 0.01}
"#;
        let case = mpscast_pipeline::config::load_str(text, "warm.yaml", &[]).unwrap();
        let (setup, _) = RunSetup::prepare(case, &r).unwrap();
        let e = super::check(&setup).unwrap_err().to_string();
        assert!(
            e.contains("stage `warm` (stages[1]) writes the table but is not made for ranks"),
            "{e}"
        );
    }
}
