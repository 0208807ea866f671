# Highway: 20 min at 25-33 m/s after a 120 s alignment: on-ramp, long straights, lane
# changes, sweeping curves, a gentle climb, a slowdown and the exit.
name: highway
description: motorway drive with lane changes and long curves
seed: 3
start: {lat_deg: 45.0, lon_deg: 7.6, h_m: 250.0, heading_deg: 80.0}
ramp_s: 3.0
roll_from_lateral: -0.07
segments:
  - {duration_s: 120, label: alignment}
  - {duration_s: 10, accel_mps2: 1.2, label: on-ramp}      # -> 12 m/s
  - {duration_s: 20, yaw_rate_dps: 4.5}                     # ramp curve +90 deg
  - {duration_s: 12, accel_mps2: 1.5, label: merge}         # -> 30 m/s
  - {duration_s: 120, label: straight}
  - {duration_s: 3, yaw_rate_dps: 1.5, label: lane change}
  - {duration_s: 3, yaw_rate_dps: -1.5}
  - {duration_s: 90}
  - {duration_s: 60, yaw_rate_dps: 0.75, label: curve}      # +45 deg at 30 m/s
  - {duration_s: 60, pitch_rate_dps: 0.02}                  # climb 1.2 deg
  - {duration_s: 60, pitch_rate_dps: -0.02}
  - {duration_s: 3, yaw_rate_dps: -1.5, label: lane change}
  - {duration_s: 3, yaw_rate_dps: 1.5}
  - {duration_s: 10, accel_mps2: 0.3}                       # -> 33 m/s
  - {duration_s: 180}
  - {duration_s: 90, yaw_rate_dps: -0.5}                    # -45 deg
  - {duration_s: 20, accel_mps2: -0.4, label: traffic}      # -> 25 m/s
  - {duration_s: 120}
  - {duration_s: 20, accel_mps2: 0.4}                       # -> 33 m/s
  - {duration_s: 90}
  - {duration_s: 15, accel_mps2: -1.4, label: exit}         # -> 12 m/s
  - {duration_s: 20, yaw_rate_dps: -4.5}                    # exit ramp -90 deg
  - {duration_s: 8, accel_mps2: -1.5}                       # -> 0
  - {duration_s: 63, label: parked}
events:
  gps:
    outages:
      - [700, 730]                                          # a tunnel: no fixes at all
sensors:
  preset: tactical
