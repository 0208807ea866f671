# The navigator benchmark of `fusionkit bench`: the paper pipeline on a long simulated drive.
extends: paper_adaptive.yaml
description: navigator benchmark
inputs:
  simulate:
    scenario: scenarios/long_1h.yaml
outages: []
output: {states: false, events: false, gains: false}
