# The paper's scheme (Stancic & Graovac, section IV): modified cascaded INS/GPS integration with a
# 15-state EKF (eq. 9), GPS position and velocity, odometer-driven damping in PREDICTION, and
# manoeuvre-adaptive damping gains (nominal while GPS is present, raised when GPS is lost while the
# vehicle manoeuvres). Runs on the simulated paper drive with the paper's sensors (Tables I, II).
description: paper scheme, manoeuvre-adaptive damping, simulated paper drive
seed: 1
inputs:
  simulate:
    scenario: scenarios/paper_drive.yaml
sensors:
  preset: paper
outages: [[285, 305], [418, 438]]
pipeline:
  imu_model: {name: spec}
  mechanization: {name: stancic_dual_rate, params: {coning_order: 4, low_rate_ratio: 4}}
  error_model: {name: stancic15, params: {frame: body}}
  alignment:
    name: two_stage
    params: {coarse_s: 60, fine_s: 120, heading: magnetometer}
  damping:
    # eq. 8 gains k1 = 2 xi w0, k2 = w0^2 / g with xi = 0.93: w0 = 0.06 rad/s while GPS is present or the
    # vehicle cruises, raised to w0 = 0.15 rad/s when GPS is lost while it manoeuvres (Table III's
    # w0 = 0.011 rad/s barely acts within a 20 s outage). The values come from the ablation in
    # docs/results-navigator.md; configs/paper_k2_*.yaml keep Table III's gains.
    name: maneuver_adaptive
    params:
      nominal_k1_per_s: 0.1116
      nominal_k2_per_m: 3.67e-4
      maneuver_k1_per_s: 0.279
      maneuver_k2_per_m: 2.294e-3
  aiding:
    gps: {name: gps}
    odometer: {name: odometer, params: {role: damping, rate_hz: 10}}
    zupt: {name: zupt}
    magnetometer: {name: magnetometer}
filter:
  gate_probability: 0.9999
  feedback: reset
  propagation_hz: 1.0
