//! Material data resolved from the case, and the phase relations of the enthalpy
//! method (design §4–5): h(T), (T, f_s) from h, ρ(T, f_s), k(f_s).
//!
//! Enthalpy reference: h = 0 at T = 0 K. With solidus T_s, liquidus T_l, latent heat
//! L and c̄ = (c_s + c_l)/2 in the freezing range:
//!
//! ```text
//! h = c_s T                                          T ≤ T_s
//! h = c_s T_s + c̄ (T − T_s) + L (1 − f_s(T))         T_s < T < T_l
//! h = c_s T_s + c̄ (T_l − T_s) + L + c_l (T − T_l)     T ≥ T_l
//! ```
//!
//! For a pure metal (T_s = T_l) this is exactly design §4's three branches.
//! Materials without a melting range (mold, air) have h = c T and f_s = 0.

use crate::config::{Config, MaterialSpec};

/// A material, with every property resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub density_liquid: f64,
    pub density_solid: f64,
    pub conductivity_liquid: f64,
    pub conductivity_solid: f64,
    pub specific_heat_liquid: f64,
    pub specific_heat_solid: f64,
    pub latent_heat: f64,
    /// (solidus, liquidus), K; None for materials that never change phase.
    pub melting: Option<(f64, f64)>,
    /// f_s(T) points, T rising; None: linear in the range.
    pub freezing_curve: Option<Vec<[f64; 2]>>,
    /// Kinematic viscosity of the liquid, m²/s.
    pub kinematic_viscosity: f64,
    /// Linear expansion coefficients (liquid, solid), 1/K.
    pub expansion: (f64, f64),
    pub expansion_reference: Option<f64>,
}

impl Material {
    pub fn from_spec(name: &str, s: &MaterialSpec) -> Self {
        let melting = s.solidus.zip(s.liquidus);
        let exp = s
            .thermal_expansion
            .unwrap_or(crate::config::PhaseValue::Same(0.0));
        Material {
            name: name.to_string(),
            density_liquid: s.density.liquid(),
            density_solid: s.density.solid(),
            conductivity_liquid: s.conductivity.liquid(),
            conductivity_solid: s.conductivity.solid(),
            specific_heat_liquid: s.specific_heat.liquid(),
            specific_heat_solid: s.specific_heat.solid(),
            latent_heat: s.latent_heat,
            melting,
            freezing_curve: s.freezing_curve.clone(),
            kinematic_viscosity: s.viscosity.unwrap_or(0.0) / s.density.liquid(),
            expansion: (exp.liquid(), exp.solid()),
            expansion_reference: s.expansion_reference,
        }
    }

    pub fn changes_phase(&self) -> bool {
        self.melting.is_some()
    }

    fn mean_c(&self) -> f64 {
        0.5 * (self.specific_heat_liquid + self.specific_heat_solid)
    }

    /// Equilibrium solid fraction at T (inside or outside the freezing range).
    pub fn solid_fraction_at(&self, t: f64) -> f64 {
        let Some((ts, tl)) = self.melting else {
            return 0.0;
        };
        if t <= ts {
            return 1.0;
        }
        if t >= tl {
            return 0.0;
        }
        match &self.freezing_curve {
            None => (tl - t) / (tl - ts),
            Some(c) => {
                if t <= c[0][0] {
                    return c[0][1];
                }
                for w in c.windows(2) {
                    if t <= w[1][0] {
                        let a = (t - w[0][0]) / (w[1][0] - w[0][0]);
                        return w[0][1] + a * (w[1][1] - w[0][1]);
                    }
                }
                c[c.len() - 1][1]
            }
        }
    }

    /// Specific enthalpy at temperature T; `solid` picks the phase at the melting
    /// point of a pure metal (where h is not a function of T).
    pub fn enthalpy(&self, t: f64, solid: bool) -> f64 {
        let cs = self.specific_heat_solid;
        let Some((ts, tl)) = self.melting else {
            return cs * t;
        };
        if t < ts || (t == ts && solid) {
            return cs * t;
        }
        let cm = self.mean_c();
        if t < tl {
            return cs * ts + cm * (t - ts) + self.latent_heat * (1.0 - self.solid_fraction_at(t));
        }
        if t == tl && solid && ts == tl {
            return cs * t;
        }
        cs * ts + cm * (tl - ts) + self.latent_heat + self.specific_heat_liquid * (t - tl)
    }

