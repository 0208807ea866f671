# drive_0708 with an honest protocol: choose on the validation windows, score on the others.
#
# tune  -- the drive_0708_validation protocol (fusionkit/eval/protocols.py): ten 15 s outages,
#          each inside one of the 30 s GNSS stretches between the scored outages, at varying
#          places in them (no validation outage overlaps a scored one; not a shift of them);
# score -- the drive_0708_15s protocol of docs/real-data.md (11 outages), the reported figures.
# A real drive has one seed; the paired units are the outage windows. The variants are the
# choices of configs/real/drive_0708.yaml that were made by hand: the IMU time offset and the
# IMU noise scale; pick on `tune`, read `score` only for the chosen one.
#
#   fusionkit ablate configs/ablations/drive_0708_protocol.yaml --out runs/drive_0708_protocol
name: drive_0708_protocol
description: >-
  drive_0708, full setup: time offset and IMU noise scale, tuned on the validation protocol
  (drive_0708_validation), scored on the 15 s protocol (drive_0708_15s).
base: ../real/drive_0708.yaml
splits:
  tune:
    set: ["outage_protocol={name: drive_0708_validation}"]
  score:
    set: ["outage_protocol={name: drive_0708_15s}"]
baseline: shipped
variants:
  - label: shipped
  - label: time offset -0.125 s
    set: [inputs.imu.time_offset_s=-0.125]
  - label: noise scale 100
    set: [pipeline.imu_model.params.noise_scale=100]
