"""A plugin adds an input stream: the ``baro_csv`` reader and the ``barometer`` source.

A simulated paper drive is written to files; a barometer file is made from its truth
(an offset datum, white noise), and the paper pipeline runs with ``inputs.baro`` added.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from fusionkit.errors import InputError

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("drive")
    subprocess.run(
        [sys.executable, "-m", "fusionkit.cli.main", "simulate", str(ROOT / "configs/scenarios/paper_drive.yaml"),
         "--out", str(out), "--seed", "5"],
        check=True, capture_output=True,
    )  # fmt: skip
    truth = np.genfromtxt(out / "truth.csv", delimiter=",", names=True)
    t = truth["t"][::10]  # 10 Hz
    alt = truth["h_m"][::10] - 43.0 + np.random.default_rng(5).normal(0.0, 0.3, len(t))
    np.savetxt(out / "baro.csv", np.column_stack([t, alt]), delimiter=",", header="t,alt_m", comments="", fmt="%.3f")
    return out


def _config(drive: Path, tmp: Path, baro: bool) -> Path:
    cfg = {
        "extends": str(ROOT / "configs/paper_adaptive.yaml"),
        "inputs": {
            "simulate": None,
            "imu": {"path": str(drive / "imu.csv")},
            "gps": {"path": str(drive / "gps.csv")},
            "odometer": {"path": str(drive / "odo.csv")},
            "magnetometer": {"path": str(drive / "mag.csv")},
            "reference": {"path": str(drive / "truth.csv")},
        },
        "outages": [[285, 305], [418, 438]],
    }
    if baro:
        cfg["inputs"]["baro"] = {"path": str(drive / "baro.csv")}  # format: the stream's only reader
        cfg["pipeline"] = {"aiding": {"barometer": {"name": "barometer", "params": {"alt_std_m": 0.3}}}}
    path = tmp / f"run_{baro}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _vertical_rms_in_outages(report: dict) -> float:
    return max(w["rms_v_m"] for w in report["metrics"]["windows"])


def test_a_plugin_stream_is_read_bound_and_used(drive: Path, tmp_path: Path) -> None:
    from fusionkit.engine.run import run_config

    plain = run_config(_config(drive, tmp_path, False), out_dir=None)
    with_baro = run_config(_config(drive, tmp_path, True), out_dir=None)
    counts = with_baro["aiding"]["barometer"]
    assert counts.get("calibrated") == 1 and counts["applied"] > 3800  # 10 Hz over the 390 s of navigation
    assert with_baro["nis"]["barometer"]["mean"] == pytest.approx(1.0, abs=0.5)
    # the height held through the outages (the free vertical channel drifts without it)
    assert _vertical_rms_in_outages(with_baro) < 0.5 * _vertical_rms_in_outages(plain)


def test_the_stream_needs_its_reader(drive: Path, tmp_path: Path) -> None:
    from fusionkit.config.loader import load_config

    path = _config(drive, tmp_path, True)
    load_config(path)  # with the plugin installed: valid
    with pytest.raises(InputError, match=r"inputs\.baro: unknown key"):
        load_config(path, ["pipeline.aiding.barometer=null"], disable=["baro"])


def test_the_source_without_its_stream_is_a_one_line_error(drive: Path, tmp_path: Path) -> None:
    from fusionkit.engine.run import run_config

    path = _config(drive, tmp_path, True)
    with pytest.raises(InputError, match=r"pipeline\.aiding\.barometer: needs the baro stream, but inputs\.baro"):
        run_config(path, ["inputs.baro=null"], out_dir=None)
