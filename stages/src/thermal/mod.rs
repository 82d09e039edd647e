//! Heat and solidification (design §4–5): `thermal_step` (conservative conduction
//! with interface resistance, enthalpy method; [`conduction`]) with the pair terms of
//! eq. (8) ([`pair`]), their first-moment correction at spacing jumps ([`moment`]) and the flat-face coefficient they give ([`surface`]), and
//! `shrinkage_update` (eq. 13: density from phase, particle size, freezing records;
//! [`shrinkage`]).

pub mod conduction;
pub mod implicit;
pub mod moment;
pub mod pair;
pub mod shrinkage;
pub mod surface;
