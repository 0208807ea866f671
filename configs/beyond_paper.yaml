# Beyond the paper: the odometer as an EKF measurement with the non-holonomic constraint, ZUPT at
# stops, and continuously scheduled damping gains.
extends: paper_adaptive.yaml
description: odometer + NHC as EKF measurements, scheduled damping
pipeline:
  damping: {name: scheduled}
  aiding:
    odometer: {name: odometer, params: {role: update, nhc: true}}
