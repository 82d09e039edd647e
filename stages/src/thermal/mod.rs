//! Heat and solidification (DESIGN §4–5): `thermal_step` (conservative conduction
//! with interface resistance, enthalpy method) and `shrinkage_update` (density from
//! phase, particle size, freezing records).

pub mod conduction;
pub mod shrinkage;
pub mod surface;
