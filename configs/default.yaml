# The embedded default case of `mpscast run` (no config given): a 2-D section of a
# tin block freezing in a dry sand mold, by conduction (thermal_step, with an
# interface resistance) and shrinkage (shrinkage_update). The melt does not flow in
# this case: it has no flow_step, so the block freezes in place and shrinks by the
# density deficit. Runs to full solidification in a few seconds.
name: tin block freezing in sand (conduction and shrinkage)
dimension: 2
r0: 0.002
materials:
  tin:                      # casting_facts.md §2.1, §4.3; Hirata's densities
    density: {liquid: 6957, solid: 7157}
    conductivity: {liquid: 30, solid: 60}
    specific_heat: {liquid: 250, solid: 240}
    latent_heat: 59200
    solidus: 505.08
    liquidus: 505.08
    viscosity: 1.9e-3
  sand:                     # casting_facts.md §2.3, dry silica sand (textbook)
    density: 1600
    conductivity: 0.52
    specific_heat: 1170
interfaces:
  # 1e-3 m²K/W (h = 1000 W/m²K): in sand the mold's own resistance dominates
  # (casting_facts.md §4.3: an IHTC above ~500 W/m²K barely changes the result)
  - {between: [tin, sand], resistance: 1.0e-3}
regions:
  - name: mold
    material: sand
    kind: mold
    temperature: 298.15
    shape: {box_shell: {min: [0.0, 0.0], max: [0.036, 0.036], thickness: 0.012}}
  - name: melt              # poured 30 K above the melting point (casting_facts.md §2.4)
    material: tin
    kind: liquid
    temperature: 535.0
    shape: {box: {min: [0.0, 0.0], max: [0.036, 0.036]}}
time:
  end: 400
  dt_max: 0.5
stages:
  - thermal_step: {}
  - shrinkage_update: {}
output:
  every: 10
  probes_every: 1.0
probes:                     # thermocouples: `mpscast render RESULT --probes` draws them
  - {name: centre, at: [0.018, 0.018]}
  - {name: near_wall, at: [0.003, 0.018]}
  - {name: mold, at: [-0.006, 0.018]}
checkpoint:
  every_steps: 100
