//! Coupling of the metal with what surrounds it (design §6): `air_coupling`.

pub mod air;
