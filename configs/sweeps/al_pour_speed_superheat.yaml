# A design study: the fast Al pour (2-D section) at two pour speeds and two pour
# temperatures, four points. `mpscast sweep configs/sweeps/al_pour_speed_superheat.yaml
# --jobs 2` runs them here two at a time (one thread each on two cores) and writes
# runs/al_pour_speed_superheat/sweep.csv; `--scheduler slurm` writes and submits a
# job array instead (`--dry-run` to write it only).
base: ../al_pour_fast_2d.yaml      # relative to this file
# every point: a shorter run (the pour is 5 s; the section freezes by ≈ 60 s)
set:
  time.end: 30
grid:
  # inlet speed, m/s (0.2: the article's fast pour)
  stages[0].fill_inflow.velocity: [0.2, 0.3]
  # pour temperature, K (700 °C and 750 °C: 40 and 90 K superheat)
  stages[0].fill_inflow.temperature: [973.15, 1023.15]
