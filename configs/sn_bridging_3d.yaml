# The article's §3.1 (Hirata & Anzai, Mater. Trans. 52 (2011) 1931): a pure Sn
# cylinder, diameter = height = 35 mm, in a dry silica-sand mold, r0 = 2 mm, starting
# full at a uniform temperature with air above it, run until every metal particle is
# solid. The 2-D section of the same case is sn_bridging_2d.yaml.
#
# What it must show (issue 5): a pipe at the top, a solid bridge under it, an
# internal cavity under the bridge; cavity volume within 15 % of the volume deficit
# (1 − 6957/7157) × the metal volume. Check with `mpscast report`.
name: Sn cylinder in sand, bridging (3-D)
dimension: 3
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
  # 25 W/m²K, and 0.0164 m²K/W in series brings the top to 17.65 W/m²K (natural
  # convection 16 + radiation 1.6 at ε = 0.1, §5, is 17.6). Measured by the test
  # `every_case_top_loses_its_free_surface_coefficient`.
  - {between: [tin, air], resistance: 0.0164}
  - {between: [sand, air], resistance: 0.0164}
regions:
  - name: mold                    # 20 mm of sand: the heated depth 2√(α t) at 300 s is ≈ 18 mm
    material: sand
    kind: mold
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
  # 0.04 s. What the creeping melt's volume follows is the creep predictor's step
  # κ |g| Δt² (the flow's creep_displacement, below), not Δt: at 0.0015 r0 a step the
  # voids are within 1 % of the deficit at Δt 0.02, 0.04 and 0.08 s, and within
  # 2.3 % at half and twice the step (docs/notes.md, 2026-12-24 (afternoon)). With κ
  # held instead, 0.05 r0 a step at 0.02 s broke the cubic lattice into a denser
  # packing (voids +93 % of the deficit).
  dt_max: 0.04
stages:
  # creep flow for the slowly moving melt (Hirata & Anzai 2011): no inertia term.
  # The 2-D section uses the neighbour-distribution surface test against a period-2
  # pressure oscillation; here that test left a thin gap along the mold, 34.7 mm deep,
  # and voids +35 % of the deficit (−3.2 % without it), so this case keeps the
  # density test (README).
  # creep_displacement: κ follows Δt so that the predictor moves the melt 0.0015 r0 a
  # step (κ = 1.9e-4 at 0.04 s). The creep velocity Δt κ g is then 0.075 mm/s, still
  # above the ≈ 0.02 mm/s at which the top sinks as it freezes.
  # neighbour_skin: the melt moves a fraction of a per cent of r0 a step, so the
  # neighbour candidates within reach + 0.3 r0 serve many steps (the same pairs as a
  # fresh search; docs/notes.md, 2026-12-22).
  # preconditioner: the multigrid takes 10.8 CG iterations a solve against IC(0)'s 16.9,
  # to the same 1e-8 (docs/notes.md, 2026-12-24 (night)).
  - flow_step: {creep: true, creep_displacement: 0.0015, collision_distance: 0.8, neighbour_skin: 0.3,
      preconditioner: multigrid}
  # every_steps: the air moves and is re-seeded on the heat's steps only (the air
  # matters to the heat alone)
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.0175, -0.0175, 0.0], max: [0.0175, 0.0175, 0.045]},
      every_steps: 8}
  # neighbour_skin: the same for the heat's pairs (built again when air moves a site).
  # every_steps: the heat is stepped every 8th step, over 0.32 s, in explicit
  # sub-steps within its 9 ms limit on the same pairs: the freezing takes 160 s, and
  # stepping it every step changes the voids by 0.1 % of the deficit and the freezing
  # time by 0.1 s (docs/notes.md).
  - thermal_step: {held: [air], neighbour_skin: 0.3, every_steps: 8}
  - shrinkage_update: {}
output: {every: 5}
checkpoint: {every_time: 60}
