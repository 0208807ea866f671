"""The innovation gate of eq. 12 (with the inverse) in the loop, and its recovery rule.

Scripted GPS faults come from the scenario (``events.gps.outliers`` / ``jumps`` through
``inputs.simulate.set``); the data are otherwise those of the clean run (same seed), so the clean
run is the truth of "the filter behaves as if the fault were not there".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import (
    PAPER,
    errors,
    gps_outliers,
    read_events,
    read_report,
    read_trajectory,
    run,
    window,
    yaml_set_list,
)
from scipy.stats import chi2

#: (t [s], north [m], east [m]): 50-500 m, moving, GPS otherwise present (not in 285-305, 320-340,
#: 418-438).
OUTLIERS = [(200.0, 50.0, 0.0), (230.0, 0.0, -80.0), (260.0, 150.0, 150.0), (350.0, -500.0, 0.0),
            (380.0, 0.0, 300.0), (470.0, -60.0, 30.0)]  # fmt: skip


@pytest.fixture(scope="module")
def outlier_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("outliers")
    run(PAPER, out, gps_outliers(OUTLIERS), "output.rate_hz=10")
    return out


def test_jumps_of_50_to_500_m_are_rejected_logged_and_counted(outlier_run: Path) -> None:
    rep = read_report(outlier_run)
    th = chi2.ppf(0.9999, 6)  # filter.gate_probability of the paper config; dim(z) = 6
    assert rep["counts"]["gps_rejected"] == len(OUTLIERS)
    assert rep["n_rejections"] == len(OUTLIERS)
    assert [r["t"] for r in rep["rejections"]] == pytest.approx([t for t, _, _ in OUTLIERS])
    for r in rep["rejections"]:
        assert r["source"] == "gps"
        assert r["threshold"] == pytest.approx(th, rel=1e-9)
        assert r["shock"] > r["threshold"]
    # the smallest jump (50 m against sigma ~2.6 m) is still far out: Shock ~ (50/2.6)^2
    assert rep["rejections"][0]["shock"] > 10 * th
    logged = [t for t, ev, _ in read_events(outlier_run / "events.csv") if ev == "rejected"]
    assert logged == pytest.approx([t for t, _, _ in OUTLIERS])
    assert not [e for e in read_events(outlier_run / "events.csv") if e[1] == "gate recovery"]


def test_rejected_fixes_leave_the_solution_as_without_the_fault(outlier_run: Path, paper_run: Path) -> None:
    e = errors(read_trajectory(outlier_run))
    e0 = errors(read_trajectory(paper_run))
    assert np.array_equal(e["t"], e0["t"])
    nav = (e["t"] > 190.0) & np.isin(e["mode"], ["NAV", "PRED"])
    # a rejected fix costs one update (replaced by the prediction): sub-metre differences only
    assert float(np.abs(e["horiz"] - e0["horiz"])[nav].max()) < 1.0
    for t, _, _ in OUTLIERS:
        k = int(np.searchsorted(e["t"], t + 5.0))
        assert e["horiz"][k] < 3.0, f"no recovery 5 s after the fault at {t} s"
    rep, rep0 = read_report(outlier_run), read_report(paper_run)
    for w0, w1 in ((285.0, 305.0), (418.0, 438.0)):
        a, b = window(rep["metrics"], w0, w1), window(rep0["metrics"], w0, w1)
        assert a["max_h_m"] == pytest.approx(b["max_h_m"], abs=0.5)


def _jump(tmp: Path, *extra: str) -> tuple[dict, list, dict]:
    jump = "events.gps.jumps=[{t0_s: 240, t1_s: 570, offset_m: [100, 0, 0]}]"
    run(PAPER, tmp, yaml_set_list("inputs.simulate.set", [jump]), "output.rate_hz=10",
        "inputs.simulate.duration_s=300", *extra)  # fmt: skip
    return read_report(tmp), read_events(tmp / "events.csv"), errors(read_trajectory(tmp))


def test_a_persistent_jump_is_bridged_as_a_burst_first(tmp_path: Path) -> None:
    """Fixes 100 m off from 240 s on: they jumped off the track, so the INS bridges them (a burst)
    for up to filter.recovery_bridge_s (60 s); within this 300 s run there is no recovery."""
    rep, events, e = _jump(tmp_path)
    assert not [t for t, ev, _ in events if ev == "gate recovery"]
    assert [t for t, ev, _ in events if ev == "GNSS burst: no recovery"] == [pytest.approx(240.0)]
    assert rep["counts"]["gps_rejected"] == 45  # 240 ... 284 s (285 on is the outage)
    k = (e["t"] > 240.0) & (e["t"] < 284.0)
    assert np.hypot(e["ned"][k, 0], e["ned"][k, 1]).max() < 3.0  # the INS alone: measured 1.0 m
    assert {w["kind"] for w in rep["warnings"]} >= {"gnss.burst_rejected"}


def test_a_jump_longer_than_recovery_bridge_s_triggers_the_recovery_not_a_lockout(tmp_path: Path) -> None:
    rep, events, e = _jump(tmp_path, "filter.recovery_bridge_s=10")
    rec = [(t, d) for t, ev, d in events if ev == "gate recovery"]
    assert [t for t, _ in rec] == [pytest.approx(250.0)]  # 11 s after the last accepted fix (239 s)
    assert "burst longer than recovery_bridge_s" in rec[0][1]
    assert rep["counts"]["gps_rejected"] == 11  # 240 ... 250 s; the last one forced through
    # the filter follows the (now persistent) fixes: 100 m north of the truth, used again
    k = (e["t"] > 260.0) & (e["t"] < 284.0)
    assert np.abs(e["ned"][k, 0] - 100.0).max() < 5.0
    assert np.abs(e["ned"][k, 1]).max() < 5.0
    assert set(e["mode"][k].tolist()) == {"NAV"}
    clean = run(PAPER, None, "inputs.simulate.duration_s=300")
    assert rep["counts"]["gps_used"] == clean["counts"]["gps_used"] - 11 + 1
