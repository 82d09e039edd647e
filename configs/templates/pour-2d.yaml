# A new case from `mpscast new pour-2d` (edit freely; `mpscast check` this file, then
# `mpscast run` it). A 2-D vertical section: pure Al poured from the top into a plate
# cavity 60 mm wide and 20 mm tall in a steel mold 16 mm thick, until every metal
# particle is solid. Lengths in m, SI throughout; the README lists every key.
name: Al plate poured from the top (2-D section)
dimension: 2                  # 2-D: areas stand for volumes per unit depth
r0: 0.002                     # particle spacing, m: 10 particles across the plate
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  aluminium: {preset: Al}     # presets: Sn, Al, A356, grey_iron, steel, H13, sand, air;
  steel: {preset: steel}      # any key beside `preset` replaces the preset's value
  air: {preset: air}
interfaces:                   # thermal resistance at a material pair, m²K/W
  - {between: [aluminium, steel], resistance: 1.0e-3}   # h = 1000 W/m²K, a metal mold
  - {between: [aluminium, air], resistance: 0.0}        # the air itself gives ≈ 25 W/m²K
  - {between: [steel, air], resistance: 0.02}
regions:
  - name: mold                # the cavity x in [-0.03, 0.03], y in [0, 0.02], open at the top
    material: steel
    kind: mold
    temperature: 298.15
    shape: {box_shell: {min: [-0.03, 0.0], max: [0.03, 0.028], thickness: 0.016, open_top: true}}
  - name: air in the empty mold
    material: air
    kind: air
    temperature: 298.15
    shape: {box: {min: [-0.03, 0.0], max: [0.03, 0.028]}}
domain: {min: [-0.05, -0.02], max: [0.05, 0.06], on_exit: remove}   # spray that leaves is removed
time:
  end: 100                    # s; the run stops earlier once all metal is solid
  until_solid: true
  dt_max: 0.01
stages:
  # 1.2 s through a 4 mm inlet at 0.25 m/s: 1.2e-3 m² of metal, the cavity's area;
  # poured 40 K over the melting point
  - fill_inflow: {material: aluminium, centre: [0.0, 0.026], normal: [0.0, -1.0],
      patch: {disk: {area: 0.004}}, velocity: 0.25, temperature: 973.15, start: 0.0, end: 1.2, nozzle: 0}
  # a pour with inertia, then creep flow once it settles (see configs/al_pour_fast_2d.yaml
  # for why each of these options is there)
  - flow_step: {creep_after: 1.25, gravity_scale: 0.1, collision_distance: 0.8,
      ppe_source: mixed, relaxation: 0.3, corrected_gradient: true, surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.03, 0.0], max: [0.03, 0.028]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 0.5}          # a frame every 0.5 s
checkpoint: {every_time: 10}
probes:                       # thermocouples: `mpscast render RESULT --probes`
  - {name: plate_centre, at: [0.0, 0.01]}
  - {name: mold_wall, at: [-0.036, 0.01]}
