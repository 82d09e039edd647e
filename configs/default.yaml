# The embedded default case of `mpscast run` (no config given).
# A 2-D block of liquid tin falling freely inside a sand box for 0.1 s: it exercises
# the whole pipeline (scene, chain, clock, frames, checkpoints) with the
# ballistic_motion stage, which is free fall and nothing more.
name: default (ballistic test case)
dimension: 2
r0: 0.002
materials:
  tin:                      # casting_facts.md §2.1 (Hirata's densities)
    density: {liquid: 6957, solid: 7157}
    conductivity: {liquid: 30, solid: 60}
    specific_heat: {liquid: 250, solid: 240}
    latent_heat: 59200
    solidus: 505.08
    liquidus: 505.08
    viscosity: 1.9e-3
  sand:                     # casting_facts.md §2.3, dry silica sand
    density: 1600
    conductivity: 0.52
    specific_heat: 1170
regions:
  - name: mold
    material: sand
    kind: mold
    temperature: 298.15
    shape: {box_shell: {min: [0.0, 0.0], max: [0.04, 0.08], thickness: 0.008, open_top: true}}
  - name: melt
    material: tin
    kind: liquid
    temperature: 535.0
    shape: {box: {min: [0.01, 0.03], max: [0.03, 0.05]}}
time:
  end: 0.05
  dt_max: 0.001
stages:
  - ballistic_motion: {}
output:
  every: 0.01
checkpoint:
  every_steps: 50
