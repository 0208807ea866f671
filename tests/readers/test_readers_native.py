"""fusionkit_csv: the native formats of docs/readers.md (round trips, contract, golden errors)."""

from __future__ import annotations

from pathlib import Path

import fusionkit_builtins.readers as readers
import numpy as np
import pytest
from fusionkit_builtins.readers import CsvParams, FusionkitCsvReader

from fusionkit.errors import InputError
from fusionkit.io.csvio import NATIVE_COLUMNS, write_csv
from fusionkit.testing import check_plugin, check_reader

RNG = np.random.default_rng(7)


def _reader(**kw: object) -> FusionkitCsvReader:
    return FusionkitCsvReader(CsvParams(**kw))


def _imu(n: int = 500, dt: float = 0.01) -> np.ndarray:
    t = 10.0 + dt * np.arange(n)
    return np.column_stack(
        [t, RNG.normal(0, 0.01, (n, 3)), RNG.normal([0, 0, -9.81], 0.05, (n, 3))]
    )


def test_plugin_contract() -> None:
    names = {s.name for s in check_plugin(readers)}
    assert names == {
        "fusionkit_csv", "rtklib_pos", "rtklib_imu", "nmea", "kfgins", "generic_csv", "rosbag", "parquet"
    }


def test_imu_round_trip_and_blocks(tmp_path: Path) -> None:
    a = _imu(1000)
    p = tmp_path / "imu.csv"
    write_csv(p, list(NATIVE_COLUMNS["imu"][0]), a, "%.17g")
    data = check_reader(_reader(), p, "imu", block_rows=128)
    assert np.array_equal(data.t, a[:, 0])
    assert np.array_equal(data.columns["gyro_radps"], a[:, 1:4])
    assert np.array_equal(data.columns["acc_mps2"], a[:, 4:7])
    assert data.meta["rate_hz"] == pytest.approx(100.0)
    assert data.counts == {}


def test_every_stream_round_trips_with_degrees_to_radians(tmp_path: Path) -> None:
    n = 40
    t = np.arange(n) * 1.0
    lat, lon = 45.0 + 1e-4 * RNG.normal(size=n), 16.0 + 1e-4 * RNG.normal(size=n)
    vel = RNG.normal(size=(n, 3))
    rpy = RNG.uniform(-180, 180, (n, 3))
    files = {
        "gps": np.column_stack([t, lat, lon, 100 + t, vel, np.full(n, 7), np.full(n, 1.5)]),
        "odometer": np.column_stack([t, RNG.normal(10, 1, n)]),
        "magnetometer": np.column_stack([t, RNG.normal(20, 5, (n, 3))]),
        "reference": np.column_stack([t, lat, lon, 100 + t, vel, rpy]),
    }
    for stream, a in files.items():
        p = tmp_path / f"{stream}.csv"
        write_csv(p, list(NATIVE_COLUMNS[stream][0]), a, "%.17g")
        d = check_reader(_reader(), p, stream, block_rows=16)
        assert np.array_equal(d.t, t)
        if stream in ("gps", "reference"):
            assert np.allclose(d.columns["lat_rad"], np.deg2rad(lat), rtol=0, atol=1e-15)
            assert np.allclose(d.columns["lon_rad"], np.deg2rad(lon), rtol=0, atol=1e-15)
            assert np.array_equal(d.columns["vel_n_mps"], vel)
        if stream == "reference":
            assert np.allclose(d.columns["rpy_rad"], np.deg2rad(rpy), rtol=0, atol=1e-14)
        if stream == "gps":
            assert np.all(np.isnan(d.columns["pos_std_m"])) and np.all(d.columns["sats"] == 7)
        if stream == "odometer":
            assert np.array_equal(d.columns["speed_mps"], a[:, 1])
        if stream == "magnetometer":
            assert np.array_equal(d.columns["mag_uT"], a[:, 1:4])


def test_gps_optional_std_columns_any_order_and_nan(tmp_path: Path) -> None:
    cols = [
        "pdop",
        "t",
        "lat_deg",
        "lon_deg",
        "h_m",
        "vn_mps",
        "ve_mps",
        "vd_mps",
        "sats",
        "vel_std_mps",
        "pos_std_n_m",
        "pos_std_e_m",
        "pos_std_d_m",
    ]
    rows = [
        "1.2,1,45,16,100,1,2,3,8,0.1,0.5,0.6,0.9",
        "1.3,2,45,16,100,1,2,nan,8,0.1,0.5,0.6,0.9",  # vd missing
        "1.4,3,nan,nan,nan,1,2,3,3,0.1,nan,nan,nan",  # no position
    ]
    p = tmp_path / "gps.csv"
    p.write_text(",".join(cols) + "\n" + "\n".join(rows) + "\n")
    d = check_reader(_reader(), p, "gps")
    assert np.array_equal(d.columns["pdop"], [1.2, 1.3, 1.4])
    assert np.array_equal(d.columns["pos_std_m"][0], [0.5, 0.6, 0.9])
    assert np.array_equal(d.columns["vel_std_mps"][0], [0.1, 0.1, 0.1])
    assert np.isnan(d.columns["vel_n_mps"][1, 2]) and np.isnan(d.columns["lat_rad"][2])


