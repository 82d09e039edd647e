# A new case from `mpscast new sand-casting` (edit freely; `mpscast check` this file,
# then `mpscast run` it). A 2-D vertical section of a tin cylinder, 35 mm across and
# 35 mm tall, freezing in a dry sand mold 20 mm thick, open at the top under air: the
# melt creeps as it shrinks, the top sinks into a pipe. Runs until all metal is solid
# (about 440 s simulated, a minute of wall time). SI throughout; the README lists
# every key.
name: tin cylinder in sand (2-D section)
dimension: 2
r0: 0.002                     # particle spacing, m
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  tin: {preset: Sn}           # presets: Sn, Al, A356, grey_iron, steel, H13, sand, air;
  sand: {preset: sand}        # any key beside `preset` replaces the preset's value
  air: {preset: air}
interfaces:                   # thermal resistance at a material pair, m²K/W
  - {between: [tin, sand], resistance: 1.0e-3}   # in sand the mold's own resistance dominates
  - {between: [tin, air], resistance: 0.0181}    # the free surface: ≈ 17.6 W/m²K with the air's own
  - {between: [sand, air], resistance: 0.0181}
regions:
  - name: mold
    material: sand
    kind: mold
    temperature: 298.15
    shape: {cylindrical_shell: {base: [0.0, 0.0], radius: 0.0175, height: 0.045, thickness: 0.02, open_top: true}}
  - name: melt                # poured 30 K over the melting point, filled to 35 mm
    material: tin
    kind: liquid
    temperature: 535.08
    shape: {cylinder: {base: [0.0, 0.0], radius: 0.0175, height: 0.035}}
  - name: air above the melt
    material: air
    kind: air
    temperature: 298.15
    shape: {box: {min: [-0.0175, 0.035], max: [0.0175, 0.045]}}
domain: {min: [-0.04, -0.022], max: [0.04, 0.046]}
time:
  end: 600
  until_solid: true           # stop as soon as every metal particle is solid
  dt_max: 0.04
stages:
  # creep flow (no inertia) for the slowly moving melt; creep_displacement: the melt's
  # step under gravity each time step, as a fraction of r0 (its volume follows it, so
  # Δt may change); see configs/sn_bridging_2d.yaml
  - flow_step: {creep: true, creep_displacement: 0.0015, collision_distance: 0.8,
      surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.0175, 0.0], max: [0.0175, 0.045]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 5}
checkpoint: {every_time: 60}
probes:                       # thermocouples: `mpscast render RESULT --probes`
  - {name: centre, at: [0.0, 0.015]}
  - {name: near_wall, at: [0.014, 0.015]}
  - {name: in_sand, at: [0.024, 0.015]}
