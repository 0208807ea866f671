"""GPS events and timing, odometer and magnetometer models, against the exact truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fk_sim_helpers import make_scenario

from fusionkit.nav import earth
from fusionkit.nav.sensors import SensorsSpec
from fusionkit.sim.simulate import simulate_drive

MOVING = [
    {"duration_s": 5},
    {"duration_s": 10, "accel_mps2": 1.5},
    {"duration_s": 10, "yaw_rate_dps": 9},
    {"duration_s": 15},
]


def _ref_at(res, t):
    ref = res.reference
    idx = np.searchsorted(ref.t, t - 1e-9)
    assert np.allclose(ref.t[idx], t, atol=1e-9)
    return {k: v[idx] for k, v in ref.columns.items()}


def _pos_err(res, cols, t):
    r = _ref_at(res, t)
    return earth.dlla_to_ned(
        cols["lat_rad"] - r["lat_rad"],
        cols["lon_rad"] - r["lon_rad"],
        cols["h_m"] - r["h_m"],
        r["lat_rad"],
        r["h_m"],
    )


def test_error_free_gps_is_the_truth_and_latency_delays_it():
    sc = make_scenario(MOVING)
    res = simulate_drive(sc, SensorsSpec(), 0)
    g = res.gps
    assert g.t[0] == 0.0 and np.all(np.diff(g.t) == 1.0) and len(g) == 41
    assert np.abs(_pos_err(res, g.columns, g.t)).max() < 1e-9
    lag = simulate_drive(sc, SensorsSpec.model_validate({"gps": {"latency_s": 0.3}}), 0).gps
    assert lag.t[0] == 1.0  # no fix stamped before the latency has passed
    err = _pos_err(res, lag.columns, lag.t - 0.3)
    assert np.abs(err).max() < 1e-6
    np.testing.assert_allclose(
        lag.columns["vel_n_mps"], _ref_at(res, lag.t - 0.3)["vel_n_mps"], atol=1e-12
    )


def test_lever_arm_moves_the_antenna():
    sc = make_scenario(MOVING, gps_lever_arm_m=[1.0, 0.0, -1.5])
    res = simulate_drive(sc, SensorsSpec(), 0)
    err = _pos_err(res, res.gps.columns, res.gps.t)
    r = _ref_at(res, res.gps.t)
    from fusionkit.nav.attitude import dcm_from_euler

    np.testing.assert_allclose(
        err, dcm_from_euler(r["rpy_rad"]) @ np.array([1.0, 0.0, -1.5]), atol=1e-6
    )
    # velocity of the antenna: v + C_nb (w_eb x l); in the 9 deg/s turn the lever adds ~0.16 m/s
    dv = res.gps.columns["vel_n_mps"] - r["vel_n_mps"]
    assert np.abs(dv).max() == pytest.approx(math.radians(9.0) * 1.0, rel=0.05)


def test_scripted_receiver_events(paper_scenario):
    ev = {
        "gps": {
            "outages": [[10, 14]],
            "reduced_sats": [{"t0_s": 20, "t1_s": 25, "sats": 2}],
            "jumps": [{"t0_s": 30, "t1_s": 32, "offset_m": [5.0, -3.0, 1.0]}],
            "outliers": [{"t_s": 35.2, "offset_m": [40.0, 0.0, 0.0]}],
        }
    }
    sc = make_scenario(MOVING, events=ev)
    res = simulate_drive(sc, SensorsSpec(), 0)
    g = res.gps
    assert not np.any((g.t >= 10) & (g.t <= 14)) and len(g) == 41 - 5
    few = (g.t >= 20) & (g.t <= 25)
    assert np.all(g.columns["sats"][few] == 2) and np.all(g.columns["pdop"][few] == 99.99)
    assert np.all(g.columns["sats"][~few] >= 4)
    err = _pos_err(res, g.columns, g.t)
    jump = (g.t >= 30) & (g.t <= 32)
    np.testing.assert_allclose(err[jump], np.tile([5.0, -3.0, 1.0], (3, 1)), atol=1e-6)
    np.testing.assert_allclose(err[g.t == 35.0], [[40.0, 0.0, 0.0]], atol=1e-6)
    rest = ~jump & (g.t != 35.0)
    assert np.abs(err[rest]).max() < 1e-6
    types = [e["type"] for e in res.events]
    assert {"gps_outage", "gps_reduced_sats", "gps_jump", "gps_outlier"} <= set(types)
    nan = simulate_drive(sc, SensorsSpec.model_validate({"gps": {"few_sats": "nan"}}), 0).gps
    assert np.all(np.isnan(nan.columns["lat_rad"][few])) and np.all(
        np.isfinite(nan.columns["lat_rad"][~few])
    )
    # the paper drive: 2 satellites over 320-340 s
    pg = simulate_drive(paper_scenario, None, 1).gps
    win = (pg.t >= 320) & (pg.t <= 340)
    assert np.all(pg.columns["sats"][win] == 2) and np.all(pg.columns["sats"][~win] > 4)
    assert np.all(pg.columns["pdop"][~win] < 4)


def test_random_outliers_are_logged():
    sc = make_scenario([{"duration_s": 400}])
    res = simulate_drive(
        sc, SensorsSpec.model_validate({"gps": {"outlier_prob": 0.05, "outlier_std_m": 50}}), 3
    )
    logged = [e for e in res.events if e["type"] == "gps_outlier"]
    assert 5 <= len(logged) <= 40
    err = _pos_err(res, res.gps.columns, res.gps.t)
    for e in logged:
        np.testing.assert_allclose(err[res.gps.t == e["t_s"]][0], e["offset_m"], atol=1e-6)


def test_odometer_scale_slip_quantisation_and_standstill():
    ev = {"odometer": {"slips": [{"t0_s": 20, "t1_s": 22, "slip": 0.3}]}}
    sc = make_scenario(MOVING, events=ev)
    sens = SensorsSpec.model_validate({"odometer": {"error_draw": "fixed", "scale_error_pct": 1.0}})
    res = simulate_drive(sc, sens, 0)
    o = res.odometer
    assert o.t[0] == pytest.approx(0.1) and np.allclose(np.diff(o.t), 0.1)
    # true mean speed over (t - 0.1, t]: distance between truth rows / 0.1 s
    from fusionkit.sim.trajectory import trajectory_for

    _, blk = trajectory_for(sc)
    d = np.add.reduceat(blk.dist_m, np.arange(0, blk.n, 10)) / 0.1
    slip = np.where((o.t >= 20) & (o.t <= 22), 1.3, 1.0)
    np.testing.assert_allclose(o.columns["speed_mps"], d * 1.01 * slip, rtol=1e-12, atol=1e-12)
    noisy = SensorsSpec.model_validate({"odometer": {"speed_std_mps": 0.2, "quant_mps": 0.05}})
    s = simulate_drive(sc, noisy, 1).odometer.columns["speed_mps"]
    np.testing.assert_allclose(s / 0.05, np.round(s / 0.05), atol=1e-9)
    assert np.all(s[o.t <= 5.0] == 0.0)  # the wheels stand still: no counts, no noise
    moving = (o.t > 6.0) & (slip == 1.0)
    resid = s[moving] - d[moving]
    assert resid.std() == pytest.approx(0.2, rel=0.15)


def test_magnetometer_field_iron_and_noise():
    sc = make_scenario(MOVING)
    sens = SensorsSpec.model_validate(
        {"magnetometer": {"declination_deg": 0.0, "inclination_deg": 60.0, "intensity_uT": 50.0}}
    )
    m = simulate_drive(sc, sens, 0).magnetometer
    np.testing.assert_allclose(np.linalg.norm(m.columns["mag_uT"], axis=1), 50.0, rtol=1e-12)
    # level, heading north at t = 0: body = NED
    np.testing.assert_allclose(
        m.columns["mag_uT"][0], [25.0, 0.0, 50.0 * math.sin(math.radians(60))], atol=1e-12
    )
    iron = SensorsSpec.model_validate(
        {
            "magnetometer": {
                "hard_iron_uT": [3.0, -2.0, 1.0],
                "soft_iron": [[1.1, 0, 0], [0, 0.9, 0], [0, 0, 1]],
                "noise_uT": 0.5,
            }
        }
    )
    m2 = simulate_drive(sc, iron, 2).magnetometer.columns["mag_uT"]
    clean = simulate_drive(sc, SensorsSpec(), 2).magnetometer.columns["mag_uT"]
    resid = m2 - (clean * [1.1, 0.9, 1.0] + [3.0, -2.0, 1.0])
    np.testing.assert_allclose(resid.std(axis=0), 0.5, rtol=0.15)
    assert np.abs(resid.mean(axis=0)).max() < 0.1


def test_saturation_is_reported_for_the_paper_gyro_range():
    sc = make_scenario(
        [{"duration_s": 2}, {"duration_s": 4, "yaw_rate_dps": 30}, {"duration_s": 2}],
        start={"lat_deg": 45.0, "lon_deg": 10.0, "speed_mps": 5.0},
    )
    res = simulate_drive(sc, SensorsSpec.model_validate({"imu": {"gyro_range_deg_per_s": 20.0}}), 0)
    assert np.degrees(res.imu.columns["gyro_radps"][:, 2]).max() == pytest.approx(20.0)
    assert any(e["type"] == "imu_saturation" for e in res.events)


def test_other_rates_and_the_initial_state():
    sc = make_scenario(MOVING[:2])
    sens = SensorsSpec.model_validate(
        {
            "imu": {"rate_hz": 200},
            "gps": {"rate_hz": 5},
            "odometer": {"rate_hz": 50},
            "magnetometer": {"rate_hz": 25},
        }
    )
    res = simulate_drive(sc, sens, 0)
    assert len(res.imu) == 3000 and res.imu.t[0] == 0.005 and res.imu.t[-1] == 15.0
    assert len(res.gps) == 76 and len(res.odometer) == 750 and len(res.magnetometer) == 376
    assert len(res.reference) == 3001
    nav = res.initial_nav()
    np.testing.assert_allclose(nav[:3], [math.radians(45.0), math.radians(10.0), 100.0])
    np.testing.assert_allclose(nav[6:], [1.0, 0.0, 0.0, 0.0], atol=1e-15)
    inc = res.truth_increments
    assert inc["dtheta_b"].shape == (3000, 3) and np.allclose(inc["dt"], 0.005)
