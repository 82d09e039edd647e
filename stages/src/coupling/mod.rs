//! Coupling of the metal with what surrounds it (DESIGN §6): `air_coupling`.

pub mod air;
