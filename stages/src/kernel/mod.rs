//! MPS kernel: weight functions (the article's eqs. 1–2) and the lattice constants
//! n0 and λ (design §2).

mod lattice;
mod weight;

pub use lattice::{displacement_gain, lattice_constants, spacing_class, LatticeConstants};
pub use weight::{Weight, WeightFn};
