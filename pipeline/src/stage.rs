//! The stage interface (design §1): a stage is a function of the particle table, its
//! own checkpointed state, its scratch and a step context. It declares the fields it
//! reads and writes so that the chain can be checked before it runs (and, in debug
//! builds, checked as it runs: `pipeline/src/audit.rs`). It holds no hidden state: everything
//! it carries from one step to the next that the results depend on is its `State`,
//! which the checkpoint stores; its `Scratch` (caches, solver workspaces, timings) is
//! machinery the chain owns and never checkpoints, and the results do not depend on it.
//!
//! A [`Probe`] is the read-only kind of stage: it sees `&ParticleTable` and writes
//! nothing; [`ProbeStage`] puts one in the chain.

use std::any::Any;
use std::collections::BTreeMap;
use std::fmt;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::config::{BoxSpec, KernelConfig};
use crate::material::Materials;
use crate::shared::Shared;
use crate::table::ParticleTable;

/// Columns of the particle table, for read/write declarations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    Kind,
    Material,
    Position,
    Velocity,
    Pressure,
    Mass,
    Enthalpy,
    Temperature,
    SolidFraction,
    Density,
    R0,
    /// freeze_time, freeze_gradient, freeze_cooling_rate.
    FreezeRecord,
    /// dh/dt of the last thermal step.
    EnthalpyRate,
    /// Air on lattice sites clear of metal and mold, as the scene places it and
    /// `air_coupling` restores it. A stage that moves metal through the air spoils it
    /// (the air it passed over sits on top of metal until the air is moved), and a
    /// stage that couples particles by distance (conduction's weight grows without
    /// bound as two particles meet) must not read it spoiled.
    AirSites,
}

impl Field {
    pub fn name(self) -> &'static str {
        match self {
            Field::Kind => "kind",
            Field::Material => "material",
            Field::Position => "position",
            Field::Velocity => "velocity",
            Field::Pressure => "pressure",
            Field::Mass => "mass",
            Field::Enthalpy => "enthalpy",
            Field::Temperature => "temperature",
            Field::SolidFraction => "solid_fraction",
            Field::Density => "density",
            Field::R0 => "r0",
            Field::FreezeRecord => "freeze_record",
            Field::EnthalpyRate => "enthalpy_rate",
            Field::AirSites => "air_sites",
        }
    }
}

/// Every field that is a column of the table (`id` is the rows' identity, not a
/// field; `air_sites` is a property of positions and kinds).
pub const COLUMN_FIELDS: &[Field] = &[
    Field::Kind,
    Field::Material,
    Field::Position,
    Field::Velocity,
    Field::Pressure,
    Field::Mass,
    Field::Enthalpy,
    Field::Temperature,
    Field::SolidFraction,
    Field::Density,
    Field::R0,
    Field::FreezeRecord,
    Field::EnthalpyRate,
];

/// What a stage that creates and moves air writes: every field the scene sets, and
/// the air put back on sites clear of the metal ([`Field::AirSites`], last).
pub const AIR_FIELDS: &[Field] = &[
    Field::Kind,
    Field::Material,
    Field::Position,
    Field::Velocity,
    Field::Mass,
    Field::Enthalpy,
    Field::Temperature,
    Field::SolidFraction,
    Field::Density,
    Field::R0,
    Field::AirSites,
];

/// Fields the scene builder sets for every particle (its air sits on clear sites
/// too, which the chain check takes as given).
pub const SCENE_FIELDS: &[Field] = AIR_FIELDS.split_at(AIR_FIELDS.len() - 1).0;

impl Field {
    /// Bytes of the field per particle in a `dim`-dimensional table, as the table
    /// holds it (0 for [`Field::AirSites`], a property of positions and kinds).
    pub fn bytes(self, dim: usize) -> usize {
        match self {
            Field::Kind | Field::Material => 1,
            Field::Position | Field::Velocity => 8 * dim,
            Field::FreezeRecord => 24,
            Field::AirSites => 0,
            _ => 8,
        }
    }
}

