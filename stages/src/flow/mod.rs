//! `flow_step`: one semi-implicit MPS step of the liquid metal (DESIGN §3, eqs. 9–12):
//! explicit viscosity and gravity, number density at the predicted positions, free
//! surface and wall/dummy classification, the pressure Poisson equation solved by
//! PCG, the corrector, and the collision guard.

pub mod collision;
pub mod step;
