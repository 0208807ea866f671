"""Causality of the forward filter: prefix invariance.

The trajectory up to time t is bit-identical whether the inputs end at t or run on. Checked on the
paper config with simulated files cut at several t (in NAV, inside the outage, just after it), and on
the drive_0708 CI excerpt with every stream cut at several t after reading (its IMU reader fits the
logger's clock over the whole file, so the file itself is not cut: the filter's causality is what is
tested here).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fk_pipeline_helpers import CONFIGS, PAPER, PAPER_SCENARIO, run

import fusionkit.engine.run as pipeline

DURATION_S = 320.0
OUTAGES = [[285.0, 305.0]]
#: in NAV between GNSS fixes; inside the outage (PRED, odometer damping) just after an epoch, before
#: the next odometer sample (a damping that waits for it changes the rows here); 5 ms after the outage
PAPER_CUTS = (250.505, 292.005, 297.05, 305.005)


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from fusionkit.config.loader import load_config
    from fusionkit.sim.simulate import simulate_from_config, write_drive

    d = tmp_path_factory.mktemp("prefix_drive")
    sim = simulate_from_config(PAPER_SCENARIO, load_config(PAPER).model.sensors, 1, DURATION_S)
    write_drive(sim, d)
    return d


def _cut_files(drive: Path, dst: Path, t_cut: float | None) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("imu", "gps", "odo", "mag", "truth"):
        lines = (drive / f"{name}.csv").read_text().splitlines()
        if t_cut is not None:
            lines = [lines[0]] + [ln for ln in lines[1:] if float(ln.split(",", 1)[0]) <= t_cut + 1e-9]
        (dst / f"{name}.csv").write_text("\n".join(lines) + "\n")
    base = yaml.safe_load(PAPER.read_text())
    base.pop("inputs")
    base["inputs"] = {
        "imu": {"path": str(dst / "imu.csv")},
        "gps": {"path": str(dst / "gps.csv")},
        "odometer": {"path": str(dst / "odo.csv")},
        "magnetometer": {"path": str(dst / "mag.csv"), "declination_deg": 4.5},
    }
    base["outages"] = OUTAGES
    base["output"] = {"gains": False}
    cfg = dst / "run.yaml"
    cfg.write_text(yaml.safe_dump(base))
    return cfg


def _rows_until(path: Path, t_cut: float) -> list[str]:
    lines = path.read_text().splitlines()
    return [ln for ln in lines[1:] if float(ln.split(",", 1)[0]) <= t_cut + 1e-9]


def test_paper_forward_trajectory_is_prefix_invariant(drive: Path, tmp_path: Path) -> None:
    full = tmp_path / "full"
    run(_cut_files(drive, tmp_path / "in_full", None), full)
    for t_cut in PAPER_CUTS:
        out = tmp_path / f"cut_{t_cut}"
        run(_cut_files(drive, tmp_path / f"in_{t_cut}", t_cut), out)
        a = _rows_until(full / "trajectory.csv", t_cut)
        b = _rows_until(out / "trajectory.csv", t_cut)
        assert len(a) == len(b) > 0.99 * t_cut * 100
        diff = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
        assert diff is None, f"cut at {t_cut}: row {a[diff]} != {b[diff]}"


def _cut_streams(t_cut: float) -> Any:
    real = pipeline.load_inputs

    def cut(asm: Any, *a: Any, **k: Any) -> Any:
        inp = real(asm, *a, **k)
        blocks = [b.select(b.t <= t_cut + 1e-9) for b in inp.imu_blocks]
        inp.imu_blocks = iter([b for b in blocks if len(b)])
        inp.streams = {n: s.select(s.t <= t_cut + 1e-9) for n, s in inp.streams.items()}
        return inp

    return cut


def test_drive_0708_forward_trajectory_is_prefix_invariant(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ci = CONFIGS / "real" / "drive_0708_ci.yaml"
    full = tmp_path / "full"
    rep = run(ci, full, "output.gains=false")
    windows = rep["outages"]
    assert len(windows) == 2
    fixed = [f"outages={[[a, b] for a, b in windows]}", "outage_protocol=null", "output.gains=false"]
    t_first = float(np.loadtxt(full / "trajectory.csv", delimiter=",", skiprows=1, usecols=[0], max_rows=1))
    # NAV, inside the first outage (PRED), and right after the second ends
    for t_cut in (t_first + 30.013, windows[0][0] + 7.31, windows[1][1] + 0.02):
        monkeypatch.setattr(pipeline, "load_inputs", _cut_streams(t_cut))
        out = tmp_path / f"cut_{t_cut:.3f}"
        run(ci, out, *fixed)
        monkeypatch.undo()
        a = _rows_until(full / "trajectory.csv", t_cut)
        b = _rows_until(out / "trajectory.csv", t_cut)
        assert len(a) == len(b) > 250  # output.rate_hz of the config: 10 Hz
        diff = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
        assert diff is None, f"cut at {t_cut}: row {a[diff]} != {b[diff]}"

