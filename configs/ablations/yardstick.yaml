# The brief's yardstick drive: the paper drive with the sensors KF-GINS and pyins were measured on here
# (gyro bias 20 deg/h, acc bias 3 mg, ARW 0.3 deg/sqrt(h), VRW 0.1 m/s/sqrt(h), 1 Hz GPS at 2 m),
# outages [285, 305] and [418, 438], aligned from scratch. KF-GINS: 4.5-6 m max per outage;
# pyins: 1.7-1.9 m (both started from the true state).
#
#   fusionkit ablate configs/ablations/yardstick.yaml --out runs/yardstick
name: yardstick
description: paper drive with the yardstick sensor set, adaptive vs fixed vs conventional undamped
base: ../paper_adaptive.yaml
set: ["sensors={preset: yardstick}"]
seeds: {start: 1, count: 20}
variants:
  - label: adaptive
  - label: fixed w0=0.06
    set:
      - {pipeline.damping: {name: fixed, params: {k1_per_s: 0.1116, k2_per_m: 3.67e-4}}}
  - label: conventional undamped, no odometer
    base: ../undamped.yaml