def test_instantaneous_samples_become_interval_averages(tmp_path: Path) -> None:
    # instantaneous rate w(t) = a + b t: the average over (t_{k-1}, t_k] is w at the midpoint
    t = np.arange(200) * 0.01
    w = 0.3 + 2.0 * t
    a = np.column_stack([t, w, -w, 0 * w, 0 * w, 0 * w, np.full_like(t, -9.81)])
    p = tmp_path / "imu.csv"
    write_csv(p, list(NATIVE_COLUMNS["imu"][0]), a, "%.17g")
    d = check_reader(_reader(instantaneous=True), p, "imu", block_rows=50)
    g = d.columns["gyro_radps"]
    assert np.allclose(g[1:, 0], 0.3 + 2.0 * (t[1:] - 0.005), atol=1e-12)
    assert np.allclose(g[1:, 1], -(0.3 + 2.0 * (t[1:] - 0.005)), atol=1e-12)
    assert g[0, 0] == pytest.approx(0.3)  # the first sample has no interval: kept as is
    assert "instantaneous" in d.meta["imu_samples"]
    # a sine: trapezoid increments integrate to the exact angle within O(dt^2)
    w2 = np.sin(3 * t)
    a[:, 1] = w2
    write_csv(p, list(NATIVE_COLUMNS["imu"][0]), a, "%.17g")
    g2 = _reader(instantaneous=True).read(p, "imu").columns["gyro_radps"][:, 0]
    angle = np.sum(g2[1:] * np.diff(t))
    assert angle == pytest.approx((1 - np.cos(3 * t[-1])) / 3, abs=2e-5)


@pytest.mark.parametrize(
    ("text", "stream", "match"),
    [
        (
            "",
            "imu",
            r"^imu\.csv:1: empty file, expected a header line t,gx_radps,gy_radps,gz_radps",
        ),
        (
            "t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2\n1,0,0,0,0,0\n",
            "imu",
            r"^imu\.csv:1: header lacks column 'az_mps2', expected t,gx_radps,",
        ),
        (
            "t,gx,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n",
            "imu",
            r"^imu\.csv:1: unknown column 'gx' in the header, expected t,gx_radps,",
        ),
        (
            "1,0,0,0,0,0,-9.8\n2,0,0,0,0,0,-9.8\n",
            "imu",
            r"^imu\.csv:1: no header line \(the first line is numbers\), expected t,gx_radps",
        ),
        ("t,speed_mps,t\n", "odometer", r"^imu\.csv:1: column 't' appears twice in the header"),
        (
            "t,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,sats,pdop\n1,95,16,0,0,0,0,8,1\n",
            "gps",
            r"^imu\.csv:2: lat_deg 95 out of range, expected -90\.\.90",
        ),
        (
            "t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n"
            + "".join(f"{i * 0.01:.2f},0,0,0,0.1,0,-1.0\n" for i in range(1, 200)),
            "imu",
            r"^imu\.csv:2: accelerometer norm 1\.00 m/s\^2 in the first second, "
            r"expected ~9\.81 m/s\^2 at rest: is the unit g\?",
        ),
        (
            "t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n"
            + "".join(f"{i * 0.01:.2f},0,0,0,0.1,0,-1000\n" for i in range(1, 200)),
            "imu",
            r"^imu\.csv:2: accelerometer norm 1000\.00 .*: is the unit mg\?",
        ),
    ],
)
def test_golden_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str, stream: str, match: str
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("imu.csv").write_text(text)
    with pytest.raises(InputError, match=match):
        _reader().read(Path("imu.csv"), stream)


def test_unit_check_can_be_switched_off_and_options_are_checked(tmp_path: Path) -> None:
    p = tmp_path / "imu.csv"
    p.write_text(
        ",".join(NATIVE_COLUMNS["imu"][0])
        + "\n"
        + "".join(f"{i * 0.01:.2f},0,0,0,0.1,0,-1.0\n" for i in range(1, 20))
    )
    assert len(_reader(check_units=False).read(p, "imu")) == 19
    with pytest.raises(
        InputError, match=r"inputs\.gps\.instantaneous: applies to the imu stream only"
    ):
        _reader(instantaneous=True).read(p, "gps")
    with pytest.raises(InputError, match=r"no such file"):
        _reader().read(tmp_path / "missing.csv", "imu")


def test_skip_mode_counts_reach_the_blocks(tmp_path: Path) -> None:
    a = _imu(300)
    p = tmp_path / "imu.csv"
    write_csv(p, list(NATIVE_COLUMNS["imu"][0]), a, "%.17g")
    lines = p.read_text().splitlines()
    lines[100] = lines[100][: len(lines[100]) // 2]  # a cut line
    lines[200] = lines[199]  # a duplicated line
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"imu\.csv:101: "):
        _reader().read(p, "imu")
    d = _reader(on_bad_line="skip").read(p, "imu")
    assert len(d) == 298
    assert d.counts["skipped_lines"] == 2 and d.counts["non_monotonic"] == 1
    blocks = list(_reader(on_bad_line="skip").iter_blocks(p, "imu", 64))
    assert sum(b.counts.get("skipped_lines", 0) for b in blocks) == 2  # increments per block