    /// Temperature and solid fraction from specific enthalpy.
    pub fn state(&self, h: f64) -> (f64, f64) {
        let cs = self.specific_heat_solid;
        let Some((ts, tl)) = self.melting else {
            return (h / cs, 0.0);
        };
        let h_solidus = cs * ts;
        if h <= h_solidus {
            return (h / cs, 1.0);
        }
        let cm = self.mean_c();
        let h_liquidus = h_solidus + cm * (tl - ts) + self.latent_heat;
        if h >= h_liquidus {
            return (tl + (h - h_liquidus) / self.specific_heat_liquid, 0.0);
        }
        if tl == ts {
            let fs = if self.latent_heat > 0.0 {
                1.0 - (h - h_solidus) / self.latent_heat
            } else {
                0.0
            };
            return (ts, fs.clamp(0.0, 1.0));
        }
        // h(T) rises strictly inside the range: bisection, a fixed number of halvings
        // so the result is the same bits on every machine.
        let (mut lo, mut hi) = (ts, tl);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.enthalpy(mid, false) < h {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t = 0.5 * (lo + hi);
        (t, self.solid_fraction_at(t))
    }

    /// The linear piece of the enthalpy relation that holds h, and its heat capacity
    /// dh/dT there (J/kgK): T(h) is piecewise linear (the freezing range's f_s is
    /// linear in T, or the freezing curve's points are joined by lines), so a Newton
    /// step that keeps every particle on its piece solves the implicit heat equation
    /// exactly. The capacity is `None` where T stays at a melting point while h changes
    /// (a pure metal between its solid and liquid enthalpies). Pieces are numbered
    /// from the solid, 0, upwards.
    pub fn piece(&self, h: f64) -> (u32, Option<f64>) {
        let cs = self.specific_heat_solid;
        let Some((ts, tl)) = self.melting else {
            return (0, Some(cs));
        };
        let h_solidus = cs * ts;
        if h <= h_solidus {
            return (0, Some(cs));
        }
        let cm = self.mean_c();
        let h_liquidus = h_solidus + cm * (tl - ts) + self.latent_heat;
        if h >= h_liquidus {
            return (u32::MAX, Some(self.specific_heat_liquid));
        }
        if tl == ts {
            return (1, None);
        }
        let t = self.state(h).0;
        // −df_s/dT on the piece that holds T
        let (piece, slope) = match &self.freezing_curve {
            None => (1, 1.0 / (tl - ts)),
            Some(c) => {
                let below = c.iter().take_while(|p| p[0] < t).count();
                let slope = if below == 0 || below == c.len() {
                    0.0
                } else {
                    let (a, b) = (c[below - 1], c[below]);
                    (a[1] - b[1]) / (b[0] - a[0])
                };
                (1 + below as u32, slope)
            }
        };
        (piece, Some(cm + self.latent_heat * slope))
    }

    fn phase_density(&self, rho_ref: f64, alpha: f64, t_ref: f64, t: f64) -> f64 {
        if alpha == 0.0 {
            rho_ref
        } else {
            // Volumetric expansion 3α, also for 2-D sections: the section stands for
            // a real 3-D body whose volume change it records as an area change.
            rho_ref / (1.0 + 3.0 * alpha * (t - t_ref))
        }
    }

    /// design eq. (13), the shrinkage of a particle of mass `mass` at temperature `t`
    /// and solid fraction `fs` in `dim` dimensions: its density ρ from
    /// 1/ρ = f_s/ρ_s(T) + (1 − f_s)/ρ_l(T) ([`Material::density`]) and its size
    /// r0 = (m/ρ)^(1/d), the mass being fixed. Returns (ρ, r0).
    pub fn shrunk(&self, t: f64, fs: f64, mass: f64, dim: usize) -> (f64, f64) {
        let rho = self.density(t, fs);
        (rho, (mass / rho).powf(1.0 / dim as f64))
    }

    /// ρ from 1/ρ = f_s/ρ_s(T) + (1 − f_s)/ρ_l(T) (design eq. 13), each phase's density
    /// with its linear thermal expansion where given.
    pub fn density(&self, t: f64, fs: f64) -> f64 {
        let (ts, tl) = self.melting.unwrap_or((t, t));
        let rs = self.phase_density(
            self.density_solid,
            self.expansion.1,
            self.expansion_reference.unwrap_or(ts),
            t,
        );
        if !self.changes_phase() {
            return rs;
        }
        let rl = self.phase_density(
            self.density_liquid,
            self.expansion.0,
            self.expansion_reference.unwrap_or(tl),
            t,
        );
        // the pure phases exactly, so that a fully liquid or solid particle has the
        // tabulated density to the bit
        if fs <= 0.0 {
            rl
        } else if fs >= 1.0 {
            rs
        } else {
            1.0 / (fs / rs + (1.0 - fs) / rl)
        }
    }

    /// Conductivity, weighted by solid fraction.
    pub fn conductivity(&self, fs: f64) -> f64 {
        if !self.changes_phase() {
            return self.conductivity_solid;
        }
        fs * self.conductivity_solid + (1.0 - fs) * self.conductivity_liquid
    }

    /// Apparent specific heat dh/dT, for the explicit stability limit (the smaller
    /// phase value: the latent heat only slows the temperature change).
    pub fn min_specific_heat(&self) -> f64 {
        self.specific_heat_solid.min(self.specific_heat_liquid)
    }
}

/// The run's materials with the interface resistance table.
#[derive(Clone, Debug, PartialEq)]
pub struct Materials {
    pub list: Vec<Material>,
    /// resistance[a * n + b], m²K/W; symmetric, zero on the diagonal.
    pub resistance: Vec<f64>,
}

impl Materials {
    pub fn from_config(c: &Config) -> Self {
        let list: Vec<Material> = c
            .materials
            .iter()
            .map(|(n, s)| Material::from_spec(n, s))
            .collect();
        let n = list.len();
        let mut resistance = vec![0.0; n * n];
        for itf in &c.interfaces {
            if let (Some(a), Some(b)) = (
                c.material_index(&itf.between[0]),
                c.material_index(&itf.between[1]),
            ) {
                let (a, b) = (a as usize, b as usize);
                if a != b {
                    resistance[a * n + b] = itf.resistance;
                    resistance[b * n + a] = itf.resistance;
                }
            }
        }
        Materials { list, resistance }
    }

