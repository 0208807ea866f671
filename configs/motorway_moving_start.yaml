# A simulated motorway recording that begins at 25 m/s (configs/scenarios/motorway_moving_start.yaml):
# tactical-grade IMU, 1 Hz GNSS position and velocity, 10 Hz odometer damping, no standstill.
# `auto` sees the GNSS speed at the start and aligns in motion (docs/alignment.md).
# One 15 s GNSS outage 30 s after the start; motorway_static_start.yaml has the same outage
# over the same motion after a static start.
description: motorway start at 25 m/s, in-motion alignment, one 15 s outage at 30 s
seed: 1
inputs:
  simulate:
    scenario: scenarios/motorway_moving_start.yaml
sensors:
  preset: tactical
outages: [[30, 45]]
pipeline:
  imu_model: {name: spec}
  mechanization: {name: stancic_dual_rate}
  error_model: {name: stancic15, params: {frame: body}}
  alignment: {name: auto}
  damping: {name: maneuver_adaptive}
  aiding:
    gps: {name: gps}
    odometer: {name: odometer, params: {role: damping}}
filter:
  gate_probability: 0.9999
  feedback: reset
