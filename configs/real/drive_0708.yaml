# drive_0708, the full real-data setup: consumer MEMS IMU (TDK ICM-45686) + RTK GNSS on a car
# (data/drive_0708/README.md). Every number below is explained in docs/real-data.md; in short:
#   - timing: the IMU counter is timed by a least-squares fit of the .tag file (tag_method: fit;
#     the default `span` stretches the IMU clock by ~290 ppm) and shifted by -0.25 s, the offset
#     that makes the INS agree best with the RTK *positions* (GPS NIS minimum, no outages).
#     The data set's -0.125 s matched the GNSS *velocities*, which lag the positions by 0.126 s
#     in this .pos file; fusionkit's gps source has no separate velocity latency, so only the
#     positions are used (use_velocity: false).
#   - GNSS R: the file's per-epoch std (RTKLIB: 1 cm when fixed) times 3, floored at 3 cm.
#   - IMU Q: the README's datasheet figures (sensors.imu) times 300 (imu_model noise_scale): the
#     running engine and the road shake the sensor (Allan deviation at idle 8-10x the datasheet's
#     ARW on x/y; bumps while driving); 300 makes the first fix after each outage consistent
#     (median NIS ~1) on a validation protocol disjoint from the scored windows.
#   - alignment: auto (it finds the car at rest): no magnetometer, 10 s levelling + 22 s stationary
#     FINE (the car stands for ~38 s), heading from the GNSS course once the car moves. In motion
#     (a cut that starts while driving), the velocity from differenced RTK positions (the file's
#     velocities lag).
#   - ZUPT at standstill (thresholds from this car's idle vibration), NHC (car, 5 cm/s: NHC NIS ~0.8).
#   - scoring: the drive_0708 protocol of docs/real-data.md (15 s outages, 30 s of GNSS between), against
#     the withheld RTK-fixed (Q=1) epochs.
description: drive_0708 real car drive, full setup (adaptive damping, ZUPT, NHC), 15 s outages
seed: 0
inputs:
  imu:
    path: ../../data/drive_0708/imu_1934.csv
    format: rtklib_imu
    tag_method: fit
    mounting_rpy_deg: [[180, 0, 180], [0, 0, 5.35], [0, -6.79, 0]]
    time_offset_s: -0.25
  gps:
    path: ../../data/drive_0708/gnss_1934_sf.pos
    format: rtklib_pos
    lever_arm_m: [0.0, -0.05, 0.0]
sensors:
  imu:
    # README noise figures, converted: gyro 0.0038 deg/s/sqrt(Hz) * 60 = 0.228 deg/sqrt(h);
    # accelerometer 70 ug/sqrt(Hz) = 6.86e-4 m/s^2/sqrt(Hz) * 60 = 0.0412 m/s/sqrt(h);
    # gyro bias PSD 3.8e-5 deg/s^2/sqrt(Hz) = 0.137 deg/h/sqrt(s) * 60 = 8.2 deg/h/sqrt(h);
    # accelerometer bias PSD 7 ug/sqrt(Hz) = 7e-3 mg/sqrt(s) * 60 = 0.42 mg/sqrt(h).
    rate_hz: 100
    arw_deg_per_sqrt_h: 0.228
    vrw_mps_per_sqrt_h: 0.0412
    gyro_rw_deg_per_h_per_sqrt_h: 8.2
    acc_rw_mg_per_sqrt_h: 0.42
    # turn-on residuals after the stationary gyro calibration (consumer part; the README gives
    # none): 30 deg/h, 15 mg (the accelerometer reads 1.0138 g at rest: a 14 mg z error)
    gyro_bias_deg_per_h: 30
    acc_bias_mg: 15
  gps:
    rate_hz: 4
    pos_std_m: 0.05       # used only where the file has no std (it always has)
    vel_std_mps: 0.05
outage_protocol: {kind: periodic, length_s: 15, gap_s: 30, offset_s: 40, end_margin_s: 30}
pipeline:
  imu_model: {name: spec, params: {noise_scale: 300}}
  mechanization: {name: stancic_dual_rate}
  error_model: {name: stancic15, params: {frame: body}}
  alignment:
    # auto: this drive starts at rest, so two_stage with these params; a cut that starts while
    # the car moves (drive_0708_moving_*.yaml) aligns in motion (docs/alignment.md)
    name: auto
    params:
      two_stage: {coarse_s: 10, fine_s: 22, heading: gnss_course}
      # in motion the gyro drift is not calibrated: its sigma is the uncalibrated drift this unit
      # shows at rest in the first 30 s of the drive (80, -240, -620 deg/h: RMS ~390 deg/h)
      in_motion: {velocity_from: positions, gyro_bias_std_deg_per_h: 400}
  damping: {name: maneuver_adaptive}
  aiding:
    gps: {name: gps, params: {use_velocity: false, use_file_std: true, std_scale: 3.0, min_std_m: 0.03}}
    zupt: {name: zupt, params: {gyro_threshold_radps: 0.03, acc_threshold_mps2: 0.08, max_speed_mps: 1.0}}
    nhc: {name: nhc, params: {std_mps: 0.05, min_speed_mps: 1.0}}
filter:
  gate_probability: 0.9999
  feedback: reset
  # 8 consecutive rejections (2 s of GNSS) before a source is forced through: the navigator also
  # forces ZUPT/NHC after that many, and a start from standstill keeps the ZUPT detector on for
  # ~1.25 s (5 epochs) at 209 s; docs/real-data.md, "Navigator issues"
  recovery_rejections: 8
output: {rate_hz: 10}
