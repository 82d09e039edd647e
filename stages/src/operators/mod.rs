//! MPS operators shared by the stages (DESIGN §2): the mixed-size pair weight of
//! eq. (14) and the particle number density.

mod mixed;

pub use mixed::MixedKernel;
