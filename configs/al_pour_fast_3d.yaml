# The article's §3.2 (Hirata & Anzai, Mater. Trans. 58 (2017) 932), fast pour: pure Al
# poured through an inlet of 96 mm² at the top centre (0.2 m/s for 5 s) into a
# cast-iron mold of inner diameter 40 mm and height 80 mm, r0 = 4 mm, until fully
# solid: 96.0 cm³ poured, fill height 76.4 mm (casting_facts.md §1.2). The 2-D
# section is al_pour_fast_2d.yaml, where the material choices are explained.
name: Al poured fast into cast iron (3-D)
dimension: 3
r0: 0.004
kernel: {weight: mps, re_pnd: 2.1, re_laplacian: 2.1}
materials:
  aluminium:
    # Hirata's densities (casting_facts.md §2.2, from the 2014 review article)
    density: {liquid: 2500, solid: 2700}
    # near T_m: solid ≈ 211 [M], liquid ≈ 91 [M] (casting_facts.md §2.2, §4.3)
    conductivity: {liquid: 91, solid: 211}
    specific_heat: {liquid: 1180, solid: 1100}   # §4.3 property set [M]
    latent_heat: 397000                           # 396–397 kJ/kg [S]
    solidus: 933.47                               # 660.32 °C [S]
    liquidus: 933.47
    viscosity: 1.3e-3                             # Assael 2006 at T_m [M]; 1.0–1.4 recommended [S]
  iron:                                           # grey cast iron (casting_facts.md §2.3) [M]
    density: 7200
    conductivity: 50
    specific_heat: 500
  air:                                            # air at 300 K [M], but its conductivity
    density: 1.161
    # An effective value: the held air stands for the convection and radiation that
    # carry the heat away, and its conduction over r0 sets the free surface's
    # coefficient. With air's own 0.0263 W/m K that is only 12.2 W/m²K at r0 = 4 mm
    # (half of the 2-D sections' at r0 = 2 mm); 0.054 gives 25.0 W/m²K, natural
    # convection 18 + radiation 6.7 at ε = 0.1 (casting_facts.md §5). Measured by the
    # test `every_case_top_loses_its_free_surface_coefficient`.
    conductivity: 0.054
    specific_heat: 1007
interfaces:
  # metal–mold IHTC 1135 W/m²K, SOLIDCast's suggestion for permanent molds
  # (casting_facts.md §4.5, §5: 500–2000 typical): with the mold at 25 °C §4.5
  # estimates 17–19 s to freeze (the 3-D fast pour takes 25 s), so the 5 s pour fills
  # before it freezes and the 20 s pour freezes while it fills, as in the article.
  # The fast section's bridge over its last liquid depends on it (docs/notes.md,
  # 2026-12-24 (late))
  - {between: [aluminium, iron], resistance: 8.81e-4}
  # free surface ≈ 20–40 W/m²K (casting_facts.md §5); air held at room temperature
  # (it stands for the convection that renews it): 25.0 W/m²K from the air's
  # effective conduction over r0 = 4 mm (above), so no resistance is added
  - {between: [aluminium, air], resistance: 0.0}
  - {between: [iron, air], resistance: 0.02}
regions:
  - name: mold                                    # 20 mm of iron, open at the top
    material: iron
    kind: mold
    temperature: 298.15
    shape: {cylindrical_shell: {base: [0.0, 0.0, 0.0], radius: 0.02, height: 0.088, thickness: 0.02, open_top: true}}
  - name: air in the empty mold
    material: air
    kind: air
    temperature: 298.15
    shape: {cylinder: {base: [0.0, 0.0, 0.0], radius: 0.02, height: 0.088}}
domain: {min: [-0.045, -0.045, -0.025], max: [0.045, 0.045, 0.2]}
time:
  end: 200
  until_solid: true
  dt_max: 0.01
stages:
  # poured at 700 °C: 40 K superheat, the recommended 680–700 °C for surface finish
  # (casting_facts.md §2.4)
  - fill_inflow:
      material: aluminium
      centre: [0.0, 0.0, 0.084]
      normal: [0.0, 0.0, -1.0]
      patch: {disk: {area: 96.0e-6}}
      velocity: 0.2
      temperature: 973.15
      start: 0.0
      end: 5.0
      nozzle: 0
  # the pour with inertia; once it has ended and the melt settles, creep flow
  # (Hirata & Anzai 2011) with a gravity adjustment coefficient for a larger Δt.
  # The splashing pour needs the mixed PPE source (Tanaka & Masunaga 2010), the
  # corrected pressure gradient (Khayyer & Gotoh 2011) and the neighbour-distribution
  # surface test: with the plain PND source and gradient, or with a particle inside
  # the pool taken for free surface, the pool blows up before the pour ends (README).
  # The creep flow takes the number-density source (`creep_source`, pnd by default):
  # with the mixed one the creeping melt's density error grows to ~1/γ times what a
  # step adds, and the bottom froze 6–12 % over n0 (README).
  # γ of the mixed source 0.3, not 0.01: the pool's number-density error settles at
  # ~1/γ times what a step adds there too, and metal that freezes while it is poured
  # keeps it (the slow pour's bottom froze 14–23 % over n0 at γ 0.01, voids +97 %
  # of the deficit; 1–2.5 % at 0.3; 0.5 blows up the 2-D sections). κ = 0.025, a
  # quarter of the 2-D sections': as in the Sn cylinder, the creep predictor's step
  # Δt² κ g (0.025 r0 at κ 0.1) packs the 3-D melt tighter than its lattice at the
  # same number density (README).
  - flow_step: {creep_after: 5.05, gravity_scale: 0.025, collision_distance: 0.8,
      ppe_source: mixed, relaxation: 0.3, corrected_gradient: true, surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.02, -0.02, 0.0], max: [0.02, 0.02, 0.088]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 0.5}
checkpoint: {every_time: 10}
