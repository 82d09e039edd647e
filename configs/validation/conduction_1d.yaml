# 1-D transient conduction into a semi-infinite slab (issue 4): the slab starts at
# 300 K; from t = 0 its wall is held at 400 K. Exact: T = T_w + (T_0 − T_w) erf(x / 2√(αt)).
# Reference: 100 particles over the heated depth δ = 4√(α t_end) = 50 mm at r0 = 0.5 mm;
# error max |T − T_exact| / 100 K below 1 %, written to summary.json by probe_erfc.
# Generic steel-like solid (k 50 W/mK, ρ 7800 kg/m³, c 500 J/kgK → α = 1.282e-5 m²/s).
# The slab is 40 rows tall: with the default Laplacian radius (4 r0) the rows next to
# its insulated sides lose neighbours and conduct less, so the middle is compared.
# Resolution study: --set r0=0.001 --set 'stages[1].probe_erfc.wall=-0.0005' (the wall
# temperature sits at the centres of the held layer next to the slab, r0/2 outside it).
name: conduction into a semi-infinite slab
dimension: 2
r0: 0.0005
materials:
  slab: {density: 7800, conductivity: 50, specific_heat: 500}
  wall: {density: 7800, conductivity: 50, specific_heat: 500}
regions:
  - {name: wall, material: wall, kind: mold, temperature: 400, shape: {box: {min: [-0.003, 0], max: [0, 0.02]}}}
  - {name: slab, material: slab, kind: mold, temperature: 300, shape: {box: {min: [0, 0], max: [0.08, 0.02]}}}
time: {end: 12.19, dt_max: 0.1}
stages:
  - thermal_step: {held: [wall]}
  - probe_erfc:
      material: slab
      wall: -0.00025
      wall_temperature: 400
      initial_temperature: 300
      lateral: [[0.009, 0.011]]      # the middle rows, away from the insulated sides
      at: [1.0, 3.0, 12.19]
output: {every: 1.0}