/// How often a stage makes a [`HaloExchange`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Times {
    /// n times on each step the stage works on (`every_steps`).
    EachStep(u32),
    /// This many times in the run so far (a solver's iterations, counted in the
    /// stage's state).
    Total(f64),
}

/// One refresh of the halo a stage needs on a rank: values of the rows within its
/// reach that other ranks own, and the global sums (all-reduce) that go with it.
#[derive(Clone, Debug, PartialEq)]
pub struct HaloExchange {
    pub what: &'static str,
    /// Columns of the table sent per halo particle.
    pub fields: Vec<Field>,
    /// f64 values per halo particle that are not columns (predicted positions, a
    /// solver's search direction).
    pub values: usize,
    /// Global sums over all ranks that the phase needs, each time it runs.
    pub reductions: u32,
    pub times: Times,
    /// Sent at the stage's start, of its reads: only the columns that changed since
    /// the halo last had them need to go (an inner phase's values always go).
    pub at_start: bool,
}

impl HaloExchange {
    pub fn of_fields(what: &'static str, fields: &[Field], times: Times) -> Self {
        HaloExchange {
            what,
            fields: fields.to_vec(),
            values: 0,
            reductions: 0,
            times,
            at_start: false,
        }
    }

    /// The refresh of `reads` at a stage's start, on each step it works.
    pub fn at_start(what: &'static str, reads: &[Field]) -> Self {
        HaloExchange {
            at_start: true,
            ..Self::of_fields(what, reads, Times::EachStep(1))
        }
    }

    pub fn of_values(what: &'static str, values: usize, reductions: u32, times: Times) -> Self {
        HaloExchange {
            what,
            fields: vec![],
            values,
            reductions,
            times,
            at_start: false,
        }
    }
}

/// What a stage sees of the run besides the table.
#[derive(Clone, Copy, Debug)]
pub struct StepContext<'a> {
    /// Index of the step being taken (the first step is 1).
    pub step: u64,
    /// Simulated time at the start of the step, s.
    pub time: f64,
    /// Length of the step, s.
    pub dt: f64,
    pub dim: usize,
    /// Lattice spacing at creation, m.
    pub r0: f64,
    /// `time.courant`: Δt ≤ C r0 / |u| (design eq. 12), for a stage that knows of a
    /// speed the table does not show yet (metal about to be poured).
    pub courant: f64,
    pub gravity: &'a [f64],
    pub kernel: &'a KernelConfig,
    pub materials: &'a Materials,
    pub domain: &'a BoxSpec,
    /// What the stages of this step share (the neighbour grid), when the chain runs
    /// the stage; None outside a chain step (a stage then derives it itself).
    pub shared: Option<&'a Shared>,
    /// The rank this step runs on, when the run is split over ranks (None: one
    /// process holds every row).
    pub ranks: Option<crate::comm::Ranks<'a>>,
}

impl StepContext<'_> {
    /// The rows of a table of `n` rows that this rank owns: `0..owned`.
    pub fn owned(&self, n: usize) -> usize {
        self.ranks.map_or(n, |r| r.owned)
    }

    /// Σ of `x` over the ranks (x itself on one).
    pub fn sum(&self, x: f64) -> f64 {
        self.ranks.map_or(x, |r| r.sum(x))
    }

    /// Each entry's Σ over the ranks.
    pub fn sums(&self, x: &mut [f64]) {
        if let Some(r) = self.ranks {
            x.copy_from_slice(&r.sums(x));
        }
    }

    pub fn max(&self, x: f64) -> f64 {
        self.ranks.map_or(x, |r| r.max(x))
    }

    /// Sends the owners' values of `fields` to the ghosts (nothing on one rank).
    pub fn refresh(&self, t: &mut ParticleTable, fields: &[Field]) {
        if let Some(r) = self.ranks {
            r.refresh(t, fields);
        }
    }
}

