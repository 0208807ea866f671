"""Fixtures of the fuzzing suite: small base files of every reader's format (the drive_0708 ones are
the real files), and the example budget.

``FUSIONKIT_FUZZ_EXAMPLES=N`` sets the examples per test (CI: the default below; the tests of the
whole real IMU file and of the config loader a fifth of it); a long run:
``FUSIONKIT_FUZZ_EXAMPLES=2000 pytest tests/fuzz``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, settings

ROOT = Path(__file__).resolve().parents[2]
DRIVE = ROOT / "data" / "drive_0708"

#: Examples per fuzz test in CI (each test's time is bounded by this, not by a clock).
CI_EXAMPLES = 25

settings.register_profile(
    "fusionkit",
    max_examples=int(os.environ.get("FUSIONKIT_FUZZ_EXAMPLES", CI_EXAMPLES)),
    deadline=None,  # a read takes ms; the first call of a compiled parser longer
    derandomize=not os.environ.get("FUSIONKIT_FUZZ_EXAMPLES"),  # CI: the same examples every run
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
    phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink],  # no slow "explain" phase
)
settings.load_profile("fusionkit")


def _native(base: Path) -> dict[str, Path]:
    n = 200
    t = 100.0 + 0.01 * np.arange(1, n + 1)
    rng = np.random.default_rng(3)
    imu = np.column_stack(
        [t, 1e-3 * rng.standard_normal((n, 3)), [0.1, 0.0, -9.8] + 0.01 * rng.standard_normal((n, 3))]
    )
    files = {"imu": base / "imu.csv"}
    np.savetxt(
        files["imu"],
        imu,
        delimiter=",",
        fmt="%.6f",
        comments="",
        header="t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2",
    )
    tg = 100.0 + np.arange(1, 21, dtype=float)
    gps = np.column_stack(
        [
            tg,
            45.0 + 1e-6 * tg,
            7.6 + 1e-6 * tg,
            250 + 0 * tg,
            1 + 0 * tg,
            0 * tg,
            0 * tg,
            12 + 0 * tg,
            1.1 + 0 * tg,
        ]
    )
    files["gps"] = base / "gps.csv"
    np.savetxt(
        files["gps"],
        gps,
        delimiter=",",
        fmt="%.9f",
        comments="",
        header="t,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,sats,pdop",
    )
    to = 100.0 + 0.1 * np.arange(1, 41)
    files["odometer"] = base / "odo.csv"
    np.savetxt(
        files["odometer"],
        np.column_stack([to, 1 + 0 * to]),
        delimiter=",",
        fmt="%.4f",
        comments="",
        header="t,speed_mps",
    )
    files["magnetometer"] = base / "mag.csv"
    np.savetxt(
        files["magnetometer"],
        np.column_stack([to, 20 + 0 * to, 1 + 0 * to, 40 + 0 * to]),
        delimiter=",",
        fmt="%.4f",
        comments="",
        header="t,mx_uT,my_uT,mz_uT",
    )
    return files


@pytest.fixture(scope="session")
def bases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Base files by ``reader:stream``: native CSVs, kfgins, generic CSV, NMEA, and the real
    drive_0708 IMU (with its time-tag file) and RTKLIB .pos files."""
    base = tmp_path_factory.mktemp("fuzz_bases")
    out = {f"fusionkit_csv:{k}": v for k, v in _native(base).items()}
    # kfgins: increments, space separated, the first line starts the clock
    n = 200
    t = 243000.0 + 0.005 * np.arange(n)
    inc = np.column_stack([t, np.full((n, 3), 1e-5), np.tile([0.0, 0.0, -0.049], (n, 1))])
    out["kfgins:imu"] = base / "imu.txt"
    np.savetxt(out["kfgins:imu"], inc, fmt="%.10g")
    # generic_csv: ';' separated, milliseconds, mg and deg/s
    g = base / "log.csv"
    rows = [f"{1000 + 10 * k};{k % 7 * 0.1:.3f};0.2;-0.1;5;-3;-1000" for k in range(200)]
    g.write_text("time_ms;gx;gy;gz;ax;ay;az\n" + "\n".join(rows) + "\n")
    out["generic_csv:imu"] = g
    # NMEA: the reader tests' epochs (GGA, RMC, VTG, GST, GSA with checksums)
    import importlib.util

    spec = importlib.util.spec_from_file_location("fk_nmea_t", ROOT / "tests/readers/test_readers_nmea.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    nmea = base / "log.nmea"
    nmea.write_text("\r\n".join(ln for k in range(20) for ln in mod._epoch(k)) + "\r\n")
    out["nmea:gps"] = nmea
    # drive_0708: the real files, whole (the time tags are tied to the IMU file's bytes)
    imu = base / "imu_1934.csv"
    imu.write_bytes((DRIVE / "imu_1934.csv").read_bytes())
    (base / "imu_1934.csv.tag").write_bytes((DRIVE / "imu_1934.csv.tag").read_bytes())
    out["rtklib_imu:imu"] = imu
    pos = base / "gnss_1934_sf.pos"
    pos.write_bytes((DRIVE / "gnss_1934_sf.pos").read_bytes())
    out["rtklib_pos:gps"] = pos
    return out
