# The ideal bound: the paper drive with the datasheet errors only (sensors.world: ideal), the world
# Table III is reproduced on (configs/ablations/paper_table3.yaml). No installation or environment
# error: white GNSS noise, no magnetometer iron, the IMU aligned with the car body. Every figure it
# gives is a best case; the realistic world is configs/ablations/paper_realistic.yaml.
#
#   fusionkit ablate configs/ablations/paper_ideal_bound.yaml --out runs/paper_ideal_bound
name: paper_ideal_bound
description: >-
  Ideal bound: paper drive, datasheet errors only (sensors.world: ideal); damping variants of the
  shipped config; tune split seeds 1-20, score split seeds 21-40.
base: ../paper_adaptive.yaml
set:
  - "outages=[[285, 305], [418, 438]]"
  - sensors.world=ideal
splits:
  tune: {seeds: 1-20}
  score: {seeds: 21-40}
baseline: adaptive
variants:
  - label: adaptive
  - label: fixed w0=0.15
    set:
      - {pipeline.damping: {name: fixed, params: {k1_per_s: 0.279, k2_per_m: 2.294e-3}}}
  - label: undamped
    set: [pipeline.damping.name=none]
