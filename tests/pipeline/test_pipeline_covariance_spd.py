"""The filter's covariance stays symmetric positive definite at every epoch of a drive with outages.

Every epoch's P reaches the run recorder (``RunRecorder.state_row``, the states.csv row); here each
one is checked with a Cholesky factorisation and its smallest eigenvalue, on the paper drive with
its two GNSS outages (propagation only for 20 s each, then the first fixes after them) and damping.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import PAPER

from fusionkit.engine import recorder
from fusionkit.engine.run import run_config


def test_covariance_is_spd_at_every_epoch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[tuple[float, float, float]] = []  # t, min eigenvalue, max |P - P^T| / max |P|
    original = recorder.RunRecorder.state_row

    def checked(self: recorder.RunRecorder, t: float, x: np.ndarray, P: np.ndarray) -> None:
        np.linalg.cholesky(P)  # raises LinAlgError unless P is positive definite
        seen.append((t, float(np.linalg.eigvalsh(P).min()), float(np.abs(P - P.T).max() / np.abs(P).max())))
        original(self, t, x, P)

    monkeypatch.setattr(recorder.RunRecorder, "state_row", checked)
    report = run_config(PAPER, ["outages=[[285, 305], [418, 438]]"], out_dir=tmp_path)
    t, lam_min, asym = (np.array(c) for c in zip(*seen, strict=True))
    assert len(t) == report["counts"]["epochs"] > 500  # every filter epoch was checked
    assert (lam_min > 0).all()
    assert asym.max() < 1e-12  # symmetric to rounding
    assert report["final_P_symmetric_pd"]
    # the states.csv sigmas are the square roots of the checked diagonals: finite and positive
    table = np.loadtxt(tmp_path / "states.csv", delimiter=",", skiprows=1)
    sig = table[:, 1 + (table.shape[1] - 1) // 2 :]
    assert np.isfinite(sig).all() and (sig > 0).all()
