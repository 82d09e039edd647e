# A new case from `mpscast new pour-3d` (edit freely; `mpscast check` this file, then
# `mpscast run` it). Pure Al poured from the top into a cast-iron cup, inner
# diameter 40 mm and height 88 mm, 20 mm walls, until every metal particle is solid.
# At r0 = 4 mm: 6772 mold and 1760 air particles, 1500 of metal poured (`mpscast
# check` prints the counts). SI throughout; the README lists every key.
name: Al poured into cast iron (3-D)
dimension: 3
r0: 0.004
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  aluminium: {preset: Al}     # presets: Sn, Al, A356, grey_iron, steel, H13, sand, air;
  iron: {preset: grey_iron}   # any key beside `preset` replaces the preset's value
  # the held air stands for the convection that carries the heat away: its
  # conductivity over r0 = 4 mm sets the free surface's ≈ 25 W/m²K
  air: {preset: air, conductivity: 0.054}
interfaces:                   # thermal resistance at a material pair, m²K/W
  - {between: [aluminium, iron], resistance: 1.0e-3}   # h = 1000 W/m²K, a metal mold
  - {between: [aluminium, air], resistance: 0.0}
  - {between: [iron, air], resistance: 0.02}
regions:
  - name: mold
    material: iron
    kind: mold
    temperature: 298.15
    shape: {cylindrical_shell: {base: [0.0, 0.0, 0.0], radius: 0.02, height: 0.088, thickness: 0.02, open_top: true}}
  - name: air in the empty mold
    material: air
    kind: air
    temperature: 298.15
    shape: {cylinder: {base: [0.0, 0.0, 0.0], radius: 0.02, height: 0.088}}
domain: {min: [-0.045, -0.045, -0.025], max: [0.045, 0.045, 0.2], on_exit: remove}
time:
  end: 200
  until_solid: true
  dt_max: 0.01
stages:
  # 96 mm² at 0.2 m/s for 5 s fills the bore to 76 mm; poured 40 K over the melting point
  - fill_inflow: {material: aluminium, centre: [0.0, 0.0, 0.084], normal: [0.0, 0.0, -1.0],
      patch: {disk: {area: 96.0e-6}}, velocity: 0.2, temperature: 973.15, start: 0.0, end: 5.0, nozzle: 0}
  # a pour with inertia, then creep flow once it settles (configs/al_pour_fast_3d.yaml
  # says why each of these options is there)
  - flow_step: {creep_after: 5.05, gravity_scale: 0.025, collision_distance: 0.8,
      ppe_source: mixed, relaxation: 0.3, corrected_gradient: true, surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.02, -0.02, 0.0], max: [0.02, 0.02, 0.088]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 0.5}
checkpoint: {every_time: 10}
probes:                       # thermocouples: `mpscast render RESULT --probes`
  - {name: centre, at: [0.0, 0.0, 0.03]}
  - {name: mold_wall, at: [0.026, 0.0, 0.03]}
