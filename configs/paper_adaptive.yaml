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
    # nominal gains = Table III's (k1 20.5e-3 1/s, k2 10.35e-6 1/m) while GPS is present or the vehicle
    # cruises; raised to w0 = 0.06 rad/s, xi = 0.93 (k1 = 2 xi w0, k2 = w0^2 / g, eq. 8) when GPS is lost
    # while manoeuvring. The raised value comes from the ablation in docs/results.md.
    name: maneuver_adaptive
    params: {maneuver_k1_per_s: 0.1116, maneuver_k2_per_m: 3.67e-4}
  aiding:
    gps: {name: gps}
    odometer: {name: odometer, params: {role: damping}}
    zupt: {name: zupt}
    magnetometer: {name: magnetometer}
filter:
  gate_probability: 0.9999
  feedback: reset
  propagation_hz: 1.0
