//! mpscast's pipeline: the particle table, the YAML case, the stage interface and
//! chain, the clock, checkpoints and the NetCDF result (design §1, §7, §8).
//!
//! State is plain data ([`table::ParticleTable`], [`chain::RunState`]); stages are
//! functions over it ([`stage::Stage`]); [`driver::Runner`] is the only part that
//! writes files, through [`sink`] and [`checkpoint`].

#[cfg(debug_assertions)]
mod audit;
pub mod budget;
pub mod chain;
pub mod checkpoint;
pub mod comm;
pub mod config;
pub mod driver;
pub mod fnv;
pub mod layout;
pub mod lock;
pub mod material;
pub mod probes;
pub mod scene;
pub mod series;
pub mod shared;
pub mod sink;
pub mod stage;
pub mod table;

pub use chain::{RunSetup, RunState, StepError, Workspace};
pub use driver::{Progress, RunError, Runner, Status, Summary};
pub use stage::{
    BuildContext, DynStage, Field, Probe, Stage, StageError, StageRegistry, StepContext,
};
pub use table::{Kind, Particle, ParticleTable};
