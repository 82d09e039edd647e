# One-phase Stefan (Neumann) problem for tin (issue 4; casting_facts.md §4.1, §4.3):
# liquid Sn at its melting point 505.08 K; from t = 0 a wall at T_m − 100 K = 405.08 K.
# Front X(t) = 2 λ √(α_s t), λ = 0.4238 (St = c_s ΔT / L = 0.405), α_s = k_s/(ρ_s c_s)
# = 3.49e-5 m²/s → X(10 s) = 15.8 mm. Reference: within 3 % at t = 10 s, r0 ≤ 0.25 mm.
# Properties: casting_facts.md §4.3 (k_s 60, c_s 240, L 59.2 kJ/kg). One density
# (7157, solid) for both phases: the Neumann solution has no shrinkage, and the
# liquid is isothermal, so its k and c do not enter.
# The wall is held "chill" with the solid's k, ρ, c; its temperature sits at the
# centres of its layer next to the metal, r0/2 outside the metal (probe `wall`).
name: one-phase Stefan problem, Sn
dimension: 2
r0: 0.00025
materials:
  tin: {density: 7157, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
  chill: {density: 7157, conductivity: 60, specific_heat: 240}
regions:
  - {name: wall, material: chill, kind: mold, temperature: 405.08, shape: {box: {min: [-0.0015, 0], max: [0, 0.01]}}}
  - {name: melt, material: tin, kind: liquid, temperature: 505.08, shape: {box: {min: [0, 0], max: [0.022, 0.01]}}}
time: {end: 10.0, dt_max: 0.05}
stages:
  - thermal_step: {held: [chill]}
  - probe_stefan:
      material: tin
      wall: -0.000125
      metal_start: 0.0
      length: 0.022
      lambda: 0.4238
      lateral: [[0.0045, 0.0055]]   # the middle rows, away from the insulated sides
      at: [1.0, 2.5, 5.0, 10.0]
output: {every: 0.5}
