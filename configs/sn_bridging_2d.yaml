# The article's §3.1 (Hirata & Anzai, Mater. Trans. 52 (2011) 1931) as a 2-D vertical
# section through the axis: a pure Sn cylinder, diameter = height = 35 mm, in a dry
# silica-sand mold, r0 = 2 mm, starting full at a uniform temperature with air above
# it, run until every metal particle is solid. Areas stand for volumes (per unit
# depth). The 3-D case is sn_bridging_3d.yaml; this section finishes in a few minutes.
#
# What it must show (issue 5): a pipe at the top, a solid bridge under it, an
# internal cavity under the bridge; cavity volume within 15 % of the volume deficit
# (1 − 6957/7157) × the metal volume. Check with `mpscast report`.
name: Sn cylinder in sand, bridging (2-D section)
dimension: 2
r0: 0.002
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  tin:
    # Hirata's densities (casting_facts.md §2.1, from the 2014 review article)
    density: {liquid: 6957, solid: 7157}
    # k near T_m: solid ≈ 60 [M], liquid ≈ 30 [M] (casting_facts.md §2.1, §4.3)
    conductivity: {liquid: 30, solid: 60}
    # c_p near T_m ≈ 0.24–0.25 J/g K [M]
    specific_heat: {liquid: 250, solid: 240}
    latent_heat: 59200            # 7.03 kJ/mol / 118.71 g/mol [S]
    solidus: 505.08               # 231.93 °C [S]
    liquidus: 505.08
    viscosity: 1.9e-3             # near T_m ≈ 1.8–2.0 mPa s [M]
  sand:                           # dry silica sand, textbook (casting_facts.md §2.3) [M]
    density: 1600
    conductivity: 0.52
    specific_heat: 1170
  air:                            # air at 300 K (Incropera Table A.4) [M]
    density: 1.161
    conductivity: 0.0263
    specific_heat: 1007
interfaces:
  # metal–sand: in sand the mold's own resistance dominates (casting_facts.md §4.3:
  # an IHTC above ~500 W/m²K barely changes the result); 1e-3 m²K/W = 1000 W/m²K
  - {between: [tin, sand], resistance: 1.0e-3}
  # metal–air: the free surface loses ≈ 15–20 W/m²K by natural convection and
  # radiation (casting_facts.md §5). The air is held at room temperature (it stands
  # for the convection that renews it); the air's own conduction over r0 = 2 mm gives
  # 25 W/m²K, and 0.0181 m²K/W in series brings the top to 17.3 W/m²K (natural
  # convection 16 + radiation 1.6 at ε = 0.1, §5, is 17.6). Measured by the test
  # `every_case_top_loses_its_free_surface_coefficient`.
  - {between: [tin, air], resistance: 0.0181}
  - {between: [sand, air], resistance: 0.0181}
regions:
  - name: mold                    # 20 mm of sand: the heated depth 2√(α t) at 300 s is ≈ 18 mm
    material: sand
    kind: mold
    temperature: 298.15
    shape: {cylindrical_shell: {base: [0.0, 0.0], radius: 0.0175, height: 0.045, thickness: 0.02, open_top: true}}
  - name: melt
    # poured 30 K above the melting point: the middle of the usual 20–70 K superheat
    # for Sn (casting_facts.md §2.4), and what Hirata's liquid density of 6957 kg/m³
    # suggests with the Assael slope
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
  until_solid: true
  # 0.04 s: the creeping melt's volume follows the creep predictor's step, not Δt
  # (creep_displacement, below; docs/notes.md, 2026-12-24 (afternoon))
  dt_max: 0.04
stages:
  # creep flow for the slowly moving melt (Hirata & Anzai 2011): no inertia term.
  # creep_displacement: κ follows Δt so that the predictor moves the melt 0.0015 r0 a
  # step, as in the 3-D case. The neighbour-distribution surface test keeps the top
  # layer's classification from flipping with the predictor's step: with the density
  # test alone the melt fell into a period-2 pressure oscillation from t = 3.9 s
  # (κ 0.025 at Δt 0.02 s, 0.05 r0 a step; README). shifting: without it the voids
  # spread over 8 points of the deficit between half and twice the step and Δt, with
  # it over 2 (the 3-D case holds without it; docs/notes.md, 2026-12-24 (evening)).
  - flow_step: {creep: true, creep_displacement: 0.0015, collision_distance: 0.8,
      surface_test: neighbour_distribution, shifting: {coefficient: 0.01}}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.0175, 0.0], max: [0.0175, 0.045]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 5}
checkpoint: {every_time: 60}
