# Table III, rows 2 and 4: k1 = 20.5 (read as 20.5e-3 1/s), k2 = 10.35 (read as 10.35e-6 1/m).
extends: paper_adaptive.yaml
description: Table III setting k1 = 20.5e-3 1/s, k2 = 10.35e-6 1/m
pipeline:
  damping: {name: fixed, params: {k1_per_s: 0.0205, k2_per_m: 10.35e-6}}
