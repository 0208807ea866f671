"""Damping policies in the loop (eqs. 7, 8, 10): gains.csv histories and where the control acts.

Paper drive, seed 1, the same data for every policy. PRED epochs: the withheld outages
[285, 305], [418, 438] and the 2-satellite window [320, 340] (fixes at whole seconds): 63.
[285, 305] is manoeuvring (braking, a 90 deg turn, an S-bend), [418, 438] a straight at constant
speed. Table III: k1 = 20.5e-3 1/s, k2 = 12.35e-6 / 10.35e-6 1/m; ``fixed`` here uses the first
row, ``maneuver_adaptive`` Table III's nominal gains and the raised gains of the shipped config
(read back from the run's resolved.yaml).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from fk_pipeline_helpers import (
    CONFIGS,
    PAPER,
    RATE,
    W_CV,
    W_MAN,
    read_report,
    read_table,
    read_trajectory,
    run,
)

K1 = 20.5e-3
K2_HIGH = 12.35e-6
K2_NOMINAL = 10.35e-6
#: (first, last) GPS epoch of each PRED interval; the control for the next block is set there.
PRED_WINDOWS = ((285.0, 305.0), (320.0, 340.0), (418.0, 438.0))
N_PRED = 63


def _in(t: np.ndarray, windows: tuple[tuple[float, float], ...]) -> np.ndarray:
    m = np.zeros(t.shape, bool)
    for a, b in windows:
        m |= (t >= a - 1e-6) & (t <= b + 1e-6)
    return m


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, paper_run: Path) -> dict[str, Path]:
    out = {"maneuver_adaptive": paper_run}
    for name, sets in (
        ("none", ["pipeline.damping.name=none"]),
        ("fixed", ["pipeline.damping={name: fixed, params: {k1_per_s: 0.0205, k2_per_m: 12.35e-6}}"]),
    ):
        out[name] = tmp_path_factory.mktemp(f"damping_{name}")
        run(PAPER, out[name], RATE, *sets)
    return out


def test_none_has_zero_gains_and_no_control(runs: dict[str, Path]) -> None:
    g = read_table(runs["none"] / "gains.csv")
    assert len(g["t"]) > 500
    assert np.all(g["k1_per_s"] == 0.0) and np.all(g["k2_per_m"] == 0.0)
    assert np.all(g["control"] == 0)
    d = read_report(runs["none"])["damping"]
    assert d["epochs_odometer_damped"] == 0 and d["epochs_estimate_damped"] == 0


def test_fixed_gains_are_constant(runs: dict[str, Path]) -> None:
    g = read_table(runs["fixed"] / "gains.csv")
    assert np.all(g["k1_per_s"] == pytest.approx(K1))
    assert np.all(g["k2_per_m"] == pytest.approx(K2_HIGH))


def _adaptive_params(run_dir: Path) -> dict[str, float]:
    """The policy's params as the run resolved them (defaults filled in)."""
    resolved = yaml.safe_load((run_dir / "resolved.yaml").read_text())
    damping = resolved["pipeline"]["damping"]
    assert damping["name"] == "maneuver_adaptive"
    return damping["params"]


def test_adaptive_raises_gains_only_in_a_manoeuvring_outage(runs: dict[str, Path]) -> None:
    p = _adaptive_params(runs["maneuver_adaptive"])
    nominal = (p["nominal_k1_per_s"], p["nominal_k2_per_m"])
    raised_k = (p["maneuver_k1_per_s"], p["maneuver_k2_per_m"])
    # configs/paper_adaptive.yaml: w0 = 0.06 rad/s nominal, 0.15 rad/s in a manoeuvring outage (xi 0.93)
    assert nominal == pytest.approx((2 * 0.93 * 0.06, 0.06**2 / 9.80665), rel=1e-3)
    assert raised_k == pytest.approx((2 * 0.93 * 0.15, 0.15**2 / 9.80665), rel=1e-3)
    assert raised_k[0] >= nominal[0] and raised_k[1] > nominal[1]
    g = read_table(runs["maneuver_adaptive"] / "gains.csv")
    t, k = g["t"], np.column_stack([g["k1_per_s"], g["k2_per_m"]])
    is_nominal = np.all(np.isclose(k, nominal, rtol=1e-9, atol=0), axis=1)
    raised = np.all(np.isclose(k, raised_k, rtol=1e-9, atol=0), axis=1)
    assert np.all(is_nominal | raised)  # two gain sets, nothing else
    assert np.all(raised[_in(t, (W_MAN,))])  # manoeuvring outage: raised throughout
    assert not np.any(raised[_in(t, (W_CV,))])  # constant-velocity outage: nominal throughout
    assert not np.any(raised[~_in(t, PRED_WINDOWS)])  # GPS present: nominal
    # the 2-satellite window has a braking and a 90 deg turn: raised there too, while they last
    assert np.any(raised[_in(t, ((320.0, 340.0),))])


def test_odometer_damping_acts_exactly_in_pred(runs: dict[str, Path]) -> None:
    for name in ("fixed", "maneuver_adaptive"):
        g = read_table(runs[name] / "gains.csv")
        odo = g["t"][g["control"] == 2]
        assert len(odo) == N_PRED
        assert np.all(_in(odo, PRED_WINDOWS))
        rep = read_report(runs[name])
        assert rep["damping"]["epochs_odometer_damped"] == N_PRED
        assert rep["regime_time_s"]["PRED"] == pytest.approx(N_PRED, abs=1.0)


def test_no_odometer_means_no_pred_damping(tmp_path: Path) -> None:
    rep = run(CONFIGS / "paper_no_odometer.yaml", None, "inputs.simulate.duration_s=330")
    assert rep["regime_time_s"]["PRED"] > 20.0
    assert rep["damping"]["epochs_odometer_damped"] == 0


def test_damping_changes_the_solution_only_in_pred(runs: dict[str, Path]) -> None:
    """Reset feedback zeroes x after every epoch, so u = -K x = 0 while GPS is applied (the
    separation trap): undamped and damped runs agree exactly until the first PRED epoch."""
    a = read_trajectory(runs["none"])
    for name in ("fixed", "maneuver_adaptive"):
        b = read_trajectory(runs[name])
        assert np.array_equal(a.t, b.t)
        diff = np.abs(a.lat - b.lat) + np.abs(a.vel - b.vel).sum(axis=1)
        assert diff.max() > 0, name
        assert 285.0 < a.t[np.argmax(diff > 0)] <= 285.2, name
