# The paper's test drive (Stancic & Graovac, section VI), as far as the paper describes it:
# 9.5 min in all, 180 s stationary alignment, then 6.5 min of navigation through town with
# variable speed and turns; manoeuvring (braking, a left turn, hard acceleration, an S-bend)
# over 285-305 s, a straight at near-constant speed over 418-438 s, only 2 satellites over
# 320-340 s. Body specific forces stay within about +-2.5 m/s^2 in x and y (the range of
# Fig. 8 as described; the figure itself is not available, see docs/simulator.md).
# Check-point CP-4 (the start) is placed in Belgrade, the authors' city.
#
# With the default ramps (raised cosine, 1.5 s) a segment changes speed by exactly
# accel_mps2 * duration_s and heading by yaw_rate_dps * duration_s.
name: paper_drive
description: 9.5 min Belgrade test drive modelled on the paper's section VI
seed: 1
start: {lat_deg: 44.8125, lon_deg: 20.4612, h_m: 117.0, heading_deg: 35.0}
ramp_s: 1.5
roll_from_lateral: -0.07          # body roll ~4 deg per g of lateral acceleration, outward
segments:
  - {duration_s: 180, label: alignment}                                  # 0-180 stationary
  - {duration_s: 8, accel_mps2: 1.5, label: pull away}                  # -> 12 m/s
  - {duration_s: 14, pitch_rate_dps: 0.1}                                # climb to 1.4 deg
  - {duration_s: 9, yaw_rate_dps: 10, accel_mps2: -0.4, label: right turn}  # +90 deg, -> 8.4 m/s
  - {duration_s: 6, accel_mps2: 1.2}                                     # -> 15.6 m/s
  - {duration_s: 12}
  - {duration_s: 10, yaw_rate_dps: -3, accel_mps2: -0.36}                # easy left bend, -> 12
  - {duration_s: 16, pitch_rate_dps: -0.175}                             # over the crest, -1.4 deg
  - {duration_s: 8, yaw_rate_dps: 6, pitch_rate_dps: 0.175}              # right bend +48 deg, level
  - {duration_s: 17, accel_mps2: 0.1}                                    # -> 13.7 m/s, t = 280
  # --- manoeuvring window 285-305 ---
  - {duration_s: 3.5, label: approach}                                   # 280-283.5
  - {duration_s: 4, accel_mps2: -2.4, label: brake}                      # -> 4.1 m/s
  - {duration_s: 6, yaw_rate_dps: -15, accel_mps2: 0.5, label: left turn}  # -90 deg, -> 7.1
  - {duration_s: 5, accel_mps2: 2.0, label: accelerate}                  # -> 17.1 m/s
  - {duration_s: 5, yaw_rate_dps: 8, accel_mps2: -1.0, label: S-bend}    # +40 deg, -> 12.1
  - {duration_s: 5, yaw_rate_dps: -8, accel_mps2: 0.5}                   # -40 deg, -> 14.6, t = 308.5
  # --- reduced satellites 320-340 (GPS event below) ---
  - {duration_s: 10}
  - {duration_s: 6, accel_mps2: -1.1}                                    # -> 8.0
  - {duration_s: 9, yaw_rate_dps: 10}                                    # +90 deg
  - {duration_s: 8, accel_mps2: 0.9, pitch_rate_dps: 0.15}               # -> 15.2, up 1.2 deg
  - {duration_s: 12, pitch_rate_dps: -0.1}                               # level again by 353.5 s
  - {duration_s: 10, yaw_rate_dps: 4.5, accel_mps2: -0.32}               # +45 deg, -> 12.0
  - {duration_s: 10, yaw_rate_dps: -4.5}                                 # -45 deg
  - {duration_s: 6, accel_mps2: -1.5}                                    # -> 3.0 (junction)
  - {duration_s: 4}
  - {duration_s: 6, yaw_rate_dps: 15, accel_mps2: 0.5}                   # +90 deg, -> 6.0
  - {duration_s: 7, accel_mps2: 1.3}                                     # -> 15.1, t = 396.5
  - {duration_s: 8, yaw_rate_dps: -2.5}                                  # settle, -20 deg
  - {duration_s: 8, yaw_rate_dps: 2.5}                                   # +20 deg, t = 412.5
  # --- near-constant velocity 418-438 ---
  - {duration_s: 31.5, label: straight}                                  # 412.5-444 s at 15.1 m/s
  - {duration_s: 6, accel_mps2: -1.2}                                    # -> 7.9
  - {duration_s: 9, yaw_rate_dps: -10}                                   # -90 deg
  - {duration_s: 7, accel_mps2: 1.0}                                     # -> 14.9
  - {duration_s: 20, pitch_rate_dps: 0.1}                                # up 2 deg
  - {duration_s: 20, pitch_rate_dps: -0.1, yaw_rate_dps: 1.5}            # level, +30 deg
  - {duration_s: 8, accel_mps2: -0.75}                                   # -> 8.9
  - {duration_s: 9, yaw_rate_dps: 10}                                    # +90 deg
  - {duration_s: 12, accel_mps2: 0.5}                                    # -> 14.9, t = 535
  - {duration_s: 15}
  - {duration_s: 10, accel_mps2: -1.49, label: stop}                     # -> 0 at 560
  - {duration_s: 10, label: standstill}                                  # 560-570
events:
  gps:
    reduced_sats:
      - {t0_s: 320, t1_s: 340, sats: 2}
sensors:
  preset: paper
