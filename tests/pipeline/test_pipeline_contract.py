"""The run directory contract (docs/config.md, "Output") of ``fusionkit run``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from fk_pipeline_helpers import TRAJECTORY_COLUMNS, read_report, read_table, read_trajectory

from fusionkit.cli.main import main

MODES = {"INIT", "COARSE", "FINE", "NAV", "PRED"}


def test_trajectory_has_exactly_the_contract_columns(paper_run: Path) -> None:
    tr = read_trajectory(paper_run)
    assert tr.header == TRAJECTORY_COLUMNS
    assert set(tr.mode.tolist()) <= MODES
    assert np.all(np.diff(tr.t) > 0)
    assert np.all((tr.rpy_deg[:, 2] >= -180.0) & (tr.rpy_deg[:, 2] < 180.0))
    # the paper drive heads through south (+-180 deg): the column wraps there
    assert np.abs(np.diff(tr.rpy_deg[:, 2])).max() > 300.0
    assert np.all(np.abs(tr.rpy_deg[:, :2]) < 90.0)
    assert np.all(np.isfinite(np.column_stack([tr.t, tr.lat, tr.lon, tr.h, tr.vel, tr.rpy_deg])))
    # output.rate_hz = 10 thins to the first sample of every 0.1 s bin
    assert len(tr.t) == pytest.approx(5700, abs=2)


def test_report_has_the_documented_sections(paper_run: Path) -> None:
    rep = read_report(paper_run)
    for key in ("counts", "regime_time_s", "nis", "rejections", "damping", "metrics"):
        assert key in rep, key
    c = rep["counts"]
    for key in ("gps_epochs", "gps_used", "gps_rejected", "gps_withheld", "imu_samples", "imu_nonfinite"):
        assert isinstance(c[key], int), key
    assert c["imu_samples"] == 57000
    assert set(rep["regime_time_s"]) == MODES
    assert rep["nis"]["gps"]["n"] == c["gps_used"]
    assert {"mean", "rms"} <= set(rep["nis"]["gps"])
    assert isinstance(rep["rejections"], list)
    assert {"k1_per_s", "k2_per_m", "epochs_odometer_damped"} <= set(rep["damping"])
    windows = rep["metrics"]["windows"]
    assert [(w["t0"], w["t1"]) for w in windows] == [(285.0, 305.0), (418.0, 438.0)]
    for w in windows:
        for key in ("rms_n_m", "rms_e_m", "rms_vn_mps", "rms_ve_mps", "max_h_m"):
            assert np.isfinite(w[key]) and w[key] >= 0.0, key


def test_provenance_and_resolved_config(paper_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    prov = json.loads((paper_run / "provenance.json").read_text())
    assert prov["seed"] == 1
    assert {"fusionkit", "python", "numpy", "plugins", "config_sha256", "inputs_sha256"} <= set(prov)
    resolved = paper_run / "resolved.yaml"
    data = yaml.safe_load(resolved.read_text())
    assert data["outages"] == [[285.0, 305.0], [418.0, 438.0]]
    assert data["output"]["rate_hz"] == 10.0
    capsys.readouterr()
    assert main(["validate", str(resolved)]) == 0
    assert capsys.readouterr().out.strip() == "ok (run config)"


def test_optional_tables_have_headers(paper_run: Path) -> None:
    st = read_table(paper_run / "states.csv")
    assert "t" in st and "sigma_dVn" in st and "dlat" in st
    g = read_table(paper_run / "gains.csv")
    assert list(g) == ["t", "k1_per_s", "k2_per_m", "control"]
    assert (paper_run / "events.csv").read_text().startswith("t,event,detail\n")
