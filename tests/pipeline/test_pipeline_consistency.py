"""Statistical consistency of the navigator (seeded, small): NEES against truth, NIS of GPS.

NEES: at every filter epoch in NAV, the error of the corrected state (the trajectory row right
after the epoch; full-rate output) against the simulator's truth, normalised by states.csv's
sigmas: ``sum_i (e_i / sigma_i)^2`` over N, E, D (position) or vn, ve, vd (velocity). Its
expectation is 3 for a consistent filter whatever the correlations; the mean over the NAV epochs
of M seeds is tested against the chi-square 95 % band of the mean of M single draws (generous:
averaging over epochs only narrows the true spread).

NIS: report.json's ``nis.gps`` holds ``Shock / dim(z)`` (eq. 12 with the inverse) per applied
fix; for a consistent filter its mean is 1 (band: chi-square of all the fixes, 99 %) and its RMS
is ``sqrt(1 + 2 / dim) = 1.155`` for the 6-dimensional position + velocity fix.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import PAPER, Traj, errors, ned_sigmas, read_table, read_trajectory, run

from fusionkit.eval.metrics import chi2_band

SEEDS = (1, 2, 3)
DURATION = "inputs.simulate.duration_s=330"  # alignment, 100 s of NAV, the manoeuvring outage


def _nees(run_dir: Path) -> tuple[float, float]:
    tr = read_trajectory(run_dir)
    st = read_table(run_dir / "states.csv")
    last = np.r_[st["t"][1:] != st["t"][:-1], True]  # the final state of each epoch time
    st = {k: v[last] for k, v in st.items()}
    row = np.searchsorted(tr.t, st["t"] + 0.005)  # first row after the epoch: the corrected state
    keep = row < len(tr.t)
    row = row[keep]
    st = {k: v[keep] for k, v in st.items()}
    nav = tr.mode[row] == "NAV"
    row = row[nav]
    st = {k: v[nav] for k, v in st.items()}
    sub = Traj(tr.header, tr.t[row], tr.lat[row], tr.lon[row], tr.h[row], tr.vel[row], tr.rpy_deg[row],
               tr.mode[row])  # fmt: skip
    e = errors(sub)
    s_pos = ned_sigmas(st, sub.lat, sub.h)
    s_vel = np.column_stack([st["sigma_dVn"], st["sigma_dVe"], st["sigma_dVd"]])
    assert len(row) > 100
    return float(np.mean(np.sum((e["ned"] / s_pos) ** 2, axis=1))), float(
        np.mean(np.sum((e["vel"] / s_vel) ** 2, axis=1))
    )


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, dict]]:
    out = []
    for s in SEEDS:
        d = tmp_path_factory.mktemp(f"nees_seed{s}")
        out.append((d, run(PAPER, d, f"seed={s}", DURATION, "output.gains=false")))
    return out


def test_nees_of_position_and_velocity_in_nav(seeds: list[tuple[Path, dict]]) -> None:
    values = np.array([_nees(d) for d, _ in seeds])
    lo, hi = chi2_band(3, len(SEEDS), 0.95)
    pos, vel = values.mean(axis=0)
    assert lo < pos < hi, f"position NEES {pos:.2f} outside [{lo:.2f}, {hi:.2f}] (per seed {values[:, 0]})"
    assert lo < vel < hi, f"velocity NEES {vel:.2f} outside [{lo:.2f}, {hi:.2f}] (per seed {values[:, 1]})"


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
