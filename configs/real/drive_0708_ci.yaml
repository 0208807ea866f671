# CI excerpt of drive_0708.yaml: the first 135 s of the drive (tests/real/data/, cut from
# data/drive_0708/ by byte and tag record, BSD licence kept there): 38 s standstill, start, and the
# protocol's first two 15 s outages ([40, 55] and [85, 100] s after the first GNSS epoch).
# Same settings as the full setup; tests/real/test_real_drive0708.py runs it and checks its errors.
extends: drive_0708.yaml
description: drive_0708 CI excerpt (first 135 s, 2 outages of 15 s), full setup
inputs:
  imu:
    path: ../../tests/real/data/imu_1934_0_135s.csv
  gps:
    path: ../../tests/real/data/gnss_1934_sf_0_135s.pos