    pub fn get(&self, index: u8) -> &Material {
        &self.list[index as usize]
    }

    pub fn resistance(&self, a: u8, b: u8) -> f64 {
        self.resistance[a as usize * self.list.len() + b as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PhaseValue;

    fn tin(ts: f64, tl: f64) -> Material {
        Material::from_spec(
            "sn",
            &MaterialSpec {
                density: PhaseValue::Phases {
                    liquid: 6957.0,
                    solid: 7157.0,
                },
                conductivity: PhaseValue::Phases {
                    liquid: 30.0,
                    solid: 60.0,
                },
                specific_heat: PhaseValue::Phases {
                    liquid: 250.0,
                    solid: 240.0,
                },
                latent_heat: 59200.0,
                solidus: Some(ts),
                liquidus: Some(tl),
                freezing_curve: None,
                viscosity: Some(1.9e-3),
                thermal_expansion: None,
                expansion_reference: None,
            },
        )
    }

    #[test]
    fn pure_metal_branches_match_design() {
        let m = tin(505.08, 505.08);
        let hs = 240.0 * 505.08;
        assert_eq!(m.state(hs - 240.0), (504.08, 1.0));
        let (t, fs) = m.state(hs + 0.25 * 59200.0);
        assert_eq!(t, 505.08);
        assert!((fs - 0.75).abs() < 1e-14);
        let (t, fs) = m.state(hs + 59200.0 + 2500.0);
        assert!((t - 515.08).abs() < 1e-12);
        assert_eq!(fs, 0.0);
        assert_eq!(m.enthalpy(505.08, false), hs + 59200.0);
        assert_eq!(m.enthalpy(505.08, true), hs);
    }

    #[test]
    fn alloy_state_inverts_enthalpy() {
        let m = tin(480.0, 500.0);
        for t in [470.0, 481.0, 490.0, 499.5, 510.0] {
            let (t2, fs) = m.state(m.enthalpy(t, false));
            assert!((t2 - t).abs() < 1e-9, "{t} -> {t2}");
            assert!((fs - m.solid_fraction_at(t)).abs() < 1e-9);
        }
    }

    /// Each piece's capacity is the slope of h(T) there (a central difference inside
    /// the piece), for the linear range, a freezing curve and a pure metal.
    #[test]
    fn piece_capacity_is_the_slope_of_the_enthalpy() {
        let mut curved = tin(480.0, 500.0);
        curved.freezing_curve = Some(vec![[485.0, 0.9], [495.0, 0.2]]);
        for m in [tin(480.0, 500.0), curved, tin(505.08, 505.08)] {
            for t in [470.0, 482.0, 490.0, 497.0, 510.0] {
                let h = m.enthalpy(t, false);
                let (piece, c) = m.piece(h);
                let d = 1e-3;
                let slope = (m.enthalpy(t + d, false) - m.enthalpy(t - d, false)) / (2.0 * d);
                let c = c.expect("T changes with h away from a melting point");
                assert!(
                    (c - slope).abs() < 1e-6 * slope,
                    "{t} K, piece {piece}: {c} against {slope}"
                );
                assert_eq!(m.piece(m.enthalpy(t + d, false)).0, piece);
            }
        }
        let pure = tin(505.08, 505.08);
        assert_eq!(pure.piece(240.0 * 505.08 + 100.0), (1, None));
    }

    #[test]
    fn mixture_density() {
        let m = tin(505.08, 505.08);
        assert_eq!(m.density(505.08, 0.0), 6957.0);
        assert_eq!(m.density(505.08, 1.0), 7157.0);
        let half = m.density(505.08, 0.5);
        assert!((1.0 / half - 0.5 / 7157.0 - 0.5 / 6957.0).abs() < 1e-18);
    }
}