/// A stage's failure. `particles` names the ids involved, when there are any.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct StageError {
    pub message: String,
    pub particles: Vec<u32>,
}

impl StageError {
    pub fn new(message: impl Into<String>) -> Self {
        StageError {
            message: message.into(),
            particles: vec![],
        }
    }
    pub fn with_particles(mut self, ids: Vec<u32>) -> Self {
        self.particles = ids;
        self
    }
}

/// Figures a stage reports for `summary.json` and the log.
pub type Figures = BTreeMap<String, serde_json::Value>;

/// A physics (or other) stage with a typed state.
pub trait Stage: Send + Sync + 'static {
    /// What the stage carries between steps; part of every checkpoint.
    type State: Serialize + DeserializeOwned + Default + Clone + fmt::Debug + Send + Sync + 'static;
    /// Work buffers, caches and timing counters kept between steps, never
    /// checkpointed: a run started from `Scratch::default()` at any step gives the
    /// same bits. A cache in it carries a key of everything it depends on.
    type Scratch: Default + Send + 'static;

    /// The name used in YAML.
    fn name(&self) -> &'static str;
    fn reads(&self) -> &'static [Field];
    fn writes(&self) -> &'static [Field];
    /// Fields the stage leaves inconsistent until a later stage writes them again
    /// (moving metal spoils [`Field::AirSites`]); the chain check refuses a stage
    /// that reads a field spoiled and not yet restored.
    fn spoils(&self) -> &'static [Field] {
        &[]
    }

    /// N: the stage works on the steps whose index is a multiple of N only (1: every
    /// step). The chain check refuses a stage that reads a field restored by a stage
    /// that works on fewer of the steps than it does.
    fn every_steps(&self) -> u64 {
        1
    }

    /// Whether the stage leaves the table and its state as they are on step `step`
    /// (a stage whose `apply` returns at once off its `every_steps`; one that
    /// carries time over such steps does not). A run over ranks skips such a stage,
    /// and the exchanges it would make, on such a step.
    fn idle_on(&self, _step: u64) -> bool {
        false
    }

    /// How far the stage reads other particles' fields: a particle's update reads a
    /// row j within `reach` × max(r0_i, r0_j) of it (0: each particle's update reads
    /// its own row only). A domain decomposition copies every row within the chain's
    /// largest reach of a rank's own rows (its halo) before such a stage runs.
    fn reach(&self, _kernel: &KernelConfig) -> f64 {
        0.0
    }

    /// The halo exchanges the stage makes when the particles are spread over ranks,
    /// with how many it has made in the run to `state` (default: one of the fields it
    /// reads on each step it works, if it reaches other particles at all). A stage
    /// whose work has inner phases (a solver's iterations, sub-steps) lists them.
    fn halo_exchanges(
        &self,
        _state: &Self::State,
        kernel: &KernelConfig,
        _dim: usize,
    ) -> Vec<HaloExchange> {
        if self.reach(kernel) > 0.0 {
            vec![HaloExchange::at_start("entry", self.reads())]
        } else {
            vec![]
        }
    }

    /// The state at the start of a run (default: `State::default()`).
    fn initial_state(&self, _table: &ParticleTable, _ctx: &StepContext) -> Self::State {
        Self::State::default()
    }

    /// The largest Δt this stage allows for the next step, if it limits Δt.
    fn max_dt(
        &self,
        _table: &ParticleTable,
        _state: &Self::State,
        _ctx: &StepContext,
    ) -> Option<f64> {
        None
    }

    /// How many particles the stage may add over the whole run (NetCDF capacity).
    fn capacity(&self) -> usize {
        0
    }

    /// Points where the stage puts particles, each with the key of the parameter
    /// that places it (an inlet's `centre`): the chain check refuses one outside
    /// the domain before anything runs.
    fn places(&self) -> Vec<(&'static str, Vec<f64>)> {
        vec![]
    }

    /// Whether a chain may hold this stage more than once (two inlets); a stage
    /// that models the whole run (the flow, the heat) may appear once.
    fn repeatable(&self) -> bool {
        false
    }

    /// Whether the stage runs on a table split over ranks (`ctx.ranks`): it keeps
    /// its owned rows' results only, reduces what decides the step for all rows
    /// over the ranks and refreshes its ghosts between its phases (`comm`). A chain
    /// with a stage that writes and is not is refused over ranks; a stage that
    /// writes nothing (a probe) reads the table gathered on the first rank.
    fn over_ranks(&self) -> bool {
        false
    }

    /// Whether the stage, made for ranks, runs on each rank's own rows alone, with
    /// no ghosts (`ctx.ranks` has none): it may then add rows (on the first rank,
    /// which gives the ids, the other ranks' id counters kept level) and remove its
    /// own, and it exchanges what it reads of the other ranks' rows itself. The rows
    /// it moves out of their rank's box go to their new rank after it.
    fn over_own_rows(&self) -> bool {
        false
    }

    /// True while the stage still has work ahead that a run must wait for (an
    /// inflow that has not emitted all its layers); `time.until_solid` waits for it.
    fn pending(&self, _state: &Self::State) -> bool {
        false
    }

    /// Advances the table by one step.
    fn apply(
        &self,
        table: &mut ParticleTable,
        state: &mut Self::State,
        scratch: &mut Self::Scratch,
        ctx: &StepContext,
    ) -> Result<(), StageError>;

    /// Figures for the summary (the scratch holds the wall-clock timings).
    fn figures(&self, _state: &Self::State, _scratch: &Self::Scratch) -> Figures {
        Figures::new()
    }

    /// Whole-run quantities the stage adds to the time series (series.rs), at every
    /// frame: the same names, in the same order, at every call.
    fn series(&self, _state: &Self::State) -> Vec<crate::series::SeriesValue> {
        vec![]
    }

    /// This build's encoding of a state that a checkpoint of format `from` holds as
    /// `bytes` (checkpoint.rs, format policy). Format 1 recorded no layouts; a stage
    /// whose state's layout is the same as then keeps its bytes (the default), one
    /// that changed converts them. Any other format: no migration.
    fn migrate_state(&self, from: u32, bytes: &[u8]) -> Result<Vec<u8>, String> {
        if from == 1 {
            Ok(bytes.to_vec())
        } else {
            Err(format!(
                "no migration of its state from checkpoint format {from}"
            ))
        }
    }

    /// This build's encoding of a state written by another build of the same format
    /// with the state layout `layout` ([`crate::layout`]): a stage whose state gained
    /// or lost a field since a release converts the old layout's bytes here. Default:
    /// no migration.
    fn migrate_layout(&self, _layout: u64, _bytes: &[u8]) -> Option<Result<Vec<u8>, String>> {
        None
    }
}

