//! mpscast's stages and the MPS operators they share.
//!
//! - [`coupling`]: `air_coupling`, air following the metal surface (DESIGN §6).
//! - [`fill`]: `fill_inflow`, pouring through an inlet patch (DESIGN §6).
//! - [`flow`]: `flow_step`, the semi-implicit MPS step (DESIGN §3).
//! - [`solver`]: PCG for the pressure Poisson equation.
//! - [`kernel`]: weight functions, n0 and λ (DESIGN §2).
//! - [`neighbour`]: cell-linked list and neighbour lists.
//! - [`operators`]: the mixed-size weight (eq. 14).
//! - [`motion`]: `ballistic_motion`, free fall without pressure (a test stage).
//! - [`thermal`]: `thermal_step` and `shrinkage_update` (DESIGN §4–5).
//! - [`probe`]: read-only validation probes writing errors to the summary.

pub mod coupling;
pub mod fill;
pub mod flow;
pub mod kernel;
pub mod motion;
pub mod neighbour;
pub mod operators;
pub mod probe;
pub mod solver;
pub mod thermal;

use mpscast_pipeline::stage::{factory, StageRegistry};

/// A registry with every stage of this crate.
pub fn registry() -> StageRegistry {
    let mut r = StageRegistry::new();
    register_all(&mut r);
    r
}

/// Registers every stage of this crate by its YAML name.
pub fn register_all(r: &mut StageRegistry) {
    use motion::ballistic::{BallisticMotion, BallisticParams};
    r.register(
        "ballistic_motion",
        factory(|_: BallisticParams, _| Ok(BallisticMotion)),
    );
    r.register("air_coupling", factory(coupling::air::AirCoupling::build));
    r.register("fill_inflow", factory(fill::inflow::FillInflow::build));
    r.register("flow_step", factory(flow::step::FlowStep::build));
    r.register(
        "thermal_step",
        factory(thermal::conduction::ThermalStep::build),
    );
    r.register(
        "shrinkage_update",
        factory(thermal::shrinkage::ShrinkageUpdate::build),
    );
    r.register("probe_erfc", factory(probe::erfc::ProbeErfc::build));
    r.register(
        "probe_hydrostatic",
        factory(probe::hydrostatic::ProbeHydrostatic::build),
    );
    r.register("probe_stefan", factory(probe::stefan::ProbeStefan::build));
    r.register(
        "probe_surge_front",
        factory(probe::surge::ProbeSurge::build),
    );
}
