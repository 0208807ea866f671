# The paper's manoeuvre-adaptive damping, otherwise the baseline (no ZUPT, no NHC). docs/real-data.md.
extends: drive_0708.yaml
description: drive_0708, stancic15 with manoeuvre-adaptive damping (no ZUPT/NHC), 15 s outages
pipeline:
  damping: {name: maneuver_adaptive}
  aiding:
    zupt: null
    nhc: null
