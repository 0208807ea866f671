# The baseline: a plain undamped loosely coupled EKF on the same data, timing and noise figures
# (conventional 15-state error model, no damping, no ZUPT, no NHC). docs/real-data.md.
extends: drive_0708.yaml
description: drive_0708, plain undamped loosely coupled EKF (conventional15, no damping/ZUPT/NHC), 15 s outages
pipeline:
  error_model: {name: conventional15}
  damping: {name: none}
  aiding:
    zupt: null
    nhc: null
