"""drive_0708 on real data: the CI excerpt runs end to end within its error bounds, the mounting
levels the stationary specific force, the outage protocols of docs/real-data.md, and the data properties
that configs/real/drive_0708.yaml is built on (docs/real-data.md).

Truths used: gravity at rest (the specific force of a parked car is ``[0, 0, -g]`` in FRD), the
protocol arithmetic (15 s outages, 30 s of GNSS between, from 40 s), the RTK-fixed positions
withheld during the outages, and
the internal consistency of the GNSS file (position differences against reported velocities).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fusionkit_builtins.readers import RtklibPosParams, RtklibPosReader

from fusionkit.config.loader import load_config
from fusionkit.engine.assembly import assemble
from fusionkit.engine.inputs import load_inputs
from fusionkit.engine.run import run_config
from fusionkit.eval.protocols import DRIVE_0708_15S, DRIVE_0708_30S, resolve_outages
from fusionkit.nav import earth
from fusionkit.nav.attitude import dcm_from_euler
from fusionkit.plugin import StreamData

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs" / "real"
FULL_POS = ROOT / "data" / "drive_0708" / "gnss_1934_sf.pos"
CI = CONFIGS / "drive_0708_ci.yaml"

#: Bounds on the CI excerpt (first 135 s, outages [40, 55] and [85, 100] s after the first GNSS
#: epoch). Measured: end errors 1.1 m and 8.2 m, RMS over both outages 2.6 m (docs/real-data.md);
#: the bounds leave room for navigator changes, not for a broken setup (a wrong mounting, time
#: offset or heading gives tens of metres).
CI_MAX_END_M = 15.0
CI_MEAN_END_M = 8.0
CI_POOLED_RMS_M = 5.0

BASELINE = [  # the plain undamped loosely coupled EKF of drive_0708_undamped.yaml
    "pipeline.error_model.name=conventional15",
    "pipeline.damping.name=none",
    "pipeline.aiding.zupt=null",
    "pipeline.aiding.nhc=null",
]


def _load_streams(config: Path) -> tuple:
    loaded = load_config(config)
    asm = assemble(loaded.model, loaded.registry, loaded.doc.base_dir)
    inputs = load_inputs(asm)
    return StreamData.concat(list(inputs.imu_blocks)), inputs.streams["gps"]


@pytest.fixture(scope="module")
def ci_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("drive_0708_ci")
    report = run_config(CI, out_dir=out)
    return report, out


@pytest.fixture(scope="module")
def ci_streams() -> tuple:
    return _load_streams(CI)


def test_ci_excerpt_runs_end_to_end(ci_run: tuple[dict, Path]) -> None:
    report, out = ci_run
    for name in ("trajectory.csv", "report.json", "resolved.yaml", "provenance.json"):
        assert (out / name).is_file()
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,mode"
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["counts"]["imu_samples"] == report["counts"]["imu_samples"] > 13000
    # every regime was visited; GNSS was withheld in the two outages and otherwise used
    assert all(report["regime_time_s"][m] > 0 for m in ("COARSE", "FINE", "NAV", "PRED"))
    c = report["counts"]
    assert c["gps_withheld"] == 2 * 61  # 4 Hz, both ends inclusive
    assert c["gps_used"] >= 0.95 * (c["gps_epochs"] - c["gps_withheld"] - 53)  # 53 fixes precede navigation
    assert report["final_P_symmetric_pd"]


def test_ci_excerpt_errors_within_bounds(ci_run: tuple[dict, Path], ci_streams: tuple) -> None:
    report, _ = ci_run
    _, gps = ci_streams
    m = report["metrics"]
    assert [round(w["t1"] - w["t0"], 6) for w in m["windows"]] == [15.0, 15.0]
    ends = np.array([w["end_h_m"] for w in m["windows"]])
    assert np.all(ends < CI_MAX_END_M), ends
    assert ends.mean() < CI_MEAN_END_M
    assert m["pooled"]["rms_h_m"] < CI_POOLED_RMS_M
    # scored against the withheld RTK-fixed epochs only (61 per window at 4 Hz; the first window
    # holds the drive's 8 float epochs, 42.5-44.25 s)
    q = gps.columns["quality"]
    fixed = [int(np.sum((gps.t >= w["t0"]) & (gps.t <= w["t1"]) & (q == 1))) for w in m["windows"]]
    assert fixed == [53, 61]
    assert [w["n"] for w in m["windows"]] == fixed


def test_ci_excerpt_beats_plain_undamped_ekf(ci_run: tuple[dict, Path], tmp_path: Path) -> None:
    report, _ = ci_run
    base = run_config(CI, BASELINE, out_dir=None)
    full_p, base_p = report["metrics"]["pooled"], base["metrics"]["pooled"]
    assert full_p["rms_h_m"] < base_p["rms_h_m"]
    assert full_p["end_h_m"] < base_p["end_h_m"]


def test_mounting_levels_stationary_specific_force(ci_streams: tuple) -> None:
    imu, gps = ci_streams
    t = imu.t - gps.t[0]
    still = (t > 4.0) & (t < 34.0)  # the car stands for the first 38 s (GNSS speed < 0.01 m/s)
    v = gps.columns["vel_n_mps"]
    assert np.hypot(v[:, 0], v[:, 1])[(gps.t - gps.t[0]) < 34.0].max() < 0.05
    f = imu.columns["acc_mps2"][still].mean(axis=0)
    g = float(earth.gravity(gps.columns["lat_rad"][0], gps.columns["h_m"][0]))
    # FRD at rest: [0, 0, -g]; what remains is a 1.2 deg street camber (y) and the part's 1.4 %
    # z error (it reads 1.0138 g), both the filter's to estimate
    assert abs(f[0]) < 0.1
    assert abs(f[1]) < 0.3
    assert -g * 1.02 < f[2] < -g * 0.995
    tilt = np.degrees(np.arccos(-f[2] / np.linalg.norm(f)))
    assert tilt < 2.0
    # without the pitch residual the 6.8 deg tilt would show on x: the test can tell
    pitch = np.radians(-6.79)
    flip_only_x = np.cos(pitch) * f[0] - np.sin(pitch) * f[2]
    assert abs(flip_only_x) > 1.0


def test_mounting_chain_is_the_data_sets_transposed_triple() -> None:
    # docs/mounting.md, worked example: the shipped list [[180, 0, 180], [0, 0, 5.35],
    # [0, -6.79, 0]] applied in order equals the original configuration's one triple
    # [180, -6.79, 185.35] in the transposed (Groves-style) convention
    chain = load_config(CONFIGS / "drive_0708.yaml").model.inputs.imu.mounting_rpy_deg
    assert chain == [[180.0, 0.0, 180.0], [0.0, 0.0, 5.35], [0.0, -6.79, 0.0]]
    R = np.eye(3)
    for rpy in chain:
        R = dcm_from_euler(np.radians(rpy)) @ R
    original = dcm_from_euler(np.radians([180.0, -6.79, 185.35])).T
    assert np.allclose(R, original, rtol=0, atol=1e-15)
    wrong_order = dcm_from_euler(np.radians([0.0, -6.79, 5.35]))  # yaw, pitch in one triple
    assert not np.allclose(wrong_order @ dcm_from_euler(np.radians(chain[0])), original, atol=1e-6)


def test_protocol_gives_11_windows_on_full_gnss_span() -> None:
    gps = RtklibPosReader(RtklibPosParams(), None).read(FULL_POS, "gps")
    t0, t1 = float(gps.t[0]), float(gps.t[-1])
    assert t1 - t0 == pytest.approx(549.0)
    w15 = resolve_outages(DRIVE_0708_15S, gps.t)
    assert len(w15) == 11
    assert w15[0][0] == pytest.approx(t0 + 40.0)
    assert all(b - a == pytest.approx(15.0) for a, b in w15)
    assert all(n[0] - p[1] == pytest.approx(30.0) for p, n in zip(w15, w15[1:]))
    assert w15[-1][1] <= t1 - 30.0 + 1e-9 < w15[-1][1] + 45.0  # one more would end too late
    w30 = resolve_outages(DRIVE_0708_30S, gps.t)
    assert len(w30) == 5
    assert all(b - a == pytest.approx(30.0) for a, b in w30)
    assert all(n[0] - p[1] == pytest.approx(60.0) for p, n in zip(w30, w30[1:]))
    # the configs use exactly these protocols
    for name, proto in (
        ("drive_0708.yaml", DRIVE_0708_15S),
        ("drive_0708_30s.yaml", DRIVE_0708_30S),
        ("drive_0708_undamped_30s.yaml", DRIVE_0708_30S),
    ):
        cfg = load_config(CONFIGS / name).model
        assert resolve_outages(dict(cfg.outage_protocol), gps.t) == resolve_outages(proto, gps.t)


def test_gnss_velocity_lags_position(ci_streams: tuple) -> None:
    """The .pos velocities are valid ~0.126 s before their time tags (the positions at them):
    position differences minus the mean reported velocity grow with the acceleration."""
    _, gps = ci_streams
    c = gps.columns
    lat, lon = c["lat_rad"], c["lon_rad"]
    r_m, r_p = earth.radii(lat[0])
    pos = np.column_stack([(lat - lat[0]) * r_m, (lon - lon[0]) * r_p * np.cos(lat[0])])
    v = c["vel_n_mps"][:, :2]
    dt = np.diff(gps.t)[:, None]
    resid = np.diff(pos, axis=0) - 0.5 * (v[1:] + v[:-1]) * dt  # = a * lag * dt for a lagging v
    acc_dt = np.diff(v, axis=0)
    lag = float((acc_dt * resid).sum() / (acc_dt * acc_dt).sum())
    assert 0.09 < lag < 0.16
    explained = 1.0 - np.var(resid - acc_dt * lag) / np.var(resid)
    assert explained > 0.5


def test_ci_excerpt_times_match_the_full_file(ci_streams: tuple) -> None:
    """The excerpt was cut on a tag record (CR LF offsets of the original log): tag_method fit
    times it like the full file, so the CI run is the full run's first 135 s."""
    imu, _ = ci_streams
    full, _ = _load_streams(CONFIGS / "drive_0708.yaml")
    n = len(imu.t)
    assert np.max(np.abs(imu.t - full.t[:n])) < 2e-3
    assert np.array_equal(imu.columns["acc_mps2"], full.columns["acc_mps2"][:n])


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("drive_0708*.yaml")), ids=lambda p: p.name)
def test_real_configs_validate(path: Path) -> None:
    cfg = load_config(path).model
    assert cfg.inputs.imu.format == "rtklib_imu"
    assert cfg.inputs.gps.format == "rtklib_pos"
    assert cfg.outage_protocol is not None
