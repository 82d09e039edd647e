# The article's §3.2 (Hirata & Anzai, Mater. Trans. 58 (2017) 932), fast pour, as a
# 2-D vertical section through the axis: pure Al poured at the top centre into a
# cast-iron mold of inner diameter 40 mm and height 80 mm, until fully
# solid. Areas stand for volumes (per unit depth). 3-D case: al_pour_fast_3d.yaml.
#
# The section keeps the 3-D pour's level rise and fill height: in 3-D the inlet of
# 96 mm² at 0.2 m/s fills the 40 mm bore at 15.3 mm/s for 5 s, up to 76.4 mm
# (casting_facts.md §1.2); a 40 mm wide section rises at that rate with an inlet
# 3.06 mm wide (3.06 × 0.2 / 40 = 15.3 mm/s), which gives 76.5 mm after 5 s.
#
# r0 = 2 mm here (4 mm in 3-D): the 3.06 mm inlet is then two particles wide; at
# 4 mm it would be one column of particles, which stacks up exactly on the axis of
# a symmetric 2-D section instead of spreading.
#
# What it must show (issue 5): at least one bridge and a tall cavity split by
# bridges; compared with al_pour_slow_2d.yaml, more internal cavity and a higher top.
name: Al poured fast into cast iron (2-D section)
dimension: 2
r0: 0.002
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
  air:                                            # air at 300 K [M]
    density: 1.161
    conductivity: 0.0263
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
  # (it stands for the convection that renews it): 25.5 W/m²K from the air's own
  # conduction over r0 = 2 mm (natural convection 18 + radiation 6.7 at ε = 0.1,
  # casting_facts.md §5, is 24.7), so no resistance is added
  - {between: [aluminium, air], resistance: 0.0}
  - {between: [iron, air], resistance: 0.02}
regions:
  - name: mold                                    # 20 mm of iron, open at the top
    material: iron
    kind: mold
    temperature: 298.15
    shape: {cylindrical_shell: {base: [0.0, 0.0], radius: 0.02, height: 0.088, thickness: 0.02, open_top: true}}
  - name: air in the empty mold
    material: air
    kind: air
    temperature: 298.15
    shape: {box: {min: [-0.02, 0.0], max: [0.02, 0.088]}}
domain: {min: [-0.045, -0.025], max: [0.045, 0.2]}
time:
  end: 200
  until_solid: true
  dt_max: 0.01
stages:
  # poured at 700 °C: 40 K superheat, the recommended 680–700 °C for surface finish
  # (casting_facts.md §2.4)
  - fill_inflow:
      material: aluminium
      centre: [0.0, 0.084]
      normal: [0.0, -1.0]
      patch: {disk: {area: 0.00306}}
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
  # keeps it; the slow section's bottom froze 5–6 % over n0 at γ 0.01 (voids +13 %
  # of the deficit), 2 % at 0.05, 0.5–1 % at 0.3 (+2.4 %) (README).
  - flow_step: {creep_after: 5.05, gravity_scale: 0.1, collision_distance: 0.8,
      ppe_source: mixed, relaxation: 0.3, corrected_gradient: true, surface_test: neighbour_distribution}
  - air_coupling: {material: air, temperature: 298.15, region: {min: [-0.02, 0.0], max: [0.02, 0.088]}}
  - thermal_step: {held: [air]}
  - shrinkage_update: {}
output: {every: 0.5}
checkpoint: {every_time: 10}
