# configs/bench/: the speed reference case of the project (a copy of the reference kept
# beside the design documents).
# The speed reference case: the 2-D dam break of the open-source C++ code MPS-Basic
# (its input/dambreak geometry and generator) at l0 = 0.00625 m: 4773 particles
# (3321 fluid, 730 wall, 722 dummy in MPS-Basic's terms). mpscast fills regions on the lattice
# (i + 1/2) r0, so this file uses MPS-Basic's coordinates shifted by +l0/2 in x and y:
# MPS-Basic particle (i l0, j l0) <-> mpscast ((i + 1/2) l0, (j + 1/2) l0); the particle sets
# are identical (41 x 81 fluid, tank 4 layers thick, inner 161 x 97 lattice sites, open top).
# Column: MPS-Basic centres x 0..0.25, y 0..0.5 -> box [0, 0.25625] x [0, 0.50625] here.
# Tank: MPS-Basic inner lattice x 0..1.0, y 0..0.6, walls 2 + 2 dummy layers -> box_shell
# [0, 1.00625] x [0, 0.60625], thickness 4 l0 = 0.025.
# Kernel: MPS-Basic re = 3.1 (number density), 2.1 (gradient), 3.1 (Laplacian); mpscast has one
# radius for PND and gradient: 2.1 here, Laplacian (PPE, viscosity) 3.1.
# Fluid: rho 1000, nu 1e-6 (mu 1e-3), g 9.8 as in MPS-Basic. Time: 2 s, MPS-Basic dt 2.5e-4
# (shipped dt 1e-3 at l0 0.025, scaled with l0) -> dt_max 2.5e-4, Courant 0.2 (dam_break_2d.yaml).
# flow_step options from configs/validation/dam_break_2d.yaml (collision distance 0.8).
name: dam break, MPS-Basic geometry, l0 = 0.00625
dimension: 2
r0: 0.00625
gravity: [0, -9.8]
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 3.1}
materials:
  water: {density: 1000, conductivity: 0.6, specific_heat: 4180, solidus: 273.15, liquidus: 273.15, viscosity: 1.0e-3}
  tank: {density: 1000, conductivity: 0.6, specific_heat: 4180}
regions:
  - {name: tank, material: tank, kind: mold, temperature: 293.15, shape: {box_shell: {min: [0, 0], max: [1.00625, 0.60625], thickness: 0.025, open_top: true}}}
  - {name: column, material: water, kind: liquid, temperature: 293.15, shape: {box: {min: [0, 0], max: [0.25625, 0.50625]}}}
# Domain: MPS-Basic's, [-0.1, 1.1] x [-0.1, 2.0]. MPS-Basic turns particles that leave it into
# ghosts (12 of 3321 by 2 s); here they are removed and counted (13 by 2 s: spray thrown over
# the 0.6 m high left wall).
domain: {min: [-0.1, -0.1], max: [1.1, 2.0], on_exit: remove}
time: {end: 2.0, dt_max: 2.5e-4, courant: 0.2}
# Pressure solve: MPS-Basic solves to machine precision; here the solve stops when no
# particle is left with more than 1e-5 of its volume uncorrected a step
# (volume_tolerance), with the multigrid preconditioner. Against the solve to a
# relative residual of 1e-8 with IC(0) the front (t <= 0.36 s) moves by 0.4 % and the
# column (t <= 0.4 s) by 1.0 %, as much as changing only the preconditioner moves
# them (0.5 %, 1.2 %); docs/notes.md.
stages:
# neighbour_skin: the lists are filtered from candidates within reach + 0.3 r0, built
# again once a particle has moved 0.15 r0 (about 0.7 builds a step in the surge).
  - flow_step: {collision_distance: 0.8, preconditioner: multigrid, volume_tolerance: 1.0e-5, neighbour_skin: 0.3}
output: {every: 0.04, format: [netcdf]}
