# The paper's scheme with fixed damping gains (Table III, first row: k1 = 20.5e-3 1/s, k2 = 12.35e-6 1/m).
extends: paper_adaptive.yaml
description: paper scheme, fixed damping (k1 = 0.0205 1/s, k2 = 12.35e-6 1/m)
pipeline:
  damping: {name: fixed, params: {k1_per_s: 0.0205, k2_per_m: 12.35e-6}}