/// A read-only stage: it observes the table after the stages before it and keeps
/// what it finds in its state (a validation probe comparing with an analytical
/// solution). It cannot change the table.
pub trait Probe: Send + Sync + 'static {
    /// What the probe has recorded; part of every checkpoint.
    type State: Serialize + DeserializeOwned + Default + Clone + fmt::Debug + Send + Sync + 'static;

    /// The name used in YAML.
    fn name(&self) -> &'static str;
    fn reads(&self) -> &'static [Field];

    /// The state at the start of a run (default: `State::default()`).
    fn initial_state(&self, _table: &ParticleTable, _ctx: &StepContext) -> Self::State {
        Self::State::default()
    }

    /// Looks at the table at the end of the step `ctx` describes.
    fn observe(
        &self,
        table: &ParticleTable,
        state: &mut Self::State,
        ctx: &StepContext,
    ) -> Result<(), StageError>;

    /// Figures for the summary.
    fn figures(&self, _state: &Self::State) -> Figures {
        Figures::new()
    }
}

/// A [`Probe`] as a stage of the chain: it reads what the probe reads and writes
/// nothing.
pub struct ProbeStage<P>(pub P);

impl<P: Probe> Stage for ProbeStage<P> {
    type State = P::State;
    type Scratch = ();

    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn reads(&self) -> &'static [Field] {
        self.0.reads()
    }
    fn writes(&self) -> &'static [Field] {
        &[]
    }
    fn repeatable(&self) -> bool {
        true
    }
    fn initial_state(&self, table: &ParticleTable, ctx: &StepContext) -> P::State {
        self.0.initial_state(table, ctx)
    }
    fn apply(
        &self,
        table: &mut ParticleTable,
        state: &mut P::State,
        _scratch: &mut (),
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        self.0.observe(table, state, ctx)
    }
    fn figures(&self, state: &P::State, _scratch: &()) -> Figures {
        self.0.figures(state)
    }
}

