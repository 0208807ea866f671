# CI excerpt of drive_0708_moving_*.yaml: the first 135 s of the drive (drive_0708_ci.yaml's files),
# started 60 s after the first GNSS epoch, while the car drives at ~8 m/s; auto aligns in motion.
# One 15 s outage, [85, 100] s after the first GNSS epoch (25 s after the start).
# tests/pipeline/test_pipeline_alignment_motion.py runs it.
extends: drive_0708_ci.yaml
description: drive_0708 CI excerpt started mid-drive at +60 s (moving), auto alignment, one 15 s outage
outage_protocol: {offset_s: 85}
pipeline:
  alignment:
    params: {start_s: 1752003318.499}
