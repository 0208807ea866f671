# The paper's adaptive-damping pipeline with this package's two components swapped in:
# constant damping gains (Table III's NAV values, in consistent units) instead of the adaptive law,
# and a flat-ground height pseudo-measurement that holds the vertical channel during GPS outages.
#
#   pip install -e plugins/fusionkit-baro
#   fusionkit validate plugins/fusionkit-baro/configs/demo.yaml
#   fusionkit run plugins/fusionkit-baro/configs/demo.yaml --out runs/baro-demo
#   fusionkit run plugins/fusionkit-baro/configs/demo.yaml --out runs/baro-off \
#       --set pipeline.aiding.constant_height=null                    # the same without it
#
# Relative paths (here: extends) resolve against this file's folder.
extends: ../../../configs/paper_adaptive.yaml

description: flat paper drive, constant-gain damping and a constant-height pseudo-measurement (fusionkit-baro)

inputs:
  simulate:
    # constant_height assumes flat ground: take the hills out of the simulated paper drive (every
    # segment of configs/scenarios/paper_drive.yaml that pitches; tests/plugins checks the list)
    set:
      - segments.2.pitch_rate_dps=0
      - segments.7.pitch_rate_dps=0
      - segments.8.pitch_rate_dps=0
      - segments.19.pitch_rate_dps=0
      - segments.20.pitch_rate_dps=0
      - segments.33.pitch_rate_dps=0
      - segments.34.pitch_rate_dps=0

pipeline:
  damping:
    name: constant_gain
    params:
      k1_per_s: 0.0205    # Table III "20.5" read as 1e-3 1/s
      k2_per_m: 12.35e-6  # Table III "12.35" read as 1e-6 1/m
  aiding:
    constant_height:
      params:
        height_m: null      # the height at the end of alignment
        height_std_m: 0.5   # how flat the ground is, 1-sigma [m]
        max_speed_mps: 40.0
        modes: [PRED]       # only while GPS is absent
