# The reference of motorway_moving_start.yaml: the same motorway motion after 60 s at rest and a
# 20 s acceleration (configs/scenarios/motorway_static_start.yaml), so its motion at t + 80 s is
# the moving start's at t. Static two-stage alignment (heading from the GNSS course); the same
# 15 s outage over the same motion, [110, 125] s.
extends: motorway_moving_start.yaml
description: motorway after a static start, the same 15 s outage over the same motion
inputs:
  simulate:
    scenario: scenarios/motorway_static_start.yaml
outages: [[110, 125]]
pipeline:
  alignment:
    name: two_stage
    params: {coarse_s: 20, fine_s: 38, heading: gnss_course}
