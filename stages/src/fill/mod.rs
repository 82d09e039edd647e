//! Pouring (design §6): `fill_inflow`, metal emitted through an inlet patch.

pub mod inflow;
