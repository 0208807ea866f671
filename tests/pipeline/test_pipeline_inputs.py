"""Inputs on different time scales are a one-line error, exit 2 (not a navigation through nothing)."""

from __future__ import annotations

from pathlib import Path

from fusionkit.cli.main import main
from fusionkit.sim.simulate import simulate_from_config, write_drive

ROOT = Path(__file__).resolve().parents[2]


def _drive(tmp_path: Path) -> Path:
    sim = simulate_from_config(ROOT / "configs" / "scenarios" / "paper_drive.yaml", None, 1, duration_s=200.0)
    write_drive(sim, tmp_path / "drive")
    cfg = tmp_path / "files.yaml"
    cfg.write_text(
        f"extends: {ROOT / 'configs' / 'paper_adaptive.yaml'}\n"
        "inputs:\n"
        "  simulate: null\n"
        "  imu: {path: drive/imu.csv}\n"
        "  gps: {path: drive/gps.csv}\n"
        "  odometer: {path: drive/odo.csv}\n"
        "  magnetometer: {path: drive/mag.csv, declination_deg: 4.5}\n"
        "outages: []\n"
    )
    return cfg


def test_streams_on_different_time_scales_are_rejected(tmp_path, capsys):
    cfg = _drive(tmp_path)
    assert main(["run", str(cfg), "--out", str(tmp_path / "ok"), "--set", "output.rate_hz=1"]) == 0
    capsys.readouterr()
    rc = main(["run", str(cfg), "--out", str(tmp_path / "bad"), "--set", "inputs.imu.time_offset_s=1e9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "Traceback" not in err[0]
    assert err[0].startswith(str(tmp_path / "drive" / "gps.csv") + ": inputs.gps: time 0.000..200.000")
    assert "does not overlap" in err[0] and "expected one time scale across streams" in err[0]
