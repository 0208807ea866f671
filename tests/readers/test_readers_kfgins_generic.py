"""kfgins and generic_csv: increments vs rates, units, axes, time scales, config errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fusionkit_builtins.readers import (
    GenericCsvParams,
    GenericCsvReader,
    KfGinsParams,
    KfGinsReader,
)
from pydantic import ValidationError

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.testing import check_reader

DATA = Path(__file__).resolve().parents[2] / "data" / "drive_0708"
RNG = np.random.default_rng(11)


def _rates(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = 243000.0 + 0.005 * np.arange(n) + RNG.uniform(-2e-4, 2e-4, n)  # 200 Hz, jittered
    w = np.column_stack([0.1 * np.sin(t), 0.02 * np.ones(n), -0.05 * np.cos(2 * t)])
    f = np.column_stack([0.5 * np.cos(t), 0.1 * np.ones(n), -9.8 + 0.01 * np.sin(t)])
    return t, w, f


# --- kfgins --------------------------------------------------------------------------------------
def test_kfgins_imu_increments_become_rates_that_integrate_back(tmp_path: Path) -> None:
    t, w, f = _rates(2000)
    dt = np.diff(t)
    inc = np.column_stack([t[1:], w[1:] * dt[:, None], f[1:] * dt[:, None]])
    p = tmp_path / "imu.txt"
    np.savetxt(p, np.vstack([[t[0], 0, 0, 0, 0, 0, 0], inc]), fmt="%.17g")  # space separated
    d = check_reader(KfGinsReader(KfGinsParams()), p, "imu", block_rows=300)
    assert np.array_equal(d.t, t[1:])  # the first line only starts the clock
    assert np.allclose(d.columns["gyro_radps"], w[1:], rtol=1e-12, atol=1e-15)
    assert np.allclose(d.columns["acc_mps2"], f[1:], rtol=1e-12, atol=1e-15)
    # the pipeline's increment rate_k * (t_k - t_{k-1}) gives back the file's increments
    assert np.allclose(d.columns["gyro_radps"] * dt[:, None], inc[:, 1:4], rtol=1e-12, atol=1e-18)
    assert d.counts == {"first_increment_dropped": 1}
    assert d.meta["time_scale"] == "gps_week_seconds"
    week = 2374
    u = KfGinsReader(KfGinsParams(time="gpst_unix", gps_week=week)).read(p, "imu")
    assert np.allclose(u.t, ts.week_seconds_to_gpst(week, t[1:]), rtol=0, atol=1e-6)
    assert u.meta["time_scale"] == "gpst_unix"
    with pytest.raises(ValidationError, match="time: gpst_unix needs gps_week"):
        KfGinsParams(time="gpst_unix")


def test_kfgins_gnss_7_and_13_columns_and_reference(tmp_path: Path) -> None:
    n = 10
    t = 243000.0 + np.arange(n)
    lat, lon, h = 30.5 + 1e-5 * np.arange(n), 114.3 + np.zeros(n), 20.0 + np.zeros(n)
    std = np.tile([0.01, 0.02, 0.03], (n, 1))
    p7 = tmp_path / "gnss7.txt"
    np.savetxt(p7, np.column_stack([t, lat, lon, h, std]), fmt="%.10f")
    d = check_reader(KfGinsReader(KfGinsParams()), p7, "gps")
    assert np.allclose(np.rad2deg(d.columns["lat_rad"]), lat) and np.allclose(
        d.columns["pos_std_m"], std
    )
    assert np.all(np.isnan(d.columns["vel_n_mps"]))
    vel = np.tile([1.0, 2.0, -0.1], (n, 1))
    p13 = tmp_path / "gnss13.txt"
    np.savetxt(
        p13, np.column_stack([t, lat, lon, h, vel, std, std / 10]), fmt="%.10f", delimiter=","
    )
    d = KfGinsReader(KfGinsParams()).read(p13, "gps")
    assert np.allclose(d.columns["vel_n_mps"], vel) and np.allclose(
        d.columns["vel_std_mps"], std / 10
    )
    nav = tmp_path / "truth.nav"
    rpy = np.tile([1.0, -2.0, 170.0], (n, 1))
    np.savetxt(nav, np.column_stack([np.zeros(n), t, lat, lon, h, vel, rpy]), fmt="%.10f")
    r = check_reader(KfGinsReader(KfGinsParams()), nav, "reference", block_rows=3)
    assert np.allclose(r.columns["rpy_rad"], np.deg2rad(rpy)) and np.array_equal(r.t, t)


def test_kfgins_golden_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    Path("imu.txt").write_text("1.0 0 0 0 0 0 0\n1.005 0 0 0 0 0 -0.049\n1.005 0 0 0 0 0 -0.049\n")
    with pytest.raises(
        InputError, match=r"^imu\.txt:3: time time=1\.005 repeats line 2, expected strictly"
    ):
        KfGinsReader(KfGinsParams()).read(Path("imu.txt"), "imu")
    Path("imu.txt").write_text("".join(f"{1 + 0.005 * i} 0 0 0 0 0 -0.005\n" for i in range(400)))
    with pytest.raises(
        InputError, match=r"imu\.txt:2: accelerometer norm 1\.00 m/s\^2 .*is the unit g\?"
    ):
        KfGinsReader(KfGinsParams()).read(Path("imu.txt"), "imu")


# --- generic_csv ---------------------------------------------------------------------------------
def _generic(**kw: object) -> GenericCsvReader:
    return GenericCsvReader(GenericCsvParams(**kw))


def test_generic_units_axes_and_time_scale(tmp_path: Path) -> None:
    # a log "time_ms;status;ax;ay;az;gx;gy;gz" in mg and deg/s; sensor x right, y forward, z up
    n = 300
    t_s = 5.0 + 0.01 * np.arange(n)
    f_b = np.column_stack([0.3 * np.ones(n), -0.2 * np.ones(n), -9.80665 * np.ones(n)])  # FRD
    w_b = np.column_stack([0.01 * np.ones(n), 0.02 * np.ones(n), 0.3 * np.ones(n)])
    # body x = sensor y, body y = sensor x, body z = -sensor z  <=>  axes [y, x, -z]
    f_s = np.column_stack([f_b[:, 1], f_b[:, 0], -f_b[:, 2]])
    w_s = np.column_stack([w_b[:, 1], w_b[:, 0], -w_b[:, 2]])
    rows = [
        f"{1000 * t:.3f};OK;" + ";".join(f"{x:.9f}" for x in (*(fa / 9.80665e-3), *np.rad2deg(wa)))
        for t, fa, wa in zip(t_s, f_s, w_s)
    ]
    p = tmp_path / "log.csv"
    p.write_text(
        "# exported by some logger\ntime_ms;status;ax;ay;az;gx;gy;gz\n" + "\n".join(rows) + "\n"
    )
    r = _generic(
        delimiter=";",
        header_lines=2,
        columns={"t": "time_ms", "acc": ["ax", "ay", "az"], "gyro": ["gx", "gy", "gz"]},
        time_unit="ms",
        time_base_s=100.0,
        acc_unit="mg",
        gyro_unit="deg/s",
        axes=["y", "x", "-z"],
    )
    d = check_reader(r, p, "imu", block_rows=64)
    assert np.allclose(d.t, 100.0 + t_s, rtol=0, atol=1e-9)
    assert np.allclose(d.columns["acc_mps2"], f_b, atol=1e-8)
    assert np.allclose(d.columns["gyro_radps"], w_b, atol=1e-10)
    assert d.meta["columns"]["acc"] == ["ax", "ay", "az"]
    # the same by 0-based indices
    r2 = _generic(
        delimiter=";",
        header_lines=2,
        columns={"t": 0, "acc": [2, 3, 4], "gyro": [5, 6, 7]},
        time_unit="ms",
        time_base_s=100.0,
        acc_unit="mg",
        gyro_unit="deg/s",
        axes=["y", "x", "-z"],
    )
    assert np.array_equal(r2.read(p, "imu").columns["acc_mps2"], d.columns["acc_mps2"])


def test_generic_increments_and_gps_enu_velocity(tmp_path: Path) -> None:
    t, w, f = _rates(500)
    dt = np.diff(t)
    p = tmp_path / "inc.csv"
    np.savetxt(
        p,
        np.column_stack([t[1:] * 1e6, np.rad2deg(w[1:] * dt[:, None]), f[1:] * dt[:, None]]),
        fmt="%.17g",
        delimiter=",",
        header="t_us,dax,day,daz,dvx,dvy,dvz",
        comments="",
    )
    d = _generic(
        columns={"t": "t_us", "gyro": ["dax", "day", "daz"], "acc": ["dvx", "dvy", "dvz"]},
        time_unit="us",
        increments=True,
        gyro_unit="deg",
        acc_unit="m/s",
    ).read(p, "imu")
    assert np.allclose(d.columns["gyro_radps"], w[2:], rtol=1e-7, atol=1e-12)  # us time stamps
    assert d.counts == {"first_increment_dropped": 1}
    g = tmp_path / "gps.txt"
    g.write_text("10 45.0 16.0 100 1.0 2.0 0.5 0.3\n11 45.00001 16.0 100 1.0 2.0 0.5 0.3\n")
    gd = check_reader(
        _generic(
            delimiter="whitespace",
            header_lines=0,
            vel_frame="enu",
            columns={"t": 0, "lat": 1, "lon": 2, "h": 3, "vel": [4, 5, 6], "pos_std": 7},
        ),
        g,
        "gps",
    )
    assert np.allclose(gd.columns["vel_n_mps"], [[2.0, 1.0, -0.5]] * 2)  # ENU -> NED
    assert np.allclose(gd.columns["pos_std_m"], 0.3) and np.all(np.isnan(gd.columns["sats"]))


def test_generic_reads_the_raw_drive_0708_log_and_hints_the_unit() -> None:
    cols = {"t": 6, "acc": [0, 1, 2], "gyro": [3, 4, 5]}
    with pytest.raises(
        InputError,
        match=r"imu_1934\.csv:2: accelerometer norm 1\.01 m/s\^2 in the first "
        r"second, expected ~9\.81 m/s\^2 at rest: is the unit g\?",
    ):
        _generic(header_lines=1, columns=cols, time_unit="ms", gyro_unit="deg/s").read(
            DATA / "imu_1934.csv", "imu"
        )
    d = _generic(
        header_lines=1, columns=cols, time_unit="ms", gyro_unit="deg/s", acc_unit="g"
    ).read(DATA / "imu_1934.csv", "imu")
    assert len(d) == 54859 and np.linalg.norm(d.columns["acc_mps2"][:100].mean(0)) == pytest.approx(
        9.93, 0.01
    )


def test_generic_config_errors(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    p.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(
        InputError, match=r"inputs\.odometer\.columns: generic_csv needs the columns of t, speed"
    ):
        _generic().read(p, "odometer")
    with pytest.raises(
        InputError, match=r"inputs\.odometer\.columns\.gyro: not a odometer quantity"
    ):
        _generic(columns={"t": 0, "speed": 1, "gyro": [0, 1, 2]}).read(p, "odometer")
    with pytest.raises(
        InputError, match=r"x\.csv:1: no column 'spd' in the header, expected one of a, b, c"
    ):
        _generic(columns={"t": "a", "speed": "spd"}).read(p, "odometer")
    with pytest.raises(InputError, match=r"columns\.speed: index 5 outside the 3 columns"):
        _generic(columns={"t": 0, "speed": 5}).read(p, "odometer")
    assert _generic(columns={"t": "a", "speed": "c"}, speed_unit="km/h").read(
        p, "odometer"
    ).columns["speed_mps"][0] == pytest.approx(3 / 3.6)
    with pytest.raises(ValidationError, match=r"is a reflection \(left-handed\)"):
        GenericCsvParams(axes=["x", "y", "-z"])
    with pytest.raises(ValidationError, match="axis y appears twice"):
        GenericCsvParams(axes=["x", "y", "-y"])
    with pytest.raises(ValidationError, match="increments: true needs gyro_unit rad|deg"):
        GenericCsvParams(increments=True, gyro_unit="deg/s")
