# Two materials with an interface resistance across a 1:4 jump in particle spacing
# (issue 19): material a (k = 50 W/mK) at r0 = 0.5 mm from x = 0 to 4 mm, material
# b (k = 20 W/mK) at 2 mm from 4 to 16 mm, an interface resistance of 1e-3 m²K/W
# between them, held at 400 K on the left (x < 0, at 0.5 mm) and 300 K on the right
# (x > 16 mm, at 2 mm). At steady state (b's time constant L²/α is 28 s; the run
# goes to 150 s) the heat flow per unit area is the series conductance times ΔT:
#   q = ΔT / (L_a/k_a + R + L_b/k_b),
# L_a = 4.25 mm and L_b = 12.25 mm from the interface to the centres of the first
# held layers (where the held temperature sits), so q = 100 / 1.6975e-3 = 58.9 kW/m².
# The held power of `cold` (summary.json) over the slab's height is q. The uniform
# reference: --set regions[2].r0=0.0005. Measured by the test
# `an_interface_resistance_across_a_jump_passes_the_series_conductance`.
name: interface resistance across a 1:4 spacing jump
dimension: 2
r0: 0.0005
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  hot: {density: 7800, conductivity: 50, specific_heat: 500}
  a: {density: 7800, conductivity: 50, specific_heat: 500}
  b: {density: 7800, conductivity: 20, specific_heat: 500}
  cold: {density: 7800, conductivity: 20, specific_heat: 500}
interfaces:
  - {between: [a, b], resistance: 1.0e-3}
regions:
  - {name: hot, material: hot, kind: mold, temperature: 400, shape: {box: {min: [-0.003, 0], max: [0, 0.012]}}}
  - {name: a, material: a, kind: mold, temperature: 350, shape: {box: {min: [0, 0], max: [0.004, 0.012]}}}
  - {name: b, material: b, kind: mold, temperature: 330, r0: 0.002, shape: {box: {min: [0.004, 0], max: [0.016, 0.012]}}}
  - {name: cold, material: cold, kind: mold, temperature: 300, shape: {box: {min: [0.016, 0], max: [0.019, 0.012]}}}
time: {end: 150, dt_max: 1}
stages:
  - thermal_step: {held: [hot, cold]}
output: {every: 50}
