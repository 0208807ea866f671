# Table III of Stancic & Graovac (section VI), reproduced on the simulated paper drive.
#
# The paper: N/E position and velocity RMS errors over two 20 s GPS outages, [285, 305] s
# (manoeuvring) and [418, 438] s (near-constant velocity), for k1 = 20.5 and k2 = 12.35 / 10.35.
# Read as k1 in 1e-3 1/s and k2 in 1e-6 1/m (docs/paper-errata.md, item 13):
# k1 = 0.0205 1/s, k2 = 12.35e-6 / 10.35e-6 1/m (w0 = 11.0 / 10.1 mrad/s, xi = 0.93 / 1.02).
# Both outages are in every run and scored separately (window 0 and 1) and pooled.
# Plus the variants the paper discusses: undamped, fixed, manoeuvre-adaptive, and the
# odometer (the PREDICTION damping signal) off or used as an EKF measurement instead.
# 10 variants x 20 paired seeds = 200 runs.
#
#   fusionkit ablate configs/ablations/paper_table3.yaml --out runs/table3
#   fusionkit ablate configs/ablations/paper_table3.yaml --out runs/table3 --backend dask
name: paper_table3
description: >-
  Table III (Stancic & Graovac): outage RMS errors for two k2 values, plus undamped, fixed,
  manoeuvre-adaptive and odometer variants; simulated paper drive, 20 paired seeds.
base: ../paper_adaptive.yaml
set:
  - "outages=[[285, 305], [418, 438]]"
seeds: {start: 1, count: 20}
variants:
  - label: fixed k2=12.35e-6
    set:
      - {pipeline.damping: {name: fixed, params: {k1_per_s: 0.0205, k2_per_m: 12.35e-6}}}
  - label: fixed k2=10.35e-6
    set:
      - {pipeline.damping: {name: fixed, params: {k1_per_s: 0.0205, k2_per_m: 10.35e-6}}}
  - label: undamped
    set: [pipeline.damping.name=none]
  - label: adaptive
  - label: adaptive odometer=update
    set: [pipeline.aiding.odometer.params.role=update]
  - label: adaptive no odometer
    base: ../paper_no_odometer.yaml
  - label: conventional loosely coupled (undamped.yaml)
    base: ../undamped.yaml
  - label: adaptive with Table III gains only
    set:
      - pipeline.damping.params.nominal_k1_per_s=0.0205
      - pipeline.damping.params.nominal_k2_per_m=10.35e-6
      - pipeline.damping.params.maneuver_k1_per_s=0.0205
      - pipeline.damping.params.maneuver_k2_per_m=12.35e-6
  - label: fixed w0=0.06
    set:
      - {pipeline.damping: {name: fixed, params: {k1_per_s: 0.1116, k2_per_m: 3.67e-4}}}
  - label: scheduled
    set: [pipeline.damping.name=scheduled]
