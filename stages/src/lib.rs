//! mpscast's stages and the MPS operators they share. Section and equation numbers
//! ("design §3", "eq. 10") are those of `docs/design.md`.
//!
//! # Equation → function
//!
//! | equation | function |
//! |---|---|
//! | eq. (1), (2): weights | [`kernel::Weight`] |
//! | n0, λ | [`kernel::lattice_constants`] |
//! | eq. (14): mixed-size weight, pair volume S_ij | [`operators::MixedKernel::pair_volume`] |
//! | eq. (3): number density n*_i | [`flow::surface::number_density`] |
//! | gradient (minimum-pressure, corrected) | [`operators::gradient_weighted`] |
//! | eq. (9): predictor | [`flow::predictor::predict_velocity`] |
//! | eq. (10): the PPE's row and source | [`flow::ppe::Ppe::ppe_row`], [`flow::ppe::Ppe::ppe_source`] |
//! | eq. (11): corrector | [`flow::corrector::correct`] |
//! | eq. (8): pair conductance, heat flow | [`thermal::pair::pair_conductance`], [`thermal::pair::heat_flow`] |
//! | eq. (6), (7): enthalpy → T, f_s | `mpscast_pipeline::material::Material::state` |
//! | eq. (13): density and size from T, f_s | `mpscast_pipeline::material::Material::shrunk`, called by [`thermal::shrinkage`] |
//!
//! # Modules
//!
//! - [`coupling`]: `air_coupling`, air following the metal surface (design §6).
//! - [`decompose`]: the particles split over ranks, their halos and the traffic.
//! - [`fill`]: `fill_inflow`, pouring through an inlet patch (design §6).
//! - [`flow`]: `flow_step`, the semi-implicit MPS step (design §3), a file a phase.
//! - [`solver`]: PCG for the pressure Poisson equation (IC(0), Jacobi, multigrid).
//! - [`kernel`]: weight functions, n0 and λ (design §2).
//! - [`neighbour`]: cell-linked list and neighbour lists.
//! - [`operators`]: the mixed-size weight (eq. 14) and the gradient.
//! - [`motion`]: `ballistic_motion`, free fall without pressure (a test stage).
//! - [`thermal`]: `thermal_step` and `shrinkage_update` (design §4–5).
//! - [`probe`]: read-only validation probes writing errors to the summary.

pub mod coupling;
pub mod decompose;
pub mod fill;
pub mod flow;
pub mod kernel;
pub mod motion;
pub mod neighbour;
pub mod operators;
pub mod probe;
pub mod solver;
pub mod thermal;

use mpscast_pipeline::stage::{factory, probe_factory, StageRegistry};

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
    let flow = factory(flow::step::FlowStep::build);
    r.register("flow_step", move |v, ctx| {
        flow(&flow::pour_defaults::with_pour_defaults(v, ctx.config), ctx)
    });
    r.register(
        "thermal_step",
        factory(thermal::conduction::ThermalStep::build),
    );
    r.register(
        "shrinkage_update",
        factory(thermal::shrinkage::ShrinkageUpdate::build),
    );
    r.register("probe_erfc", probe_factory(probe::erfc::ProbeErfc::build));
    r.register(
        "probe_hydrostatic",
        probe_factory(probe::hydrostatic::ProbeHydrostatic::build),
    );
    r.register(
        "probe_stefan",
        probe_factory(probe::stefan::ProbeStefan::build),
    );
    r.register(
        "probe_surge_front",
        probe_factory(probe::surge::ProbeSurge::build),
    );
}
