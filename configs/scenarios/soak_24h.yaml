# Soak test: 24 hours (86 400 s) in constant memory. A 240 s alignment, then a 1795 s
# loop (suburb, highway, town, a parked stop) driven 48 times.
# `fusionkit simulate` writes it block by block (~1 GB of imu.csv at 100 Hz).
name: soak_24h
description: 24-hour drive for memory, drift and numerical soak tests
seed: 5
start: {lat_deg: 52.52, lon_deg: 13.405, h_m: 40.0, heading_deg: 90.0}
ramp_s: 2.0
roll_from_lateral: -0.07
prologue:
  - {duration_s: 240, label: alignment}
repeat: 48
segments:
  - {duration_s: 10, accel_mps2: 1.4}                       # -> 14 m/s
  - {duration_s: 120}
  - {duration_s: 9, yaw_rate_dps: 10}                       # +90 deg
  - {duration_s: 12, accel_mps2: 1.5}                       # -> 32 m/s
  - {duration_s: 600, yaw_rate_dps: 0.15}                   # +90 deg, highway
  - {duration_s: 100, pitch_rate_dps: 0.01}                 # over a hill: up to 1 deg,
  - {duration_s: 200, pitch_rate_dps: -0.01}                # down to -1 deg,
  - {duration_s: 100, pitch_rate_dps: 0.01}                 # level at the same height
  - {duration_s: 15, accel_mps2: -1.2}                      # -> 14
  - {duration_s: 300, yaw_rate_dps: 0.3}                    # +90 deg
  - {duration_s: 9, yaw_rate_dps: 10}                       # +90 deg: one full turn per loop
  - {duration_s: 200}
  - {duration_s: 10, accel_mps2: -1.4}                      # -> 0
  - {duration_s: 110, label: parked}
  # loop: 1795 s; 240 + 48 * 1795 = 86 400 s
sensors:
  preset: paper
