"""Statistical consistency of the navigator (seeded, small): NEES against truth, NIS of GPS.

NEES: at every filter epoch, the error of the corrected state (the trajectory row right after the
epoch; full-rate output) against the simulator's truth, normalised by states.csv's sigmas:
``sum_i (e_i / sigma_i)^2`` over N, E, D (position), vn, ve, vd (velocity) or the three attitude
error angles (:func:`fusionkit.eval.consistency.run_nees`), split into NAV and PRED stretches.
Its mean over the epochs of M seeds is tested against the chi-square band of a mean of ``n_eff``
independent draws, ``n_eff`` the effective number of independent samples of the correlated
epochs (:func:`fusionkit.eval.consistency.nees_check`) -- a band that a filter whose Q is off by
10x fails (shown below), unlike the band of M single draws these tests used before.

NIS: report.json's ``nis.gps`` holds ``Shock / dim(z)`` (eq. 12 with the inverse) per applied
fix; for a consistent filter its mean is 1 (band: chi-square of all the fixes, 99 %) and its RMS
is ``sqrt(1 + 2 / dim) = 1.155`` for the 6-dimensional position + velocity fix.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fk_pipeline_helpers import PAPER, PAPER_SCENARIO, run

from fusionkit.eval.consistency import nees_check, run_nees
from fusionkit.eval.metrics import chi2_band
from fusionkit.nav.sensors import SensorsSpec
from fusionkit.sim.simulate import simulate_from_config

SEEDS = (1, 2, 3, 4, 5, 6, 7, 8)
DURATION = "inputs.simulate.duration_s=330"  # alignment, 100 s of NAV, the manoeuvring outage


def _run(tmp: pytest.TempPathFactory, name: str, seed: int, *extra: str) -> tuple[Path, dict]:
    d = tmp.mktemp(f"{name}{seed}")
    sets = [f"seed={seed}", f"inputs.simulate.seed={seed}", DURATION, "output.gains=false"]
    return d, run(PAPER, d, *sets, *extra)


def _nees(runs: list[tuple[Path, dict]]) -> dict[tuple[str, str], dict[str, Any]]:
    """nees_check of every (mode, quantity) over the runs, each scored against its own truth
    (the realistic world's reference attitude is the IMU's, which depends on the seed)."""
    segs: dict[tuple[str, str], list[np.ndarray]] = {}
    for d, _ in runs:
        cfg = yaml.safe_load((d / "resolved.yaml").read_text())
        sim = cfg["inputs"]["simulate"]
        ref = simulate_from_config(
            PAPER_SCENARIO, SensorsSpec.model_validate(cfg["sensors"]), sim["seed"], sim["duration_s"]
        ).reference
        for mode, qs in run_nees(d, ref).items():
            for q, s in qs.items():
                segs.setdefault((mode, q), []).extend(s)
    return {k: nees_check(v, 3) for k, v in segs.items()}


def _txt(c: dict[str, Any]) -> str:
    return f"{c['mean']:.2f} outside [{c['band'][0]:.2f}, {c['band'][1]:.2f}] (n_eff {c['n_eff']:.0f})"


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, dict]]:
    return [_run(tmp_path_factory, "ideal", s) for s in SEEDS]


@pytest.fixture(scope="module")
def ideal(seeds: list[tuple[Path, dict]]) -> dict[tuple[str, str], dict[str, Any]]:
    return _nees(seeds)


# Measured on seeds 1-8 (mean NEES, 3 expected, and its band): NAV pos 2.81 [2.51, 3.53], NAV vel
# 3.53 [2.14, 4.00], PRED pos 3.00 [1.92, 4.31] inside; NAV att 4.27 [2.20, 3.93], PRED vel 4.94
# [1.92, 4.31] and PRED att 5.36 [1.92, 4.31] outside: the 15-state filter is overconfident in
# attitude, and in velocity while the odometer damps it, even on the ideal world. Strict: a fix
# turns these into failures to be promoted to plain tests.
_OVERCONFIDENT = "the 15-state filter is overconfident here even on the ideal world (seeds 1-8)"


@pytest.mark.parametrize(
    ("mode", "quantity"),
    [
        ("NAV", "pos"),
        ("NAV", "vel"),
        ("PRED", "pos"),
        pytest.param("NAV", "att", marks=pytest.mark.xfail(strict=True, reason=_OVERCONFIDENT)),
        pytest.param("PRED", "vel", marks=pytest.mark.xfail(strict=True, reason=_OVERCONFIDENT)),
        pytest.param("PRED", "att", marks=pytest.mark.xfail(strict=True, reason=_OVERCONFIDENT)),
    ],
)
def test_nees_inside_its_effective_sample_band(ideal, mode: str, quantity: str) -> None:
    c = ideal[(mode, quantity)]
    assert c["inside"], f"{mode} {quantity} NEES {_txt(c)}"


def test_a_filter_with_q_times_0_1_fails_the_band(tmp_path_factory) -> None:
    """Seed 1 with Q x 0.1 (measured: NAV vel NEES ~12, att ~17, PRED vel ~12)."""
    c = _nees([_run(tmp_path_factory, "q01_", 1, "pipeline.imu_model.params.noise_scale=0.1")])
    keys = [("NAV", "pos"), ("NAV", "vel"), ("PRED", "vel"), ("NAV", "att")]
    failed = [k for k in keys if not c[k]["inside"]]
    assert len(failed) >= 3, {k: _txt(v) for k, v in c.items()}
    assert c[("NAV", "vel")]["mean"] > 1.5 * c[("NAV", "vel")]["band"][1], _txt(c[("NAV", "vel")])


@pytest.mark.xfail(strict=True, reason="the 15-state filter is not consistent on the realistic world "
                   "(white-noise R against correlated GNSS error, unmodelled mounting/iron): the target "
                   "for the augmented error states")  # fmt: skip
def test_position_and_velocity_nees_inside_on_the_realistic_world(tmp_path_factory) -> None:
    c = _nees([_run(tmp_path_factory, "real", 1, "sensors.world=realistic")])
    bad = {k: _txt(v) for k, v in c.items() if k[1] in ("pos", "vel") and not v["inside"]}
    assert not bad, bad


def _nis(reports: list[dict]) -> tuple[float, float, tuple[float, float]]:
    n = np.array([r["nis"]["gps"]["n"] for r in reports])
    mean = float(np.average([r["nis"]["gps"]["mean"] for r in reports], weights=n))
    rms = float(np.sqrt(np.average([r["nis"]["gps"]["rms"] ** 2 for r in reports], weights=n)))
    lo, hi = chi2_band(6, int(n.sum()), 0.99)
    return mean, rms, (lo / 6.0, hi / 6.0)


def test_gps_nis_is_consistent(seeds: list[tuple[Path, dict]]) -> None:
    """Fails with NIS mean ~0.72 if the GPS R is too large: e.g. a simulated stream whose
    ``vel_std_mps`` column holds max(vel_std) on every axis (0.2 m/s against 0.1 m/s horizontal
    noise; fusionkit/sim/simulate.py, GpsSimulator.apply)."""
    mean, rms, (lo, hi) = _nis([r for _, r in seeds])
    assert lo < mean < hi, f"NIS mean {mean:.3f} outside [{lo:.3f}, {hi:.3f}]"
    assert abs(rms - math.sqrt(1 + 2 / 6)) < 0.1, f"NIS RMS {rms:.3f}"
