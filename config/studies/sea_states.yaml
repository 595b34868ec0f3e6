# rths study config/studies/sea_states.yaml --out runs/study_sea_states
# Sea states at full scale (JONSWAP Hs x Tp) in two water depths, three wave seeds each:
# 3 x 3 x 2 x 3 = 54 engine runs of 30 s lab time (about 104 s full scale) each.
description: Tether loads over Hs, Tp and water depth, the default rig, three seeds
fixed:
  clock.duration: 30.0          # lab time per point [s]
grid:
  sea.hs: [0.5, 1.0, 1.5]       # significant wave height, full scale [m]
  sea.tp: [6.0, 8.0, 10.0]      # peak period, full scale [s]
  line.water_depth: [100.0, 200.0]  # anchor depth, the line regenerated for it [m]
seeds: [1, 2, 3]
analysis:
  discard: 5.0                  # the wave ramp (wec_body.waves.ramp_time) [s lab]
plots:
  heatmaps:
    - {metric: tension_max_full, x: sea.tp, y: sea.hs}
    - {metric: tension_std_full, x: sea.tp, y: sea.hs}
    - {metric: heave_std_full, x: sea.tp, y: sea.hs}
    - {metric: tension_max_full, x: line.water_depth, y: sea.hs}
  seeds:
    - {metric: tension_max_full, x: sea.hs}
    - {metric: force_j2_true, x: sea.hs}
