# A small ablation for tests and a first try: 2 variants x 2 seeds on the simulated paper drive.
#
#   fusionkit ablate configs/ablations/smoke.yaml --out runs/smoke
name: smoke
description: adaptive damping against undamped, two paired seeds
base: ../paper_adaptive.yaml
seeds: [1, 2]
variants:
  - label: adaptive
  - label: undamped
    set: [pipeline.damping.name=none]
