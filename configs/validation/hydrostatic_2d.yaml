# Hydrostatic column (issue 3, item 6): water 0.5 m deep in a 0.5 m wide tank,
# r0 = 0.01 m. Reference: pressure of the liquid particles in the bottom layer, middle
# half of the tank, averaged over t = 1–3 s, within 2 % of ρ g (H − y), H = 0.5 m;
# no particle leaves the column; largest speed below 0.01 m/s at t = 3 s.
# (The still-melt check runs the same case to 100 s: --set time.end=100.)
name: hydrostatic column, 2-D
dimension: 2
r0: 0.01
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  water: {density: 1000, conductivity: 0.6, specific_heat: 4180, solidus: 273.15, liquidus: 273.15, viscosity: 1.0e-3}
  tank: {density: 1000, conductivity: 0.6, specific_heat: 4180}
regions:
  - {name: tank, material: tank, kind: mold, temperature: 293.15, shape: {box_shell: {min: [0, 0], max: [0.5, 0.6], thickness: 0.04, open_top: true}}}
  - {name: water, material: water, kind: liquid, temperature: 293.15, shape: {box: {min: [0, 0], max: [0.5, 0.5]}}}
time: {end: 3.0, dt_max: 1.0e-3}
stages:
  # creep flow (Hirata & Anzai 2011: the inertia of the last step is dropped), the
  # article's option for still melt; with inertia this column develops spurious
  # velocities of 0.2–0.4 m/s within 1 s (see README)
  - flow_step: {creep: true, collision_distance: 0.8}
  - probe_hydrostatic:
      height: 0.5
      middle: [[0.125, 0.375]]
      average: [1.0, 3.0]
      column: [[0, 0.5], [0, 0.5]]
output: {every: 0.1}
