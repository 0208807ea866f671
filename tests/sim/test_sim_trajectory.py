"""The exact trajectory: strapdown closure, kinematic identities, block invariance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fk_sim_helpers import make_scenario

from fusionkit.nav import earth, strapdown
from fusionkit.nav.attitude import dcm_from_euler
from fusionkit.sim.trajectory import Trajectory, trajectory_for


def _ins_errors(blk, cfg=None):
    out = np.empty((blk.n, 10))
    strapdown.propagate(blk.nav(0), blk.dt, blk.dtheta_b, blk.dvel_b, out=out, cfg=cfg)
    ned = earth.dlla_to_ned(
        out[:, 0] - blk.lat[1:],
        out[:, 1] - blk.lon[1:],
        out[:, 2] - blk.h[1:],
        blk.lat[1:],
        blk.h[1:],
    )
    return ned, out[:, 3:6] - blk.vel_n[1:]


def test_pure_ins_on_exact_paper_drive_stays_within_centimetres(paper_scenario):
    # The error-free increments of the whole 9.5-min drive, propagated by the paper's
    # 4-sample coning strapdown, reproduce the truth (free vertical channel included).
    _, blk = trajectory_for(paper_scenario)
    assert blk.n == 57000
    ned, dv = _ins_errors(blk)
    assert np.abs(ned).max() < 0.02  # metres, over 570 s
    assert np.abs(dv).max() < 1e-4  # m/s


def test_ins_error_shrinks_with_rate_so_it_is_the_algorithm_not_the_truth():
    sc = make_scenario(
        [
            {"duration_s": 5},
            {"duration_s": 6, "accel_mps2": 2.0},
            {"duration_s": 9, "yaw_rate_dps": 12},
            {"duration_s": 20},
        ],
        roll_from_lateral=-0.07,
    )
    errs = []
    for rate in (100.0, 400.0):
        blk = Trajectory(sc, rate).whole()
        _, dv = _ins_errors(blk, strapdown.StrapdownConfig(low_rate_ratio=1))
        errs.append(np.abs(dv).max())
    # second-order algorithm error: 16x smaller at 4x the rate (an error of the truth would not be)
    assert errs[1] < errs[0] / 8.0


def test_stationary_imu_reads_earth_rate_and_gravity():
    sc = make_scenario(
        [{"duration_s": 2}],
        start={
            "lat_deg": 45.0,
            "lon_deg": 10.0,
            "h_m": 100.0,
            "heading_deg": 30.0,
            "pitch_deg": 2.0,
            "roll_deg": -1.5,
        },
    )
    blk = Trajectory(sc).whole()
    c_bn = dcm_from_euler(np.radians([-1.5, 2.0, 30.0])).T
    lat = math.radians(45.0)
    w = c_bn @ earth.omega_ie_n(lat)
    f = c_bn @ -earth.gravity_n(lat, 100.0)
    np.testing.assert_allclose(blk.dtheta_b / blk.dt[:, None], np.tile(w, (blk.n, 1)), atol=1e-18)
    np.testing.assert_allclose(blk.dvel_b / blk.dt[:, None], np.tile(f, (blk.n, 1)), atol=1e-12)
    assert np.abs(blk.lat - lat).max() == 0.0 and np.abs(blk.h - 100.0).max() == 0.0


def test_segments_change_speed_and_heading_by_value_times_duration():
    sc = make_scenario(
        [
            {"duration_s": 3},
            {"duration_s": 8, "accel_mps2": 1.25},
            {"duration_s": 9, "yaw_rate_dps": 10},
            {"duration_s": 5, "accel_mps2": -2.0},
            {"duration_s": 4},
        ],
        ramp_s=1.5,
    )
    blk = Trajectory(sc).whole()
    assert blk.speed[-1] == pytest.approx(10.0 - 10.0, abs=1e-12)
    i = int(round(20.0 * 100))  # end of the turn segment (t = 20 s): 10 m/s, +90 deg
    assert blk.speed[i] == pytest.approx(10.0, abs=1e-12)
    assert math.degrees(blk.rpy[-1, 2]) == pytest.approx(90.0, abs=1e-9)
    # the distance of the odometer increments equals the integral of speed (trapezoid check)
    assert blk.dist_m.sum() == pytest.approx(np.trapezoid(blk.speed, blk.t), rel=1e-6)


def test_position_is_the_integral_of_velocity():
    sc = make_scenario(
        [
            {"duration_s": 2},
            {"duration_s": 10, "accel_mps2": 2.0},
            {"duration_s": 20, "yaw_rate_dps": 6, "pitch_rate_dps": 0.2},
        ]
    )
    blk = Trajectory(sc).whole()
    ned = earth.lla_to_ned(blk.lat, blk.lon, blk.h, blk.lat[0], blk.lon[0], blk.h[0])
    # central differences of the exact positions against the analytic velocity (small trajectory:
    # the local NED frame at the start is within ~1e-5 rad of the current one)
    v_fd = (ned[2:] - ned[:-2]) / (blk.t[2:] - blk.t[:-2])[:, None]
    dcm0 = earth.dcm_ecef_to_ned(blk.lat[0], blk.lon[0])
    dcm = earth.dcm_ecef_to_ned(blk.lat[1:-1], blk.lon[1:-1])
    v_local = np.einsum("ij,nkj,nk->ni", dcm0, dcm, blk.vel_n[1:-1])
    np.testing.assert_allclose(v_fd, v_local, atol=2e-4)


def test_coordinated_turn_has_no_lateral_specific_force():
    sc = make_scenario(
        [{"duration_s": 2, "accel_mps2": 0.0}, {"duration_s": 30, "yaw_rate_dps": 9}],
        start={"lat_deg": 45.0, "lon_deg": 10.0, "speed_mps": 20.0},
        roll_from_lateral=1.0,
    )
    blk = Trajectory(sc).whole()
    f = blk.dvel_b / blk.dt[:, None]
    steady = blk.t[1:] > 10.0
    # lateral acceleration 20 * 0.157 = 3.1 m/s^2 banked away: only g0-vs-g and Earth terms remain
    assert np.abs(f[steady, 1]).max() < 0.01
    assert math.degrees(blk.rpy[-1, 0]) == pytest.approx(
        math.degrees(math.atan(20 * math.radians(9) / 9.80665)), rel=1e-9
    )


def test_blocks_reproduce_the_whole_trajectory(paper_scenario):
    tr = Trajectory(paper_scenario)
    whole = tr.whole()
    parts = list(tr.blocks(7003))
    lat = np.concatenate([whole.lat[:1], *[b.lat[1:] for b in parts]])
    h = np.concatenate([whole.h[:1], *[b.h[1:] for b in parts]])
    np.testing.assert_allclose(lat, whole.lat, rtol=0, atol=1e-13)
    np.testing.assert_allclose(h, whole.h, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        np.concatenate([b.dvel_b for b in parts]), whole.dvel_b, rtol=0, atol=1e-15
    )


def test_trajectory_does_not_depend_on_the_seed_and_is_cached(paper_scenario):
    _, a = trajectory_for(paper_scenario)
    _, b = trajectory_for(paper_scenario.model_copy(update={"seed": 99}))
    assert a is b


def test_stop_s_truncates_and_extends_by_repeating():
    sc = make_scenario(
        [
            {"duration_s": 4, "accel_mps2": 1.0},
            {"duration_s": 4, "accel_mps2": -1.0},
            {"duration_s": 2},
        ]
    )
    short = Trajectory(sc.model_copy(update={"stop_s": 5.0})).whole()
    long = Trajectory(sc.model_copy(update={"stop_s": 25.0})).whole()
    assert short.n == 500 and long.n == 2500
    base = Trajectory(sc).whole()
    np.testing.assert_array_equal(long.dvel_b[:1000], base.dvel_b)
    np.testing.assert_allclose(long.speed[1000:2001], base.speed, atol=1e-12)  # second lap
