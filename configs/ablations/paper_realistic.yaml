# The paper drive on the realistic sensor world, beside the ideal bound, with an honest protocol.
#
# The shipped paper_adaptive.yaml (paper sensors, Tables I-II) on two worlds:
#   realistic   -- sensors.world: realistic: correlated GNSS position error and multipath bursts,
#                  residual magnetometer iron and declination error, IMU mounting misalignment,
#                  vibration and dropouts, odometer slip and lever arm (docs/simulator.md);
#   ideal bound -- sensors.world: ideal, the errors of the datasheets only (the Table III world).
# Seeds 1-20 are the tune split (anything chosen is chosen there), seeds 21-40 the score split
# (the figures reported in docs/results.md). Paired differences are against `realistic`.
#
#   fusionkit ablate configs/ablations/paper_realistic.yaml --out runs/paper_realistic
name: paper_realistic
description: >-
  Paper drive, shipped paper_adaptive config: realistic sensor world against the ideal bound;
  tune split seeds 1-20, score split seeds 21-40.
base: ../paper_adaptive.yaml
set:
  - "outages=[[285, 305], [418, 438]]"
splits:
  tune: {seeds: 1-20}
  score: {seeds: 21-40}
baseline: realistic
variants:
  - label: realistic
    set: [sensors.world=realistic]
  - label: ideal bound
    set: [sensors.world=ideal]
