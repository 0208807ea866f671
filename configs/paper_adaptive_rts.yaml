# The paper scheme (paper_adaptive.yaml) post-processed: a fixed-interval Rauch-Tung-Striebel smoother
# over the whole run (docs/smoother.md). The forward pass is exactly paper_adaptive.yaml's; the run
# adds trajectory_smoothed.csv, states_smoothed.csv and report.json's metrics_smoothed.
extends: paper_adaptive.yaml
description: paper scheme, manoeuvre-adaptive damping, smoothed (RTS), simulated paper drive
pipeline:
  smoother: {name: rts}
