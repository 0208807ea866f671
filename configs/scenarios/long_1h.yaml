# One hour: a 180 s alignment, then a 570 s mixed town/suburb loop driven six times
# (it ends where its speed, pitch and roll started; the heading turns +90 deg per loop).
name: long_1h
description: one-hour mixed drive for longer-run statistics
seed: 4
start: {lat_deg: 44.8125, lon_deg: 20.4612, h_m: 117.0, heading_deg: 0.0}
ramp_s: 1.5
roll_from_lateral: -0.07
prologue:
  - {duration_s: 180, label: alignment}
repeat: 6
segments:
  - {duration_s: 10, accel_mps2: 1.5}                       # -> 15 m/s
  - {duration_s: 60}
  - {duration_s: 9, yaw_rate_dps: 10, accel_mps2: -0.5}     # +90 deg, -> 10.5
  - {duration_s: 10, accel_mps2: 1.2}                       # -> 22.5
  - {duration_s: 60, pitch_rate_dps: 0.02}                  # over a hill: up 1.2 deg,
  - {duration_s: 120, pitch_rate_dps: -0.02, yaw_rate_dps: 0.5}   # down, +60 deg,
  - {duration_s: 60, pitch_rate_dps: 0.02}                  # level at the same height
  - {duration_s: 60, yaw_rate_dps: -1.0}                    # -60 deg
  - {duration_s: 15, accel_mps2: -1.0}                      # -> 7.5
  - {duration_s: 6, yaw_rate_dps: -15}                      # -90 deg
  - {duration_s: 6, yaw_rate_dps: 15}                       # +90 deg
  - {duration_s: 84}
  - {duration_s: 10, accel_mps2: -0.75}                     # -> 0
  - {duration_s: 60, label: parked}
sensors:
  preset: paper
