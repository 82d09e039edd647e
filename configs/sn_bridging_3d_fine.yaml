# The Sn cylinder of sn_bridging_3d.yaml at a spacing a crust can close at (issue 19):
# metal and air at r0 = 1 mm, the sand at 4 mm behind a wall layer at 1 mm
# (`regions[0].r0`): 118 232 particles, against 286 260 at 1 mm throughout. At 2 mm
# the top's latent heat takes about 256 s to leave through the air and the cylinder
# freezes in 162 s, so no bridge can form; at 1 mm it takes about 128 s.
#
# What it must show (the article, §3.1): a pipe at the top, a solid bridge under it,
# an internal cavity under the bridge; voids within 10 % of the deficit. Check with
# `mpscast report`.
name: Sn cylinder in sand, bridging (3-D, fine metal, coarse sand)
dimension: 3
r0: 0.001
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
  # for the convection that renews it); the air's own conduction over r0 = 1 mm
  # gives about 80 W/m²K, and 0.0356 m²K/W in series brings the top to 17.95 W/m²K
  # (natural convection 16 + radiation 1.6 at ε = 0.1, §5, is 17.6). Measured by the
  # test `every_case_top_loses_its_free_surface_coefficient`.
  - {between: [tin, air], resistance: 0.0356}
  - {between: [sand, air], resistance: 0.0356}
regions:
  - name: mold                    # 20 mm of sand: the heated depth 2√(α t) at 300 s is ≈ 18 mm
    material: sand
    kind: mold
    # 4 × r0 (the mold within reach of the metal and the air stays at 1 mm)
    r0: 0.004
    temperature: 298.15
    shape: {cylindrical_shell: {base: [0.0, 0.0, 0.0], radius: 0.0175, height: 0.045, thickness: 0.02, open_top: true}}
  - name: melt
    # poured 30 K above the melting point: the middle of the usual 20–70 K superheat
    # for Sn (casting_facts.md §2.4), and what Hirata's liquid density of 6957 kg/m³
    # suggests with the Assael slope
    material: tin
    kind: liquid
    temperature: 535.08
    shape: {cylinder: {base: [0.0, 0.0, 0.0], radius: 0.0175, height: 0.035}}
  - name: air above the melt
    material: air
    kind: air
    temperature: 298.15
    shape: {cylinder: {base: [0.0, 0.0, 0.035], radius: 0.0175, height: 0.01}}
domain: {min: [-0.04, -0.04, -0.022], max: [0.04, 0.04, 0.046]}
time:
  end: 600
  until_solid: true
  # 0.04 s, as configs/sn_bridging_3d.yaml: the creeping melt's volume follows the
  # creep predictor's step (creep_displacement, below), not Δt. The heat takes
  # explicit sub-steps within its limit of about 5 ms at 1 mm.
  dt_max: 0.04
stages:
  # creep flow for the slowly moving melt (Hirata & Anzai 2011): no inertia term.
  # The 2-D section uses the neighbour-distribution surface test against a period-2
  # pressure oscillation; here that test left a thin gap along the mold, 34.7 mm deep,
  # and voids +35 % of the deficit (−3.2 % without it), so this case keeps the
  # density test (README).
  # creep_displacement: κ follows Δt so that the predictor moves the melt 0.0015 r0 a
  # step (κ = 9.6e-5 at 0.04 s; the creep velocity Δt κ g is then 0.038 mm/s, above
  # the ≈ 0.02 mm/s at which the top sinks as it freezes).
  # neighbour_skin: the melt moves a fraction of a per cent of r0 a step, so the
  # neighbour candidates within reach + 0.3 r0 serve many steps (the same pairs as a
  # fresh search; docs/notes.md, 2026-12-22).
  # preconditioner: the multigrid reaches the same relative residual 1e-8 in about 9
  # iterations against IC(0)'s 35 on this case's 33 000 metal rows, in half the time
  # (docs/notes.md, 2026-12-24).
  - flow_step: {creep: true, creep_displacement: 0.0015, collision_distance: 0.8, neighbour_skin: 0.3,
      preconditioner: multigrid}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.0175, -0.0175, 0.0], max: [0.0175, 0.0175, 0.045]}}
  # neighbour_skin: the same for the heat's pairs (built again when air moves a site)
  - thermal_step: {held: [air], neighbour_skin: 0.3}
  - shrinkage_update: {}
output: {every: 5}
checkpoint: {every_time: 60}
