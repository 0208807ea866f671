# The paper's damped error model with fixed gains (Table III, k1 = 0.0205 1/s, k2 = 12.35e-6 1/m),
# otherwise the baseline (no ZUPT, no NHC). docs/real-data.md explains why, without an odometer,
# the gains have nothing to act on in the navigator (the results equal the undamped model's).
extends: drive_0708.yaml
description: drive_0708, stancic15 with fixed damping (no ZUPT/NHC), 15 s outages
pipeline:
  damping: {name: fixed, params: {k1_per_s: 0.0205, k2_per_m: 12.35e-6}}
  aiding:
    zupt: null
    nhc: null
