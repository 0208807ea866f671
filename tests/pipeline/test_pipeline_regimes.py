"""Regime transitions of Fig. 2 in trajectory.csv's ``mode`` column (paper drive, seed 1).

The paper drive: stationary 0-180 s (COARSE 60 s, FINE 120 s), outages withheld over
[285, 305] and [418, 438] (config), 2 satellites over 320-340 s (scenario; min_sats 4).
GPS fixes come at whole seconds; a row shows the regime entered at the last epoch.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fk_pipeline_helpers import PAPER, gps_outliers, read_events, read_report, read_trajectory, run


def test_mode_sequence_of_the_paper_drive(paper_run: Path) -> None:
    tr = read_trajectory(paper_run)
    seq = tr.segments()
    names = [m for m, _ in seq]
    assert names == ["COARSE", "FINE", "NAV", "PRED", "NAV", "PRED", "NAV", "PRED", "NAV"]
    starts = dict(enumerate(t for _, t in seq))
    # COARSE = coarse_s from the first sample; FINE ends at the first epoch after coarse_s + fine_s
    assert starts[1] == pytest.approx(60.0, abs=0.2)
    assert 180.0 <= starts[2] <= 182.0
    # withheld outage: PRED from the first withheld fix (t0) to the first fix after t1
    assert starts[3] == pytest.approx(285.0, abs=0.2)
    assert starts[4] == pytest.approx(306.0, abs=0.2)
    # 2 satellites (< min_sats 4) over 320-340 s: GPS absent, PRED
    assert starts[5] == pytest.approx(320.0, abs=0.2)
    assert starts[6] == pytest.approx(341.0, abs=0.2)
    assert starts[7] == pytest.approx(418.0, abs=0.2)
    assert starts[8] == pytest.approx(439.0, abs=0.2)
    assert tr.modes_between(0.0, 60.0) == {"COARSE"}
    assert tr.modes_between(285.2, 305.9) == {"PRED"}
    assert tr.modes_between(320.2, 340.9) == {"PRED"}


def test_coarse_rows_hold_the_alignment_result(paper_run: Path) -> None:
    tr = read_trajectory(paper_run)
    m = tr.mode == "COARSE"
    assert m.sum() > 500
    for col in (tr.lat, tr.lon, tr.h, tr.rpy_deg[:, 2]):
        assert float(col[m].max() - col[m].min()) == 0.0
    assert abs(tr.vel[m]).max() == 0.0


def test_regime_time_and_counts_agree_with_the_windows(paper_run: Path) -> None:
    rep = read_report(paper_run)
    rt = rep["regime_time_s"]
    assert rt["COARSE"] == pytest.approx(60.0, abs=0.05)
    assert rt["FINE"] == pytest.approx(120.0, abs=1.5)
    # PRED: 21 s + 21 s of withheld fixes (inclusive windows) and 21 s of 2-satellite fixes
    assert rt["PRED"] == pytest.approx(63.0, abs=1.0)
    assert sum(rt.values()) == pytest.approx(570.0, abs=0.05)
    c = rep["counts"]
    assert c["gps_withheld"] == 42
    assert rep["aiding"]["gps"]["low_quality"] == 21
    assert c["gps_used"] + c["gps_withheld"] + 21 + c["gps_rejected"] <= c["gps_epochs"]
    events = [e for _, e, _ in read_events(paper_run / "events.csv")]
    assert events.count("NAV->PRED") == 3 and events.count("PRED->NAV") == 3
    assert "FINE done" in events and "COARSE done" in events


def test_pred_at_a_gate_rejection_and_nav_after_it(tmp_path: Path) -> None:
    run(PAPER, tmp_path, gps_outliers([(250.0, 120.0, 0.0)]), "output.rate_hz=10",
        "inputs.simulate.duration_s=270")  # fmt: skip
    rep = read_report(tmp_path)
    assert rep["counts"]["gps_rejected"] == 1
    assert rep["rejections"][0]["t"] == pytest.approx(250.0)
    tr = read_trajectory(tmp_path)
    assert tr.modes_between(249.2, 249.95) == {"NAV"}
    assert tr.modes_between(250.05, 250.95) == {"PRED"}  # rejected: no GPS update applied
    assert tr.modes_between(251.05, 269.9) == {"NAV"}
