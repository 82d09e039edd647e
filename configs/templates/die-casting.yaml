# A new case from `mpscast new die-casting` (edit freely; `mpscast check` this file,
# then `mpscast run` it). Gravity die casting as a 2-D vertical section: A356 poured
# from the top into a plate cavity 60 × 20 mm in an H13 steel die 16 mm thick,
# preheated to 200 °C, until every metal particle is solid. SI throughout; the README
# lists every key.
name: A356 plate in an H13 die (2-D section)
dimension: 2
r0: 0.002
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  alloy: {preset: A356}       # presets: Sn, Al, A356, grey_iron, steel, H13, sand, air;
  die: {preset: H13}          # any key beside `preset` replaces the preset's value
  air: {preset: air}
interfaces:                   # thermal resistance at a material pair, m²K/W
  - {between: [alloy, die], resistance: 5.0e-4}   # h = 2000 W/m²K, a coated die
  - {between: [alloy, air], resistance: 0.0}
  - {between: [die, air], resistance: 0.02}
regions:
  - name: die                 # the cavity x in [-0.03, 0.03], y in [0, 0.02], open at the top
    material: die
    kind: mold
    temperature: 473.15
    shape: {box_shell: {min: [-0.03, 0.0], max: [0.03, 0.028], thickness: 0.016, open_top: true}}
  - name: air in the empty die
    material: air
    kind: air
    temperature: 298.15
    shape: {box: {min: [-0.03, 0.0], max: [0.03, 0.028]}}
domain: {min: [-0.05, -0.02], max: [0.05, 0.06], on_exit: remove}
time:
  end: 100
  until_solid: true
  dt_max: 0.01
stages:
  # 1.2 s through a 4 mm inlet at 0.25 m/s fills the cavity; poured at 700 °C
  - fill_inflow: {material: alloy, centre: [0.0, 0.026], normal: [0.0, -1.0],
      patch: {disk: {area: 0.004}}, velocity: 0.25, temperature: 973.15, start: 0.0, end: 1.2, nozzle: 0}
  # a pour with inertia, then creep flow once it settles (configs/al_pour_fast_2d.yaml
  # says why each of these options is there)
  - flow_step: {creep_after: 1.25, gravity_scale: 0.1, collision_distance: 0.8,
      ppe_source: mixed, relaxation: 0.3, corrected_gradient: true, surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.03, 0.0], max: [0.03, 0.028]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 0.5}
checkpoint: {every_time: 10}
probes:                       # thermocouples: `mpscast render RESULT --probes`
  - {name: plate_centre, at: [0.0, 0.01]}
  - {name: in_die, at: [-0.038, 0.01]}
