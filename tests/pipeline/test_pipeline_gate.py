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


def test_a_real_jump_triggers_the_recovery_rule_not_a_lockout(tmp_path: Path) -> None:
    rep, events, e = _jump(tmp_path)
    n = 5  # filter.recovery_rejections default
    assert rep["counts"]["gps_rejected"] == n
    rec = [t for t, ev, _ in events if ev == "gate recovery"]
    assert rec == [pytest.approx(240.0 + n - 1)]
    # the filter follows the (now persistent) fixes: 100 m north of the truth, used again
    k = (e["t"] > 250.0) & (e["t"] < 284.0)
    assert np.abs(e["ned"][k, 0] - 100.0).max() < 5.0
    assert np.abs(e["ned"][k, 1]).max() < 5.0
    assert set(e["mode"][k].tolist()) == {"NAV"}
    # every fix the clean run uses is used but the n rejected; the n-th is accepted by the recovery
    clean = run(PAPER, None, "inputs.simulate.duration_s=300")
    assert rep["counts"]["gps_used"] == clean["counts"]["gps_used"] - n + 1


def test_recovery_rejections_is_honoured(tmp_path: Path) -> None:
    rep, events, _ = _jump(tmp_path, "filter.recovery_rejections=3")
    assert rep["counts"]["gps_rejected"] == 3
    assert [t for t, ev, _ in events if ev == "gate recovery"] == [pytest.approx(242.0)]
