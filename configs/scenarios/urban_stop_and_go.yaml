# Urban stop-and-go: 15 min of traffic lights and junctions. After a 60 s stationary
# alignment the same 70 s city block is driven 12 times: pull away, 90-degree turns at
# walking pace, stops of 12 s (zero-velocity updates are possible there).
name: urban_stop_and_go
description: city driving with frequent stops and slow right-angle turns
seed: 2
start: {lat_deg: 48.1372, lon_deg: 11.5756, h_m: 560.0, heading_deg: 0.0}
ramp_s: 1.0
roll_from_lateral: -0.07
prologue:
  - {duration_s: 60, label: alignment}
repeat: 12
segments:
  - {duration_s: 6, accel_mps2: 1.8, label: pull away}    # -> 10.8 m/s
  - {duration_s: 12}
  - {duration_s: 5, accel_mps2: -1.2}                     # -> 4.8
  - {duration_s: 6, yaw_rate_dps: 15, label: junction}    # +90 deg at 4.8 m/s
  - {duration_s: 5, accel_mps2: 1.5}                      # -> 12.3
  - {duration_s: 7, pitch_rate_dps: 0.2}                  # over a bridge: up to 1.4 deg,
  - {duration_s: 14, pitch_rate_dps: -0.2}                # down to -1.4 deg,
  - {duration_s: 7, pitch_rate_dps: 0.2}                  # level again at the same height
  - {duration_s: 6, accel_mps2: -2.05, label: red light}  # -> 0
  - {duration_s: 2}
  # each block ends stopped: duration 70 s; heading +90 deg per block
events:
  gps:
    multipath:
      - {t0_s: 400, t1_s: 430, scale: 4.0}
    jumps:
      - {t0_s: 600, t1_s: 610, offset_m: [15.0, -8.0, 3.0]}
    outliers:
      - {t_s: 250, offset_m: [40.0, 0.0, 0.0]}
sensors:
  preset: consumer_mems
  gps: {multipath_rate_per_h: 4, outlier_prob: 0.002}
  odometer: {slip_rate_per_h: 6}
