"""Closed-loop accuracy on the simulated paper drive against the paper's Table III (seed 1; seeds 1-10).

report.json's metrics score the trajectory against the simulator's truth in the two outage
windows. The paper's best cells: RMS N/E 6.9/10.3 m (manoeuvring, [285, 305]) and 4.7/1.4 m
(constant velocity, [418, 438]); max horizontal error 25 m and 10 m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import CONFIGS, PAPER_MAX_H, TABLE3_BEST, W_CV, W_MAN, read_report, run, window


@pytest.mark.parametrize("win", [W_MAN, W_CV], ids=["manoeuvring", "constant_velocity"])
def test_outage_errors_beat_table3(paper_run: Path, win: tuple[float, float]) -> None:
    w = window(read_report(paper_run)["metrics"], *win)
    best_n, best_e = TABLE3_BEST[win]
    assert w["n"] > 150  # 10 Hz scoring over the 20 s window
    assert w["rms_n_m"] < best_n
    assert w["rms_e_m"] < best_e
    assert w["max_h_m"] < PAPER_MAX_H[win]
    assert w["pred_fraction"] > 0.95  # the window really was an outage


def test_damped_is_not_worse_than_undamped_seed1(paper_run: Path, undamped_run: Path) -> None:
    """Manoeuvring window, seed 1 (1.1 vs 2.6 m). The constant-velocity window is a coin flip
    for a single seed (seed 1: 1.30 vs 1.31 m; 14 of 20 seeds favour damping), so it is compared
    over paired seeds below."""
    damped = window(read_report(paper_run)["metrics"], *W_MAN)
    undamped = window(read_report(undamped_run)["metrics"], *W_MAN)
    assert damped["max_h_m"] <= undamped["max_h_m"]


def test_damped_beats_undamped_over_seeds() -> None:
    """Paired seeds 1-10 (the drive cut after the second outage): mean max horizontal error."""
    cut = "inputs.simulate.duration_s=440"
    res = {}
    for name in ("paper_adaptive", "undamped"):
        reports = [run(CONFIGS / f"{name}.yaml", None, f"seed={s}", cut) for s in range(1, 11)]
        res[name] = np.array([[w["max_h_m"] for w in r["metrics"]["windows"]] for r in reports])
    damped, undamped = res["paper_adaptive"].mean(axis=0), res["undamped"].mean(axis=0)
    assert damped[0] < undamped[0] and damped[1] < undamped[1], (damped, undamped)