/// A stage's state, type-erased so that the chain can hold stages of any kind.
pub struct StageState(Box<dyn Any + Send + Sync>);

impl fmt::Debug for StageState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("StageState")
    }
}

/// A stage's scratch, type-erased; owned by the chain's [`crate::chain::Workspace`].
pub struct StageScratch(Box<dyn Any + Send>);

impl fmt::Debug for StageScratch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("StageScratch")
    }
}

/// Object-safe face of [`Stage`]; implemented for every `Stage`.
pub trait DynStage: Send + Sync {
    fn name(&self) -> &'static str;
    fn reads(&self) -> &'static [Field];
    fn writes(&self) -> &'static [Field];
    fn spoils(&self) -> &'static [Field];
    fn every_steps(&self) -> u64;
    fn idle_on(&self, step: u64) -> bool;
    fn reach(&self, kernel: &KernelConfig) -> f64;
    fn halo_exchanges(
        &self,
        state: &StageState,
        kernel: &KernelConfig,
        dim: usize,
    ) -> Vec<HaloExchange>;
    fn capacity(&self) -> usize;
    fn places(&self) -> Vec<(&'static str, Vec<f64>)>;
    fn repeatable(&self) -> bool;
    fn over_ranks(&self) -> bool;
    fn over_own_rows(&self) -> bool;
    fn initial_state(&self, table: &ParticleTable, ctx: &StepContext) -> StageState;
    fn max_dt(&self, table: &ParticleTable, state: &StageState, ctx: &StepContext) -> Option<f64>;
    fn new_scratch(&self) -> StageScratch;
    fn apply(
        &self,
        table: &mut ParticleTable,
        state: &mut StageState,
        scratch: &mut StageScratch,
        ctx: &StepContext,
    ) -> Result<(), StageError>;
    fn figures(&self, state: &StageState, scratch: &StageScratch) -> Figures;
    fn series(&self, state: &StageState) -> Vec<crate::series::SeriesValue>;
    fn pending(&self, state: &StageState) -> bool;
    fn clone_state(&self, state: &StageState) -> StageState;
    fn encode_state(&self, state: &StageState) -> Vec<u8>;
    /// Decodes a state, refusing bytes left over.
    fn decode_state(&self, bytes: &[u8]) -> Result<StageState, String>;
    /// The layout fingerprint of the stage's state ([`crate::layout`]).
    fn layout(&self) -> u64;
    fn migrate_state(&self, from: u32, bytes: &[u8]) -> Result<Vec<u8>, String>;
    fn migrate_layout(&self, layout: u64, bytes: &[u8]) -> Option<Result<Vec<u8>, String>>;
}

fn typed<S: Stage>(s: &StageState) -> &S::State {
    s.0.downcast_ref().expect("stage state of another stage")
}

impl<S: Stage> DynStage for S {
    fn name(&self) -> &'static str {
        Stage::name(self)
    }
    fn reads(&self) -> &'static [Field] {
        Stage::reads(self)
    }
    fn writes(&self) -> &'static [Field] {
        Stage::writes(self)
    }
    fn spoils(&self) -> &'static [Field] {
        Stage::spoils(self)
    }
    fn every_steps(&self) -> u64 {
        Stage::every_steps(self)
    }
    fn idle_on(&self, step: u64) -> bool {
        Stage::idle_on(self, step)
    }
    fn reach(&self, kernel: &KernelConfig) -> f64 {
        Stage::reach(self, kernel)
    }
    fn halo_exchanges(
        &self,
        state: &StageState,
        kernel: &KernelConfig,
        dim: usize,
    ) -> Vec<HaloExchange> {
        Stage::halo_exchanges(self, typed::<S>(state), kernel, dim)
    }
    fn capacity(&self) -> usize {
        Stage::capacity(self)
    }
    fn places(&self) -> Vec<(&'static str, Vec<f64>)> {
        Stage::places(self)
    }
    fn repeatable(&self) -> bool {
        Stage::repeatable(self)
    }
    fn over_own_rows(&self) -> bool {
        Stage::over_own_rows(self)
    }
    fn over_ranks(&self) -> bool {
        Stage::over_ranks(self)
    }
    fn initial_state(&self, table: &ParticleTable, ctx: &StepContext) -> StageState {
        StageState(Box::new(Stage::initial_state(self, table, ctx)))
    }
    fn max_dt(&self, table: &ParticleTable, state: &StageState, ctx: &StepContext) -> Option<f64> {
        Stage::max_dt(self, table, typed::<S>(state), ctx)
    }
    fn new_scratch(&self) -> StageScratch {
        StageScratch(Box::new(S::Scratch::default()))
    }
    fn apply(
        &self,
        table: &mut ParticleTable,
        state: &mut StageState,
        scratch: &mut StageScratch,
        ctx: &StepContext,
    ) -> Result<(), StageError> {
        let st = state
            .0
            .downcast_mut()
            .expect("stage state of another stage");
        let sc = scratch
            .0
            .downcast_mut()
            .expect("stage scratch of another stage");
        Stage::apply(self, table, st, sc, ctx)
    }
    fn figures(&self, state: &StageState, scratch: &StageScratch) -> Figures {
        let sc = scratch
            .0
            .downcast_ref()
            .expect("stage scratch of another stage");
        Stage::figures(self, typed::<S>(state), sc)
    }
    fn series(&self, state: &StageState) -> Vec<crate::series::SeriesValue> {
        Stage::series(self, typed::<S>(state))
    }
    fn pending(&self, state: &StageState) -> bool {
        Stage::pending(self, typed::<S>(state))
    }
    fn clone_state(&self, state: &StageState) -> StageState {
        StageState(Box::new(typed::<S>(state).clone()))
    }
    fn encode_state(&self, state: &StageState) -> Vec<u8> {
        bincode::serde::encode_to_vec(typed::<S>(state), bincode::config::standard())
            .expect("stage state encodes")
    }
    fn decode_state(&self, bytes: &[u8]) -> Result<StageState, String> {
        let (v, used): (S::State, usize) =
            crate::checkpoint::decode_bounded(bytes).map_err(|e| e.to_string())?;
        if used != bytes.len() {
            return Err(format!(
                "{} of its {} bytes left over: the state's layout is not this build's",
                bytes.len() - used,
                bytes.len()
            ));
        }
        Ok(StageState(Box::new(v)))
    }
    fn layout(&self) -> u64 {
        crate::layout::fingerprint::<S::State>()
    }
    fn migrate_state(&self, from: u32, bytes: &[u8]) -> Result<Vec<u8>, String> {
        Stage::migrate_state(self, from, bytes)
    }
    fn migrate_layout(&self, layout: u64, bytes: &[u8]) -> Option<Result<Vec<u8>, String>> {
        Stage::migrate_layout(self, layout, bytes)
    }
}

