# Which realistic-world error costs what: the paper drive (shipped paper_adaptive.yaml) on the
# ideal bound with one group of realistic errors added at a time, and all of them
# (sensors.world: realistic). A diagnostic on the tune split (seeds 1-10): it chooses nothing and
# is not a reported score; the score split is configs/ablations/paper_realistic.yaml's.
#
#   fusionkit ablate configs/ablations/paper_realistic_sources.yaml --out runs/paper_realistic_sources
name: paper_realistic_sources
description: >-
  Paper drive, paper_adaptive: the ideal bound plus one realistic error group at a time
  (docs/sensors.md, "The realistic world"); tune split seeds 1-10 (diagnostic).
base: ../paper_adaptive.yaml
set:
  - "outages=[[285, 305], [418, 438]]"
splits:
  tune: {seeds: 1-10}
baseline: ideal bound
variants:
  - label: ideal bound
  - label: GNSS correlated 30 s + white
    set: [sensors.gps.pos_corr_time_s=30, sensors.gps.pos_white_std_m=0.5]
  - label: GNSS multipath bursts
    set: [sensors.gps.multipath_rate_per_h=12, sensors.gps.multipath_duration_s=8, sensors.gps.multipath_scale=3]
  - label: magnetometer iron + declination
    set: [sensors.magnetometer.hard_iron_std_uT=1.0, sensors.magnetometer.soft_iron_std=0.01,
          sensors.magnetometer.declination_error_std_deg=0.4]
  - label: IMU mounting 0.3 deg
    set: [sensors.imu.mounting_misalign_deg=0.3]
  - label: IMU vibration + dropouts
    set: [sensors.imu.vib_acc_mps2=0.05, sensors.imu.vib_gyro_deg_per_s=0.03, sensors.imu.dropout_rate_per_h=30]
  - label: odometer slip + lever arm
    set: [sensors.odometer.slip_per_mps2=0.005, sensors.odometer.slip_rate_per_h=4,
          sensors.odometer.slip_duration_s=1.5, sensors.odometer.slip_std=0.05,
          "sensors.odometer.lever_arm_m=[-1.3, 0, 0.35]"]
  - label: all (realistic world)
    set: [sensors.world=realistic]
