# The Sn section of sn_bridging_2d.yaml at the spacing its defects need (issue 19):
# metal and air at r0 = 0.5 mm, the sand at 2 mm behind 8 mm of sand at 0.5 mm
# (`regions[0].r0`, `wall_layer`): 12 110 particles, against 19 566 at 0.5 mm
# throughout. At 2 mm the top's latent heat takes longer to leave through the air
# than the section takes to freeze, so no crust can close over the melt; at 0.5 mm
# it closes by about 170 s (docs/notes.md).
#
# What it must show (the article, §3.1): a pipe at the top, a solid bridge under it,
# internal cavities under the bridge; voids within 10 % of the deficit. Check with
# `mpscast report`.
name: Sn cylinder in sand, bridging (2-D section, fine metal, coarse sand)
dimension: 2
r0: 0.0005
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
  # for the convection that renews it); the air's own conduction over r0 = 0.5 mm
  # gives about 210 W/m²K, and 0.0465 m²K/W in series brings the top to 17.7 W/m²K
  # (natural convection 16 + radiation 1.6 at ε = 0.1, §5, is 17.6). Measured by the
  # test `every_case_top_loses_its_free_surface_coefficient`.
  - {between: [tin, air], resistance: 0.0465}
  - {between: [sand, air], resistance: 0.0465}
regions:
  - name: mold                    # 20 mm of sand: the heated depth 2√(α t) at 300 s is ≈ 18 mm
    material: sand
    kind: mold
    # 4 × r0 beyond 8 mm of the metal and the air, 0.5 mm within. With only the least
    # layer (2 c_k r0, 2.5 mm) the crust no longer closes over the melt: no cavity,
    # voids +15 % (docs/notes.md)
    r0: 0.002
    wall_layer: 0.008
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
    # a quarter of r0 inside the shell's wall: on the fine lattice the melt's last
    # column and the wall's first are 0.5 mm apart, and a box to ±17.5 mm would put
    # air particles on the wall's
    shape: {box: {min: [-0.017, 0.035], max: [0.017, 0.045]}}
domain: {min: [-0.04, -0.022], max: [0.04, 0.046]}
time:
  end: 600
  until_solid: true
  # 0.01 s: the creep predictor's step Δt² κ g stays under 0.05 r0 (at 0.02 s a run at
  # 0.5 mm left the domain at 19.8 s)
  dt_max: 0.01
stages:
  # creep flow for the slowly moving melt (Hirata & Anzai 2011): no inertia term.
  # The neighbour-distribution surface test keeps the top layer's classification from
  # flipping with the predictor's step (Δt² κ g = 0.05 r0): with the density test alone
  # the melt falls into a period-2 pressure oscillation from t = 3.9 s (README).
  - flow_step: {creep: true, gravity_scale: 0.025, collision_distance: 0.8,
      surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.0175, 0.0], max: [0.0175, 0.045]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 5}
checkpoint: {every_time: 60}
