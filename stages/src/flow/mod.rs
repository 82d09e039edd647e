//! `flow_step`: one semi-implicit MPS step of the liquid metal (design §3, eqs. 9–12),
//! one file a phase:
//!
//! - [`params`]: the stage's parameters and their defaults; [`pour_defaults`] those
//!   of a chain that pours;
//! - [`predictor`]: explicit viscosity and gravity, u*, r* (eq. 9);
//! - [`surface`]: neighbours, walls, number density n*, free surface;
//! - [`ppe`]: the pressure Poisson equation's rows and source (eq. 10);
//! - [`pockets`]: liquid sealed from every free surface, held at p = 0 at its top;
//! - [`corrector`]: the minimum-pressure gradient corrector (eq. 11);
//! - [`shifting`]: particle shifting of the liquid (optional);
//! - [`collision`]: the collision guard;
//! - [`step`]: the stage, running the phases in order; [`state`] its state and scratch.

pub mod collision;
pub mod corrector;
pub mod params;
pub mod pockets;
pub mod pour_defaults;
pub mod ppe;
pub mod predictor;
pub mod shifting;
pub mod state;
pub mod step;
pub mod surface;

pub use params::{FlowParams, PpeSource, ShiftingParams, SurfaceTest};
pub use state::{FlowScratch, FlowState};
pub use step::FlowStep;
