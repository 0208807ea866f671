"""Streams whose times do not (or hardly) meet the IMU's are an error, exit 2; a partial overlap is
a counted warning. The IMU is streamed, so its real span is checked once the stream has ended."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fusionkit.cli.main import main
from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.sim.simulate import simulate_from_config, write_drive

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 200 s simulated paper drive as files (IMU and GPS on 0..200 s)."""
    tmp = tmp_path_factory.mktemp("overlap")
    sim = simulate_from_config(ROOT / "configs" / "scenarios" / "paper_drive.yaml", None, 1, duration_s=200.0)
    write_drive(sim, tmp / "drive")
    cfg = tmp / "files.yaml"
    cfg.write_text(
        f"extends: {ROOT / 'configs' / 'paper_adaptive.yaml'}\n"
        "inputs:\n"
        "  simulate: null\n"
        "  imu: {path: drive/imu.csv}\n"
        "  gps: {path: drive/gps.csv}\n"
        "  odometer: {path: drive/odo.csv}\n"
        "  magnetometer: {path: drive/mag.csv, declination_deg: 4.5}\n"
        "outages: []\n"
        "output: {rate_hz: 1, states: false, gains: false, events: false}\n"
    )
    return cfg


def _run(cfg: Path, out: Path, capsys: pytest.CaptureFixture[str], *sets: str) -> tuple[int, list[str]]:
    argv = ["run", str(cfg), "--out", str(out)]
    for s in sets:
        argv += ["--set", s]
    rc = main(argv)
    return rc, capsys.readouterr().err.strip().splitlines()


def test_gps_that_starts_after_the_imu_ends_is_an_error(drive: Path, tmp_path: Path, capsys) -> None:
    # the case: "GPS epochs 569 (used 0)", a pure-INS trajectory, exit 0; now exit 2
    rc, err = _run(drive, tmp_path / "after", capsys, "inputs.gps.time_offset_s=300")
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0]
    gps = drive.parent / "drive" / "gps.csv"
    assert err[0] == (
        f"{gps}: inputs.gps: time 300.000..500.000 does not overlap {drive.parent / 'drive' / 'imu.csv'} "
        "0.010..200.000, expected one time scale across streams; check time_offset_s and the files"
    )


def test_mostly_no_overlap_is_an_error(drive: Path, tmp_path: Path, capsys) -> None:
    rc, err = _run(drive, tmp_path / "mostly", capsys, "inputs.gps.time_offset_s=190")
    assert rc == 2 and len(err) == 1
    assert err[0].endswith(
        "inputs.gps: time 190.000..390.000 overlaps "
        f"{drive.parent / 'drive' / 'imu.csv'} 0.010..200.000 for only 10.000 s (5.0% of the shorter "
        "span, expected at least 10%); check time_offset_s and the files"
    )


def test_partial_overlap_is_a_counted_warning(drive: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "partial"
    rc = main(["run", str(drive), "--out", str(out), "--set", "inputs.gps.time_offset_s=20"])
    printed = capsys.readouterr().out
    assert rc == 0
    report = json.loads((out / "report.json").read_text())
    # GPS 20..220 s against the IMU's 0.01..200 s: 20 s of GPS is never used (the magnetometer's
    # first sample at 0 s, one IMU interval before the IMU's first, is inside its span)
    assert report["counts"]["outside_imu_span_s"] == {"gps": 20.0}
    assert "inputs.gps: 20 s outside the IMU's time span, not used" in printed
    assert "inputs.gps.outside_imu_span" in [w["kind"] for w in report["warnings"]]


def test_full_overlap_counts_nothing(drive: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "full"
    assert main(["run", str(drive), "--out", str(out)]) == 0
    capsys.readouterr()
    report = json.loads((out / "report.json").read_text())
    assert "outside_imu_span_s" not in report["counts"]


def test_check_coverage_thresholds() -> None:
    assert ts.check_coverage({"imu": (0.0, 100.0), "gps": (0.0, 100.0)}) == {}
    assert ts.check_coverage({"imu": (0.0, 100.0), "gps": (-5.0, 90.0)}) == {"gps": 5.0}
    # a short stream inside a long IMU: fully covered, whatever its length
    assert ts.check_coverage({"imu": (0.0, 1e5), "odometer": (10.0, 20.0)}) == {}
    # within the tolerance (one IMU interval) is inside
    assert ts.check_coverage({"imu": (0.01, 100.0), "gps": (0.0, 100.0)}, tolerance_s=0.015) == {}
    # exactly 10% of the shorter span overlaps: still a (partial) overlap
    assert ts.check_coverage({"imu": (0.0, 100.0), "gps": (90.0, 190.0)}) == {"gps": 90.0}
    with pytest.raises(InputError, match=r"for only 9\.000 s \(9\.0% of the shorter span"):
        ts.check_coverage({"imu": (0.0, 100.0), "gps": (91.0, 191.0)})
    with pytest.raises(InputError, match="does not overlap"):
        ts.check_coverage({"imu": (0.0, 100.0), "gps": (101.0, 191.0)})
