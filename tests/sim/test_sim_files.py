"""Native files: byte-identical for a seed, different for another, readable, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fusionkit.cli.main import main
from fusionkit.sim.simulate import FILE_NAMES, HEADERS, simulate_drive, write_drive, write_streaming

NAMES = list(FILE_NAMES.values())


def _bytes(d):
    return {n: (d / n).read_bytes() for n in [*NAMES, "scenario.json"]}


@pytest.fixture(scope="module")
def paper_files(tmp_path_factory, paper_scenario):
    a, b, c = (tmp_path_factory.mktemp(x) for x in "abc")
    write_drive(simulate_drive(paper_scenario, None, 7), a)
    write_drive(simulate_drive(paper_scenario, None, 7), b)
    write_drive(simulate_drive(paper_scenario, None, 8), c)
    return a, b, c


def test_same_seed_gives_byte_identical_files(paper_files):
    a, b, _ = paper_files
    assert _bytes(a) == _bytes(b)


def test_another_seed_changes_the_sensors_but_not_the_truth(paper_files):
    a, _, c = paper_files
    ba, bc = _bytes(a), _bytes(c)
    for name in ("imu.csv", "gps.csv", "odo.csv", "mag.csv"):
        assert ba[name] != bc[name], name
    assert ba["truth.csv"] == bc["truth.csv"]


def test_streaming_in_blocks_writes_the_same_bytes(tmp_path, paper_scenario, paper_files):
    a, _, _ = paper_files
    write_streaming(paper_scenario, tmp_path, seed=7, block_s=37.0)
    got = _bytes(tmp_path)
    want = _bytes(a)
    for name in NAMES:
        assert got[name] == want[name], name


def test_headers_and_row_counts(paper_files):
    a, _, _ = paper_files
    for stream, name in FILE_NAMES.items():
        assert (a / name).read_text().splitlines()[0] == HEADERS[stream]
    meta = json.loads((a / "scenario.json").read_text())
    assert meta["seed"] == 7 and meta["duration_s"] == 570.0
    assert meta["files"] == {
        "imu.csv": 57000,
        "gps.csv": 571,
        "odo.csv": 5700,
        "mag.csv": 5701,
        "truth.csv": 57001,
    }
    assert (
        meta["sensors"]["preset"] == "paper"
        and meta["sensors"]["imu"]["gyro_range_deg_per_s"] == 20.0
    )
    kinds = {e["type"] for e in meta["events"]}
    assert {"gps_reduced_sats", "imu_errors", "odometer_errors", "magnetometer_model"} <= kinds


def test_files_read_back_equal_the_streams_in_memory(paper_scenario, paper_files):
    a, _, _ = paper_files
    res = simulate_drive(paper_scenario, None, 7)
    imu = np.loadtxt(a / "imu.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(imu[:, 0], res.imu.t)
    np.testing.assert_allclose(imu[:, 1:4], res.imu.columns["gyro_radps"], rtol=1e-10, atol=1e-20)
    np.testing.assert_allclose(imu[:, 4:7], res.imu.columns["acc_mps2"], rtol=1e-10, atol=1e-20)
    truth = np.loadtxt(a / "truth.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(
        np.radians(truth[:, 1]), res.reference.columns["lat_rad"], atol=1e-11
    )
    from fusionkit_builtins import readers

    from fusionkit.plugin import BuildContext

    rd = readers.FusionkitCsvReader(readers.CsvParams(), BuildContext())
    for stream in ("gps", "odometer", "magnetometer", "reference"):
        got = rd.read(a / FILE_NAMES[stream], stream)
        want = res.streams[stream]
        np.testing.assert_array_equal(got.t, want.t)
        for col, arr in want.columns.items():
            if col in got.columns and col not in ("pos_std_m", "vel_std_mps", "quality"):
                np.testing.assert_allclose(
                    got.columns[col], arr, rtol=0, atol=1e-4, err_msg=col
                )  # file rounding


def test_cli_simulate_with_seed_and_overrides(tmp_path, paper_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            str(paper_path),
            "--out",
            str(out),
            "--seed",
            "3",
            "--set",
            "sensors.imu.arw_deg_per_sqrt_h=0.5",
            "--set",
            "stop_s=60",
        ]
    )
    assert code == 0
    meta = json.loads((out / "scenario.json").read_text())
    assert meta["seed"] == 3 and meta["sensors"]["imu"]["arw_deg_per_sqrt_h"] == 0.5
    assert meta["files"]["imu.csv"] == 6000
    assert "simulated 60 s" in capsys.readouterr().out
