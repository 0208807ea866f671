"""Corrections of eqs. 13-15 in the closed loop: ``feedback: reset`` and ``feedback: output``.

Truth: the simulator's reference of the paper drive (seed 1). Bounds are physical: GPS noise is
2.5 m (N, E) / 0.1 m/s per fix, so a working loop keeps the horizontal error at the metre level
and the velocity error at a few cm/s while GPS is applied.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import (
    PAPER,
    RATE,
    W_CV,
    W_MAN,
    errors,
    read_report,
    read_table,
    read_trajectory,
    run,
    window,
)

NAV_STATES = ("dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "dlat", "dlon", "dh")


def _rms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(a), axis=0))


@pytest.fixture(scope="module")
def output_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("feedback_output")
    run(PAPER, out, RATE, "filter.feedback=output")
    return out


def _nav_errors(run_dir: Path) -> dict[str, np.ndarray]:
    e = errors(read_trajectory(run_dir))
    m = e["mode"] == "NAV"
    return {k: v[m] for k, v in e.items()}


def test_reset_tracks_the_truth_with_gps(paper_run: Path) -> None:
    e = _nav_errors(paper_run)
    assert len(e["t"]) > 3000
    assert _rms(e["horiz"]) < 2.0 and e["horiz"].max() < 4.0
    assert np.abs(e["ned"][:, 2]).max() < 4.0
    assert np.all(_rms(e["vel"]) < [0.1, 0.1, 0.05])
    roll_pitch_yaw = _rms(e["att_deg"])
    assert np.all(roll_pitch_yaw[:2] < 0.1)  # levelled by the closed loop
    assert roll_pitch_yaw[2] < 0.6


def test_reset_zeroes_the_navigation_error_states(paper_run: Path) -> None:
    st = read_table(paper_run / "states.csv")
    nav_x = np.column_stack([st[k] for k in NAV_STATES])
    assert np.all(nav_x == 0.0)  # fed back into the INS at every epoch
    assert np.all(np.isfinite(np.column_stack([st[f"sigma_{k}"] for k in NAV_STATES])))
    # the sensor errors are being estimated: their sigmas fall well below the datasheet's
    for name in ("BD", "wdrD"):
        sig = st[f"sigma_{name}"]
        assert sig[-1] < 0.5 * sig[0], name


def test_output_feedback_runs_and_stays_bounded(output_run: Path, paper_run: Path) -> None:
    e = _nav_errors(output_run)
    assert _rms(e["horiz"]) < 2.5 and e["horiz"].max() < 5.0
    assert np.all(_rms(e["vel"]) < [0.1, 0.1, 0.05])
    st = read_table(output_run / "states.csv")
    # the INS runs on: its error lives in the estimate (free-inertial height drifts by metres)
    assert np.abs(st["dh"]).max() > 1.0
    rep, rep0 = read_report(output_run), read_report(paper_run)
    assert rep["damping"]["epochs_estimate_damped"] > 0  # u = -K x is non-zero with output feedback
    assert rep0["damping"]["epochs_estimate_damped"] == 0  # reset: x = 0 after each epoch, u = 0
    for w, max_h in ((W_MAN, 25.0), (W_CV, 10.0)):
        a, b = window(rep["metrics"], *w), window(rep0["metrics"], *w)
        assert a["max_h_m"] < max_h
        assert a["max_h_m"] < 2.0 * b["max_h_m"] + 1.0  # comparable to reset on the same data
