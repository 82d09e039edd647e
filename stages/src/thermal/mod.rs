//! Heat and solidification (design §4–5): `thermal_step` (conservative conduction
//! with interface resistance, enthalpy method; [`conduction`]) with the pair terms of
//! eq. (8) ([`pair`]), their first-moment correction at spacing jumps ([`moment`]), the flat-face coefficient they give ([`surface`])
//! and the open gaps they do not cross ([`gaps`]), and
//! `shrinkage_update` (eq. 13: density from phase, particle size, freezing records;
//! [`shrinkage`]).

pub mod conduction;
pub mod gaps;
pub mod implicit;
pub mod moment;
pub mod pair;
pub mod shrinkage;
pub mod surface;

/// A particle of the tests' lattices: at rest, of spacing `s` and density `rho`
/// (mass ρ s^d), enthalpy 0 (the tests set what they read).
#[cfg(test)]
pub(crate) fn lattice_particle(
    kind: mpscast_pipeline::Kind,
    position: Vec<f64>,
    s: f64,
    rho: f64,
    temperature: f64,
) -> mpscast_pipeline::Particle {
    let d = position.len();
    mpscast_pipeline::Particle {
        kind,
        material: 0,
        velocity: vec![0.0; d],
        mass: rho * s.powi(d as i32),
        enthalpy: 0.0,
        temperature,
        solid_fraction: if kind == mpscast_pipeline::Kind::Liquid {
            0.0
        } else {
            1.0
        },
        density: rho,
        r0: s,
        position,
    }
}
