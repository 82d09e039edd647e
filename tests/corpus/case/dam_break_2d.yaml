# Dam break of Martin & Moyce (1952), n² = 2: a water column of width a = 0.05715 m
# and height 2a against the closed wall at x = 0, tank 5a × 3a, 20 particles across a.
# Reference: the surge front Z = x_front/a against T = t √(2g/a), Table 2, kept in
# configs/validation/data/martin_moyce_1952_surge_front.csv and copied below (a test
# checks the copies). A solver that releases the column at once leads the table (its
# clock started with the gate still in the way): the test holds the front within 3 %
# of the table after the best-fit clock offset, and the offset no larger than the
# reference MPS code's (0.267).
# re = 2.1 r0 for PND, gradient and Laplacian, β 0.97, collision guard at 0.8 r0.
name: dam break, Martin & Moyce 1952
dimension: 2
r0: 0.0028575
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  # water at 20 °C; solidus/liquidus only so that it may be a liquid (it never freezes here)
  water: {density: 1000, conductivity: 0.6, specific_heat: 4180, solidus: 273.15, liquidus: 273.15, viscosity: 1.0e-3}
  tank: {density: 1000, conductivity: 0.6, specific_heat: 4180}
regions:
  - {name: tank, material: tank, kind: mold, temperature: 293.15, shape: {box_shell: {min: [0, 0], max: [0.28575, 0.17145], thickness: 0.01143, open_top: true}}}
  - {name: column, material: water, kind: liquid, temperature: 293.15, shape: {box: {min: [0, 0], max: [0.05715, 0.1143]}}}
domain: {min: [-0.02, -0.02], max: [0.31, 0.2]}
time: {end: 0.19, dt_max: 5.0e-4, courant: 0.2}
stages:
  - flow_step: {collision_distance: 0.8}
  - probe_surge_front:
      a: 0.05715
      reference: [[0.00, 1.00], [0.41, 1.11], [0.84, 1.22], [1.19, 1.44], [1.43, 1.67], [1.63, 1.89], [1.83, 2.11], [1.98, 2.33], [2.20, 2.56], [2.32, 2.78], [2.51, 3.00], [2.65, 3.22], [2.83, 3.44], [2.98, 3.67], [3.11, 3.89], [3.33, 4.11]]
output: {every: 0.005}
