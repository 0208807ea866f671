"""Robustness: NaN IMU samples, a NaN GPS epoch, and the covariance over a long drive.

The file cases run a short native-CSV drive written by the simulator (``write_drive``, what
``fusionkit simulate`` writes) with a few lines corrupted, through ``fusionkit run``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fk_pipeline_helpers import (
    CONFIGS,
    PAPER,
    PAPER_SCENARIO,
    read_events,
    read_report,
    read_table,
    read_trajectory,
    run,
)

import fusionkit.engine.run as pipeline
from fusionkit.cli.main import main

DURATION_S = 240.0  # alignment (180 s) and a minute of driving
NAN_IMU_T = (100.5, 150.25, 200.0, 220.01, 230.77)  # stationary (FINE) and moving (NAV)
NAN_GPS_T = 210.0


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from fusionkit.config.loader import load_config
    from fusionkit.sim.simulate import simulate_from_config, write_drive

    d = tmp_path_factory.mktemp("drive")
    sim = simulate_from_config(PAPER_SCENARIO, load_config(PAPER).model.sensors, 1, DURATION_S)
    write_drive(sim, d)
    return d


def _corrupt(src: Path, dst: Path, times: tuple[float, ...], keep_cols: int) -> int:
    """Copy a native CSV, replacing every column after ``keep_cols`` by NaN on the given times."""
    lines = src.read_text().splitlines()
    hit = 0
    for i in range(1, len(lines)):
        cols = lines[i].split(",")
        if any(abs(float(cols[0]) - t) < 1e-6 for t in times):
            lines[i] = ",".join(cols[:keep_cols] + ["nan"] * (len(cols) - keep_cols))
            hit += 1
    dst.write_text("\n".join(lines) + "\n")
    return hit


def _config(drive: Path, tmp: Path, imu: str, gps: str, imu_opts: dict[str, Any]) -> Path:
    base = yaml.safe_load(PAPER.read_text())
    base.pop("inputs")
    base["inputs"] = {
        "imu": {"path": str(drive / imu) if "/" not in imu else imu, **imu_opts},
        "gps": {"path": gps},
        "odometer": {"path": str(drive / "odo.csv")},
        "magnetometer": {"path": str(drive / "mag.csv"), "declination_deg": 4.5},
        "reference": {"path": str(drive / "truth.csv")},
    }
    base["outages"] = []
    base["output"] = {"rate_hz": 100.0, "gains": False}
    path = tmp / "files.yaml"
    path.write_text(yaml.safe_dump(base))
    return path


def test_nan_imu_lines_are_an_input_error_by_default(drive: Path, tmp_path: Path, capsys: Any) -> None:
    _corrupt(drive / "imu.csv", tmp_path / "imu.csv", NAN_IMU_T, 1)
    cfg = _config(drive, tmp_path, str(tmp_path / "imu.csv"), str(drive / "gps.csv"), {})
    assert main(["run", str(cfg), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "imu.csv:" in err[0] and "Traceback" not in err[0]
    line_no = int(err[0].split("imu.csv:")[1].split(":")[0])
    assert line_no == 1 + round(NAN_IMU_T[0] / 0.01)  # header + rows at 0.01 s, 0.02 s, ...


def test_nan_imu_and_gps_samples_are_dropped_counted_and_absent(drive: Path, tmp_path: Path) -> None:
    n_imu = _corrupt(drive / "imu.csv", tmp_path / "imu.csv", NAN_IMU_T, 1)
    n_gps = _corrupt(drive / "gps.csv", tmp_path / "gps.csv", (NAN_GPS_T,), 1)
    assert (n_imu, n_gps) == (len(NAN_IMU_T), 1)
    cfg = _config(drive, tmp_path, str(tmp_path / "imu.csv"), str(tmp_path / "gps.csv"),
                  {"on_bad_line": "skip"})  # fmt: skip
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    rep = read_report(out)
    assert rep["counts"]["imu_reader"]["non_finite"] == n_imu
    assert rep["counts"]["imu_samples"] == round(DURATION_S * 100) - n_imu
    tr = read_trajectory(out)
    assert len(tr.t) == rep["counts"]["imu_samples"]  # one row per (kept) IMU sample
    assert not np.isin(np.round(tr.t, 2), np.round(NAN_IMU_T, 2)).any()
    # the NaN fix is absent: PRED for that epoch, NAV again at the next fix
    assert rep["aiding"]["gps"]["missing"] == 1
    assert tr.modes_between(NAN_GPS_T - 0.95, NAN_GPS_T - 0.05) == {"NAV"}
    assert tr.modes_between(NAN_GPS_T + 0.005, NAN_GPS_T + 0.995) == {"PRED"}
    assert tr.modes_between(NAN_GPS_T + 1.005, DURATION_S) == {"NAV"}
    # every fix after COARSE (whole seconds) is used but the NaN one
    t_coarse = next(t for t, ev, _ in read_events(out / "events.csv") if ev == "COARSE done")
    assert rep["counts"]["gps_used"] == int(DURATION_S) - math.floor(t_coarse) - 1
    assert rep["metrics"]["whole"]["max_h_m"] < 5.0  # the reference file scores the run
    assert rep["final_P_symmetric_pd"] is True


def test_nonfinite_imu_samples_reaching_the_navigator_are_dropped(monkeypatch: pytest.MonkeyPatch) -> None:
    """A reader that passes NaN through (in memory here): the navigator drops and counts them."""
    real = pipeline.load_inputs
    bad_t = np.array([100.5, 200.0, 230.77])

    def corrupted(asm: Any, *a: Any, **k: Any) -> Any:
        inp = real(asm, *a, **k)
        blocks = list(inp.imu_blocks)
        for b in blocks:
            hit = np.isin(np.round(b.t, 2), bad_t)
            b.columns["gyro_radps"] = b.columns["gyro_radps"].copy()
            b.columns["gyro_radps"][hit, 1] = math.nan
        inp.imu_blocks = iter(blocks)
        return inp

    monkeypatch.setattr(pipeline, "load_inputs", corrupted)
    rep = run(PAPER, None, f"inputs.simulate.duration_s={DURATION_S}")
    assert rep["counts"]["imu_nonfinite"] == len(bad_t)
    assert rep["counts"]["imu_samples"] == round(DURATION_S * 100) - len(bad_t)
    assert rep["metrics"]["whole"]["max_h_m"] < 5.0


def test_covariance_stays_symmetric_positive_definite_over_a_long_drive(tmp_path: Path) -> None:
    rep = run(CONFIGS / "bench.yaml", tmp_path, "output.rate_hz=1", "output.states=true",
              "output.events=true")  # fmt: skip
    assert rep["counts"]["imu_samples"] >= 3600 * 100 - 1
    assert rep["final_P_symmetric_pd"] is True
    st = read_table(tmp_path / "states.csv")
    sig = np.column_stack([v for k, v in st.items() if k.startswith("sigma_")])
    assert np.all(np.isfinite(sig)) and np.all(sig > 0.0)
    late = st["t"] > 600.0
    # bounded: GPS keeps position and velocity sigmas at the metre and decimetre-per-second level
    r = 6.4e6
    assert st["sigma_dlat"][late].max() * r < 5.0 and st["sigma_dVn"][late].max() < 0.3
    assert rep["metrics"]["whole"]["rms_h_m"] < 3.0
    assert not [e for e in read_events(tmp_path / "events.csv") if e[1] == "gate recovery"]