/// What a stage factory is given besides its own parameters.
pub struct BuildContext<'a> {
    pub config: &'a crate::config::Config,
    pub materials: &'a Materials,
}

/// A parameter error inside a stage's map: (path below the stage's key, message).
pub type ParamError = (String, String);

/// The largest `every_steps` a stage takes: beyond it the temperatures lag the flow
/// by more steps than any casting's freezing can follow.
pub const MAX_EVERY_STEPS: u64 = 1000;

/// A stage's `every_steps` key ([`Stage::every_steps`]; absent: 1), checked to lie in
/// [1, [`MAX_EVERY_STEPS`]].
pub fn every_steps(key: Option<u64>) -> Result<u64, ParamError> {
    let n = key.unwrap_or(1);
    if (1..=MAX_EVERY_STEPS).contains(&n) {
        Ok(n)
    } else {
        Err((
            "every_steps".into(),
            format!("must lie in [1, {MAX_EVERY_STEPS}] (steps), not {n}"),
        ))
    }
}

type Factory = Box<
    dyn Fn(&serde_json::Value, &BuildContext) -> Result<Box<dyn DynStage>, ParamError>
        + Send
        + Sync,
>;

/// Stage names → factories. Library users register their own stages here.
#[derive(Default)]
pub struct StageRegistry {
    factories: BTreeMap<String, Factory>,
}

