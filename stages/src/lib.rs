//! mpscast's stages and the MPS operators they share.
//!
//! - [`kernel`]: weight functions, n0 and λ (DESIGN §2).
//! - [`motion`]: `ballistic_motion`, free fall without pressure (a test stage).

pub mod kernel;
pub mod motion;

use mpscast_pipeline::stage::{factory, StageRegistry};

/// A registry with every stage of this crate.
pub fn registry() -> StageRegistry {
    let mut r = StageRegistry::new();
    register_all(&mut r);
    r
}

/// Registers every stage of this crate by its YAML name.
pub fn register_all(r: &mut StageRegistry) {
    r.register(
        "ballistic_motion",
        factory(|_: motion::ballistic::BallisticParams, _| Ok(motion::ballistic::BallisticMotion)),
    );
}
