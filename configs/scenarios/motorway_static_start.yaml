# The reference for motorway_moving_start.yaml: the same motorway motion, preceded by a 60 s
# standstill (static alignment) and a 20 s acceleration to 25 m/s. Its motion from t = 80 s is
# that of motorway_moving_start.yaml from t = 0.
name: motorway_static_start
description: the motorway_moving_start motion after a static start (60 s at rest, 20 s to 25 m/s)
seed: 11
start: {lat_deg: 45.0, lon_deg: 7.6, h_m: 250.0, heading_deg: 80.0}
ramp_s: 3.0
roll_from_lateral: -0.07
segments:
  - {duration_s: 60, label: alignment}
  - {duration_s: 20, accel_mps2: 1.25, label: on-ramp}   # -> 25 m/s
  - {duration_s: 20, label: straight}
  - {duration_s: 3, yaw_rate_dps: 1.5, label: lane change}
  - {duration_s: 3, yaw_rate_dps: -1.5}
  - {duration_s: 10}
  - {duration_s: 30, yaw_rate_dps: 1.0, label: curve}
  - {duration_s: 10, accel_mps2: -0.5, label: traffic}
  - {duration_s: 20}
  - {duration_s: 3, yaw_rate_dps: -1.5, label: lane change}
  - {duration_s: 3, yaw_rate_dps: 1.5}
  - {duration_s: 10, accel_mps2: 0.5}
  - {duration_s: 30, yaw_rate_dps: -0.8}
  - {duration_s: 38}
sensors:
  preset: tactical
