# Forward against smoothed (RTS) on the simulated paper drive: the max horizontal error per 20 s
# outage, [285, 305] s (manoeuvring) and [418, 438] s (constant velocity), forward ("max_h_m") and
# smoothed ("smoothed.max_h_m") from the same runs. Seeds 101-120 (no test or tuning uses them; the
# smoother has no tuned parameter). Worlds: the paper sensors with white GNSS noise (the simulator's
# default), and with a Gauss-Markov GNSS position error of 30 s correlation time
# (sensors.gps.pos_corr_time_s), which the filter does not model. 4 variants x 20 seeds = 80 runs.
#
#   fusionkit ablate configs/ablations/paper_rts.yaml --out runs/paper_rts
name: paper_rts
description: >-
  RTS smoother against the forward pass on the simulated paper drive: adaptive and undamped, white
  and time-correlated GNSS errors; 20 paired seeds.
base: ../paper_adaptive_rts.yaml
set:
  - "outages=[[285, 305], [418, 438]]"
  - output.states=false
seeds: {start: 101, count: 20}
variants:
  - label: adaptive
  - label: undamped
    set: [pipeline.damping.name=none]
  - label: adaptive, GNSS correlated 30 s
    set: [sensors.gps.pos_corr_time_s=30]
  - label: undamped, GNSS correlated 30 s
    set: [pipeline.damping.name=none, sensors.gps.pos_corr_time_s=30]
summary:
  window_metrics: [max_h_m, smoothed.max_h_m, end_h_m, smoothed.end_h_m, rms_n_m, smoothed.rms_n_m, rms_e_m, smoothed.rms_e_m]
  run_metrics: [rms_h_m, smoothed.rms_h_m]
