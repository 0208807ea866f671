"""fusionkit.mounting: conventions (analytic) and the drive_0708 mounting on real data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fusionkit_builtins.readers import (
    RtklibImuParams,
    RtklibImuReader,
    RtklibPosParams,
    RtklibPosReader,
)

from fusionkit.mounting import (
    apply_mounting,
    lever_arm_pos_n,
    lever_arm_vel_n,
    mounting_dcm,
    offset_llh,
    rotation_rpy,
    rpy_list_from_transposed,
)

DATA = Path(__file__).resolve().parents[2] / "data" / "drive_0708"

#: drive_0708 in fusionkit's convention: axis flip, then the residual yaw, then pitch
DRIVE_0708_MOUNTING = [[180.0, 0.0, 180.0], [0.0, 0.0, 5.35], [0.0, -6.79, 0.0]]


def test_single_rotations_are_active_and_compose_in_order() -> None:
    x, y, z = np.eye(3)
    assert np.allclose(rotation_rpy([0, 0, 90]) @ x, y)  # yaw +90: x -> y
    assert np.allclose(rotation_rpy([0, 90, 0]) @ x, -z)  # pitch +90: nose up
    assert np.allclose(rotation_rpy([90, 0, 0]) @ y, z)  # roll +90: right wing down
    r = rotation_rpy([10, 20, 30])
    assert np.allclose(
        r, rotation_rpy([0, 0, 30]) @ rotation_rpy([0, 20, 0]) @ rotation_rpy([10, 0, 0])
    )
    lst = [[10, 0, 0], [0, 20, 0], [0, 0, 30]]
    assert np.allclose(mounting_dcm(lst), r)  # applied in order: roll first, then pitch, yaw
    assert np.allclose(
        mounting_dcm(lst[::-1]),
        rotation_rpy([10, 0, 0]) @ rotation_rpy([0, 20, 0]) @ rotation_rpy([0, 0, 30]),
    )
    assert np.allclose(mounting_dcm([180, 0, 180]), np.diag([-1.0, 1.0, -1.0]))


def test_apply_mounting_rotates_rows_and_keeps_norms() -> None:
    rng = np.random.default_rng(4)
    g, a = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    gb, ab = apply_mounting(g, a, DRIVE_0708_MOUNTING)
    R = mounting_dcm(DRIVE_0708_MOUNTING)
    assert np.allclose(gb, (R @ g.T).T) and np.allclose(ab, (R @ a.T).T)
    assert np.allclose(np.linalg.norm(ab, axis=1), np.linalg.norm(a, axis=1))
    g1, a1 = apply_mounting(g[0], a[0], [0, 0, 0])
    assert np.array_equal(g1, g[0]) and np.array_equal(a1, a[0])


def test_transposed_convention_matches_groves_style_code() -> None:
    # rtklibexplorer/GNSS_IMU: C = Euler_to_CTM(rpy) = (Rz Ry Rx)^T, f_b = C f_imu
    rpy = [180.0, -6.79, 185.35]
    C = rotation_rpy(rpy).T
    assert np.allclose(mounting_dcm(rpy_list_from_transposed(rpy)), C, atol=1e-14)
    assert np.allclose(mounting_dcm(DRIVE_0708_MOUNTING), C, atol=1e-14)


def test_lever_arm_helpers_analytic() -> None:
    yaw90 = rotation_rpy([0, 0, 90])
    lever = np.array([1.0, 0.0, -0.5])  # 1 m forward, 0.5 m up
    assert np.allclose(lever_arm_pos_n(yaw90, lever), [0.0, 1.0, -0.5])  # heading east
    w = np.array([0.0, 0.0, 0.2])  # turning right at 0.2 rad/s
    assert np.allclose(lever_arm_vel_n(np.eye(3), w, lever), [0.0, 0.2, 0.0])
    batch = lever_arm_pos_n(np.stack([np.eye(3), yaw90]), lever)
    assert batch.shape == (2, 3) and np.allclose(batch[1], [0.0, 1.0, -0.5])
    lat, lon, h = offset_llh(
        np.deg2rad(40.0), np.deg2rad(-105.0), 1600.0, np.array([100.0, 50.0, -2.0])
    )
    assert (np.rad2deg(lat) - 40.0) * 111_030 == pytest.approx(100.0, rel=2e-3)
    assert (np.rad2deg(lon) + 105.0) * 111_320 * np.cos(np.deg2rad(40.0)) == pytest.approx(
        50.0, rel=3e-3
    )
    assert h == pytest.approx(1602.0)


@pytest.fixture(scope="module")
def drive() -> tuple[object, object]:
    imu = RtklibImuReader(RtklibImuParams()).read(DATA / "imu_1934.csv", "imu")
    gps = RtklibPosReader(RtklibPosParams()).read(DATA / "gnss_1934_sf.pos", "gps")
    return imu, gps


def test_drive_0708_stationary_specific_force_points_up(drive: tuple) -> None:
    imu, _ = drive
    still = imu.t < imu.t[0] + 30.0  # the first ~38 s are stationary
    acc = imu.columns["acc_mps2"][still]
    raw = acc.mean(axis=0)
    assert raw[2] > 9.5  # sensor z up: +1 g at rest
    _, f_b = apply_mounting(imu.columns["gyro_radps"][still], acc, DRIVE_0708_MOUNTING)
    f = f_b.mean(axis=0)
    assert abs(f[0]) < 0.05 and abs(f[1]) < 0.3 and -10.1 < f[2] < -9.6  # ~[0, 0, -g]
    _, f_flip = apply_mounting(acc, acc, [180, 0, 180])  # without the residual pitch
    assert f_flip.mean(axis=0)[0] < -1.0  # 6.8 deg of tilt puts 1.16 m/s^2 on x


def _regress(imu: object, gps: object, rpy: list) -> tuple[float, float]:
    """Slopes of body f_x and f_y on GNSS along-track acceleration (straight driving)."""
    t, acc = imu.t, imu.columns["acc_mps2"]  # type: ignore[attr-defined]
    tg, v = gps.t, gps.columns["vel_n_mps"]  # type: ignore[attr-defined]
    _, f_b = apply_mounting(acc, acc, rpy)
    cs = np.vstack([np.zeros(3), np.cumsum(f_b, axis=0)])
    i0, i1 = np.searchsorted(t, tg - 0.125), np.searchsorted(t, tg + 0.125)
    ok = (i1 > i0) & (tg > t[0] + 1) & (tg < t[-1] - 1)
    fs = (cs[i1] - cs[i0]) / np.maximum(i1 - i0, 1)[:, None]
    speed = np.hypot(v[:, 0], v[:, 1])
    yaw = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    along, lat = np.gradient(speed, tg), speed * np.gradient(yaw, tg)
    ok &= speed > 3.0
    X = np.column_stack([along[ok], lat[ok], np.ones(ok.sum())])
    cx = np.linalg.lstsq(X, fs[ok, 0], rcond=None)[0]
    cy = np.linalg.lstsq(X, fs[ok, 1], rcond=None)[0]
    return float(cx[0]), float(cy[0])


def test_drive_0708_forward_acceleration_shows_on_body_x(drive: tuple) -> None:
    imu, gps = drive
    sx, sy = _regress(imu, gps, DRIVE_0708_MOUNTING)
    assert 0.9 < sx < 1.2  # forward acceleration on x
    assert abs(np.degrees(np.arctan2(sy, sx))) < 2.5  # residual yaw misalignment small
    sx0, sy0 = _regress(imu, gps, [[180, 0, 180], [0, -6.79, 0]])  # without the yaw residual
    assert abs(np.degrees(np.arctan2(sy0, sx0))) > 4.0
    sxm, sym = _regress(imu, gps, [[180, 0, 180], [0, 0, -5.35], [0, -6.79, 0]])  # wrong sign
    assert abs(np.degrees(np.arctan2(sym, sxm))) > 8.0


def test_same_convention_as_the_attitude_module_and_the_pipeline() -> None:
    from fusionkit.nav.attitude import dcm_from_euler

    rpy = np.array([12.0, -34.0, 156.0])
    assert np.allclose(rotation_rpy(rpy), dcm_from_euler(np.deg2rad(rpy)), atol=1e-14)
    R = np.eye(3)
    for r in DRIVE_0708_MOUNTING:  # how the pipeline composes mounting_rpy_deg lists
        R = dcm_from_euler(np.radians(np.asarray(r, float))) @ R
    assert np.allclose(mounting_dcm(DRIVE_0708_MOUNTING), R, atol=1e-14)
