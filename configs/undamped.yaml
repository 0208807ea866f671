# A conventional loosely coupled INS/GPS EKF for comparison: the conventional 15-state error model,
# no damping, no odometer.
extends: paper_adaptive.yaml
description: conventional undamped loosely coupled EKF (no damping, no odometer)
pipeline:
  error_model: {name: conventional15}
  damping: {name: none}
  aiding:
    odometer: null