impl StageRegistry {
    pub fn new() -> Self {
        Self::default()
    }

    /// Registers a stage under `name`; `make` builds it from its YAML parameters.
    pub fn register<F>(&mut self, name: &str, make: F)
    where
        F: Fn(&serde_json::Value, &BuildContext) -> Result<Box<dyn DynStage>, ParamError>
            + Send
            + Sync
            + 'static,
    {
        self.factories.insert(name.to_string(), Box::new(make));
    }

    pub fn names(&self) -> Vec<&str> {
        self.factories.keys().map(String::as_str).collect()
    }

    pub fn build(
        &self,
        name: &str,
        params: &serde_json::Value,
        ctx: &BuildContext,
    ) -> Option<Result<Box<dyn DynStage>, ParamError>> {
        self.factories.get(name).map(|f| f(params, ctx))
    }
}

/// Deserialises a stage's parameter map (`null` or absent counts as empty), with the
/// path of a bad key for the error message.
pub fn params<P: DeserializeOwned>(value: &serde_json::Value) -> Result<P, ParamError> {
    let empty = serde_json::Value::Object(Default::default());
    let v = if value.is_null() { &empty } else { value };
    crate::config::deserialize_with_path(v)
}

/// A factory for a probe: builds `P` from parameters `Q` with `make` and puts it in
/// the chain as a [`ProbeStage`].
pub fn probe_factory<Q, P, F>(
    make: F,
) -> impl Fn(&serde_json::Value, &BuildContext) -> Result<Box<dyn DynStage>, ParamError>
       + Send
       + Sync
       + 'static
where
    Q: DeserializeOwned,
    P: Probe,
    F: Fn(Q, &BuildContext) -> Result<P, ParamError> + Send + Sync + 'static,
{
    factory(move |q: Q, ctx: &BuildContext| Ok(ProbeStage(make(q, ctx)?)))
}

/// A convenience for factories: builds `S` from parameters `P` with `make`.
pub fn factory<P, S, F>(
    make: F,
) -> impl Fn(&serde_json::Value, &BuildContext) -> Result<Box<dyn DynStage>, ParamError>
       + Send
       + Sync
       + 'static
where
    P: DeserializeOwned,
    S: Stage,
    F: Fn(P, &BuildContext) -> Result<S, ParamError> + Send + Sync + 'static,
{
    move |v, ctx| {
        let p: P = params(v)?;
        Ok(Box::new(make(p, ctx)?) as Box<dyn DynStage>)
    }
}
