# The paper's adaptive scheme without the odometer: PREDICTION has no damping signal.
extends: paper_adaptive.yaml
description: paper scheme, adaptive damping, no odometer
pipeline:
  aiding:
    odometer: null
