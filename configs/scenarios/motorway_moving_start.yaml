# Motorway, recording begun at speed: the car is at 25 m/s from the first sample (a logger
# switched on while driving). 3 min: a straight, lane changes, a long curve, a slowdown and
# an acceleration. No standstill anywhere, so no static alignment is possible.
name: motorway_moving_start
description: motorway drive that begins at 25 m/s (moving-start alignment)
seed: 11
start: {lat_deg: 45.0, lon_deg: 7.6, h_m: 250.0, heading_deg: 80.0, speed_mps: 25.0}
ramp_s: 3.0
roll_from_lateral: -0.07
segments:
  - {duration_s: 20, label: straight}
  - {duration_s: 3, yaw_rate_dps: 1.5, label: lane change}
  - {duration_s: 3, yaw_rate_dps: -1.5}
  - {duration_s: 10}
  - {duration_s: 30, yaw_rate_dps: 1.0, label: curve}     # +30 deg at 25 m/s
  - {duration_s: 10, accel_mps2: -0.5, label: traffic}    # -> 20 m/s
  - {duration_s: 20}
  - {duration_s: 3, yaw_rate_dps: -1.5, label: lane change}
  - {duration_s: 3, yaw_rate_dps: 1.5}
  - {duration_s: 10, accel_mps2: 0.5}                     # -> 25 m/s
  - {duration_s: 30, yaw_rate_dps: -0.8}
  - {duration_s: 38}
sensors:
  preset: tactical
