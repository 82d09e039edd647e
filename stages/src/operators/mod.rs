//! MPS operators shared by the stages (design §2): the pair separation, the
//! mixed-size pair weight of eq. (14) and the gradient.

mod gradient;
mod mixed;
mod pair;

pub use gradient::{gradient, gradient_weighted};
pub use mixed::MixedKernel;
pub use pair::separation;
