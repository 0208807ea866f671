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
    name: maneuver_adaptive
  aiding:
    gps: {name: gps}
    odometer: {name: odometer, params: {role: damping}}
    zupt: {name: zupt}
    magnetometer: {name: magnetometer}
filter:
  gate_probability: 0.9999
  feedback: reset
  propagation_hz: 1.0
