//! Linear solvers: the pressure Poisson equation's sparse symmetric matrix and its
//! preconditioned conjugate gradients (design §3, step 4).

pub mod multigrid;
pub mod pcg;
pub mod ranks;
pub mod reduce;

pub use pcg::{Csr, Operator, Pcg, PcgReport, Preconditioner, Stop};
