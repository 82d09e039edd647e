//! What `flow_step` carries between steps: its counters (checkpointed state) and its
//! machinery (scratch: the solver with its workspace, the matrix, wall-clock timings).

use serde::{Deserialize, Serialize};

use mpscast_pipeline::stage::Figures;

use crate::neighbour::KeptCandidates;
use crate::solver::{Csr, Pcg};

/// The flow step's counters, summed over the run; part of every checkpoint.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FlowState {
    pub steps: u64,
    pub solves: u64,
    pub iterations: u64,
    pub max_iterations: u64,
    pub last_iterations: u64,
    pub last_residual: f64,
    pub last_unknowns: u64,
    pub last_surface: u64,
    pub last_walls: u64,
    /// Sealed pockets held at p = 0 at their top, summed over the pressure solves.
    #[serde(default)]
    pub sealed: u64,
    pub collisions: u64,
}

/// [`FlowState`] as checkpoint format 1 held it: the same counters, then the wall
/// seconds by part, which are timings (scratch) now.
#[derive(Deserialize)]
struct FlowStateV1 {
    steps: u64,
    solves: u64,
    iterations: u64,
    max_iterations: u64,
    last_iterations: u64,
    last_residual: f64,
    last_unknowns: u64,
    last_surface: u64,
    last_walls: u64,
    sealed: u64,
    collisions: u64,
    #[allow(dead_code)]
    seconds: [f64; 4],
}

/// A format-1 state in this build's encoding: the counters kept, the timings dropped.
pub(super) fn migrate_v1(bytes: &[u8]) -> Result<Vec<u8>, String> {
    let cfg = bincode::config::standard();
    let (v, used): (FlowStateV1, usize) =
        bincode::serde::decode_from_slice(bytes, cfg).map_err(|e| e.to_string())?;
    if used != bytes.len() {
        return Err(format!(
            "{} bytes left over in a format-1 state",
            bytes.len() - used
        ));
    }
    let s = FlowState {
        steps: v.steps,
        solves: v.solves,
        iterations: v.iterations,
        max_iterations: v.max_iterations,
        last_iterations: v.last_iterations,
        last_residual: v.last_residual,
        last_unknowns: v.last_unknowns,
        last_surface: v.last_surface,
        last_walls: v.last_walls,
        sealed: v.sealed,
        collisions: v.collisions,
    };
    bincode::serde::encode_to_vec(&s, cfg).map_err(|e| e.to_string())
}

/// The flow step's machinery, kept from step to step and never checkpointed: the PCG
/// with its preconditioner's buffers (the multigrid levels among them) and the PPE's
/// matrix, whose allocations the next step reuses, the neighbour candidates, and the
/// wall-clock timings.
#[derive(Default)]
pub struct FlowScratch {
    pub pcg: Pcg,
    pub csr: Csr,
    /// The neighbour candidates kept between steps (`neighbour_skin`).
    pub candidates: KeptCandidates,
    /// Wall seconds by part since the process started this run: neighbour search,
    /// PPE assembly, PPE solve, the rest.
    pub seconds: [f64; 4],
    /// κ of this process's last creep step (with `creep_displacement` it follows Δt).
    pub last_gravity_scale: Option<f64>,
}

/// The figures of `summary.json`.
pub(super) fn figures(s: &FlowState, sc: &FlowScratch) -> Figures {
    let mut f = Figures::new();
    f.insert("steps".into(), s.steps.into());
    f.insert("pressure_solves".into(), s.solves.into());
    f.insert("cg_iterations_total".into(), s.iterations.into());
    f.insert("cg_iterations_max".into(), s.max_iterations.into());
    let mean = if s.solves > 0 {
        s.iterations as f64 / s.solves as f64
    } else {
        0.0
    };
    f.insert("cg_iterations_mean".into(), mean.into());
    f.insert("last_relative_residual".into(), s.last_residual.into());
    f.insert("last_unknowns".into(), s.last_unknowns.into());
    f.insert("last_free_surface".into(), s.last_surface.into());
    f.insert("last_walls".into(), s.last_walls.into());
    f.insert("collisions".into(), s.collisions.into());
    f.insert("sealed_pocket_solves".into(), s.sealed.into());
    if let Some(k) = sc.last_gravity_scale {
        f.insert("last_gravity_scale".into(), k.into());
    }
    f.insert(
        "neighbour_candidate_builds".into(),
        sc.candidates.builds().into(),
    );
    f.insert(
        "neighbour_candidate_patches".into(),
        sc.candidates.patches().into(),
    );
    let t = &sc.seconds;
    f.insert(
        "seconds".into(),
        serde_json::json!({"neighbour_search": t[0], "ppe_assembly": t[1], "ppe_solve": t[2], "rest": t[3]}),
    );
    f
}
