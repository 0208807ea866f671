"""Each error term's statistics, and the independence of the sensors' random streams."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fk_sim_helpers import make_scenario

from fusionkit.eval.allan import analyse_imu
from fusionkit.nav import earth
from fusionkit.nav.sensors import GpsSpec, ImuSpec, SensorsSpec
from fusionkit.sim.simulate import GpsSimulator, ImuCorruptor, simulate_drive, streams_for

DEG = math.pi / 180.0


def corruptor(spec: ImuSpec, seed: int = 0, dt: float = 0.01) -> ImuCorruptor:
    return ImuCorruptor(spec, streams_for(seed, "imu", ImuCorruptor.terms), dt)


def run(c: ImuCorruptor, n: int, dt: float = 0.01, w=None, f=None):
    w = np.zeros((n, 3)) if w is None else w
    f = np.zeros((n, 3)) if f is None else f
    return c.apply(np.full(n, dt), w, f)


def test_simulated_arw_and_vrw_are_recovered_by_allan_within_10_percent():
    sens = SensorsSpec.model_validate(
        {
            "imu": {
                "arw_deg_per_sqrt_h": [0.3, 0.6, 1.2],
                "vrw_mps_per_sqrt_h": 0.1,
                "gyro_bias_deg_per_h": 20,
                "acc_bias_mg": 3,
            }
        }
    )
    res = simulate_drive(make_scenario([{"duration_s": 300}]), sens, seed=5)
    a = analyse_imu(res.imu.t, res.imu.columns["gyro_radps"], res.imu.columns["acc_mps2"])
    np.testing.assert_allclose(a["spec"]["arw_deg_per_sqrt_h"], [0.3, 0.6, 1.2], rtol=0.10)
    np.testing.assert_allclose(a["spec"]["vrw_mps_per_sqrt_h"], [0.1, 0.1, 0.1], rtol=0.10)


def test_turn_on_bias_has_the_specified_sigma_across_seeds():
    spec = ImuSpec(gyro_bias_deg_per_h=[10.0, 20.0, 40.0], acc_bias_mg=2.0)
    b = np.array([corruptor(spec, s).bias_g for s in range(400)]) / (DEG / 3600.0)
    np.testing.assert_allclose(b.std(axis=0), [10.0, 20.0, 40.0], rtol=0.12)
    assert np.all(np.abs(b.mean(axis=0)) < 4 * np.array([10.0, 20.0, 40.0]) / 20.0)
    ba = np.array([corruptor(spec, s).bias_a for s in range(400)]) / 9.80665e-3
    np.testing.assert_allclose(ba.std(axis=0), 2.0, rtol=0.12)
    # a constant bias shows up in the output exactly
    c = corruptor(spec, 3)
    g, a = run(c, 50)
    np.testing.assert_allclose(g, np.tile(c.bias_g, (50, 1)), rtol=0, atol=1e-18)


def test_fixed_errors_are_the_values_themselves():
    spec = ImuSpec(
        error_draw="fixed", gyro_bias_deg_per_h=[36.0, -18.0, 0.0], gyro_scale_ppm=[0, 0, 17200]
    )
    c = corruptor(spec, 11)
    np.testing.assert_allclose(c.bias_g, np.array([36.0, -18.0, 0.0]) * DEG / 3600.0)
    w = np.tile([0.0, 0.0, 0.5], (10, 1))
    g, _ = run(c, 10, w=w)
    np.testing.assert_allclose(g[:, 2], 0.5 * 1.0172, rtol=1e-14)


def test_scale_factor_and_misalignment_form_one_matrix():
    spec = ImuSpec(
        gyro_scale_ppm=3000.0,
        acc_scale_ppm=[100.0, 200.0, 300.0],
        gyro_misalign_mrad=2.0,
        acc_misalign_mrad=[1.0, 0.5, 0.2],
    )
    c = corruptor(spec, 2)
    rng = np.random.default_rng(0)
    w, f = rng.normal(size=(100, 3)), rng.normal(size=(100, 3)) * 5
    g, a = run(c, 100, w=w, f=f)
    m_g = np.eye(3) + np.diag(c.scale_g) + c.mis_g
    np.testing.assert_allclose(g, w @ m_g.T, rtol=0, atol=1e-15)
    assert np.all(np.diag(c.mis_a) == 0.0) and np.count_nonzero(c.mis_a) == 6
    # misalignment elements of a sensing axis (row) have that axis' sigma: check over seeds
    rows = np.array([corruptor(spec, s).mis_a for s in range(300)])
    np.testing.assert_allclose(rows[:, 0, 1:].std(), 1e-3, rtol=0.15)
    np.testing.assert_allclose(rows[:, 2, :2].std(), 0.2e-3, rtol=0.15)


def test_bias_random_walk_variance_grows_linearly():
    k = 30.0  # deg/h/sqrt(h)
    c = corruptor(ImuSpec(gyro_rw_deg_per_h_per_sqrt_h=k, acc_rw_mg_per_sqrt_h=0.5))
    g, a = run(c, 200_000)
    m = 200  # 2 s windows
    inc = g[m::m] - g[:-m:m]
    k_si = k * DEG / 3600.0 / 60.0
    np.testing.assert_allclose(inc.var(axis=0), k_si**2 * m * 0.01, rtol=0.15)
    inc_a = a[m::m] - a[:-m:m]
    np.testing.assert_allclose(inc_a.var(axis=0), (0.5 * 9.80665e-3 / 60.0) ** 2 * 2.0, rtol=0.15)


def test_gauss_markov_drift_std_and_correlation_time():
    # eq. 9: d(w_dr)/dt = -beta w_dr + A sqrt(2 beta) w
    a_dph, tau = 10.0, 20.0
    c = corruptor(
        ImuSpec(rate_hz=1.0, gyro_gm_std_deg_per_h=a_dph, gyro_gm_corr_time_s=tau), 7, dt=1.0
    )
    g, _ = run(c, 200_000, dt=1.0)
    x = g / (DEG / 3600.0)
    np.testing.assert_allclose(x.std(axis=0), a_dph, rtol=0.06)
    lag = int(tau)
    rho = np.mean(x[lag:] * x[:-lag], axis=0) / x.var(axis=0)
    np.testing.assert_allclose(rho, math.exp(-1.0), atol=0.05)


def test_saturation_and_quantisation():
    spec = ImuSpec(
        gyro_range_deg_per_s=20.0,
        acc_range_mps2=20.0,
        gyro_lsb_deg_per_s=0.01,
        acc_lsb_mps2=0.002,
        arw_deg_per_sqrt_h=0.5,
    )
    c = corruptor(spec, 4)
    rng = np.random.default_rng(1)
    w = rng.normal(scale=0.1, size=(5000, 3))
    w[100:120, 2] = 30.0 * DEG
    f = np.tile([0.0, 0.0, -9.81], (5000, 1)) + rng.normal(size=(5000, 3))
    f[200:210, 0] = 25.0
    g, a = c.apply(np.full(5000, 0.01), w, f)
    assert np.abs(g).max() <= 20.0 * DEG + 1e-12 and np.abs(a).max() <= 20.0 + 1e-12
    assert c.saturated >= 30
    q = 0.01 * DEG
    np.testing.assert_allclose(g / q, np.round(g / q), atol=1e-6)
    np.testing.assert_allclose(a / 0.002, np.round(a / 0.002), atol=1e-6)
    # remainder carried: the running sum of the output tracks the (unquantised) input
    ref = corruptor(ImuSpec(acc_range_mps2=20.0), 4)
    _, a_ref = ref.apply(np.full(5000, 0.01), w, f)
    assert np.abs(np.cumsum(a - a_ref, axis=0)).max() <= 0.5 * 0.002 + 1e-9


def test_blocks_give_the_same_imu_errors_as_one_call():
    spec = SensorsSpec.model_validate({"preset": "consumer_mems"}).imu
    w = np.random.default_rng(2).normal(size=(3000, 3))
    one = corruptor(spec, 9).apply(np.full(3000, 0.01), w, w)
    c = corruptor(spec, 9)
    parts = [
        c.apply(np.full(n, 0.01), w[i : i + n], w[i : i + n])
        for i, n in ((0, 1000), (1000, 1), (1001, 1999))
    ]
    np.testing.assert_array_equal(np.vstack([p[0] for p in parts]), one[0])
    np.testing.assert_array_equal(np.vstack([p[1] for p in parts]), one[1])


def _truth(n: int) -> dict[str, np.ndarray]:
    lat = np.full(n, math.radians(45.0))
    return {
        "lat_ant": lat,
        "lon_ant": np.full(n, 0.2),
        "h_ant": np.full(n, 100.0),
        "vel_ant_n": np.zeros((n, 3)),
    }


def _gps_errors(cols: dict[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    tr = _truth(n)
    ned = earth.dlla_to_ned(
        cols["lat_rad"] - tr["lat_ant"],
        cols["lon_rad"] - tr["lon_ant"],
        cols["h_m"] - tr["h_ant"],
        tr["lat_ant"],
        tr["h_ant"],
    )
    return ned, cols["vel_n_mps"]


def test_gps_white_noise_has_the_specified_std():
    spec = GpsSpec(pos_std_m=[2.0, 3.0, 5.0], vel_std_mps=0.1)
    sc = make_scenario([{"duration_s": 1}])
    n = 5000
    cols = GpsSimulator(spec, sc, streams_for(1, "gps", GpsSimulator.terms)).apply(
        np.arange(n) * 1.0, _truth(n)
    )
    ned, vel = _gps_errors(cols, n)
    np.testing.assert_allclose(ned.std(axis=0), [2.0, 3.0, 5.0], rtol=0.05)
    np.testing.assert_allclose(vel.std(axis=0), 0.1, rtol=0.05)
    assert abs(np.corrcoef(ned[1:, 0], ned[:-1, 0])[0, 1]) < 0.05  # white


def test_gps_gauss_markov_noise_is_time_correlated():
    spec = GpsSpec(pos_std_m=2.0, pos_corr_time_s=20.0)
    sc = make_scenario([{"duration_s": 1}])
    n = 40000
    cols = GpsSimulator(spec, sc, streams_for(2, "gps", GpsSimulator.terms)).apply(
        np.arange(n) * 1.0, _truth(n)
    )
    ned, _ = _gps_errors(cols, n)
    np.testing.assert_allclose(ned.std(axis=0), 2.0, rtol=0.08)
    rho = np.mean(ned[20:] * ned[:-20], axis=0) / ned.var(axis=0)
    np.testing.assert_allclose(rho, math.exp(-1.0), atol=0.08)


def test_gps_multipath_window_scales_the_noise():
    sc = make_scenario(
        [{"duration_s": 1}],
        events={"gps": {"multipath": [{"t0_s": 1000, "t1_s": 2999, "scale": 4.0}]}},
    )
    n = 4000
    cols = GpsSimulator(
        GpsSpec(pos_std_m=1.0), sc, streams_for(3, "gps", GpsSimulator.terms)
    ).apply(np.arange(n) * 1.0, _truth(n))
    ned, _ = _gps_errors(cols, n)
    inside = ned[1000:3000].std()
    outside = np.concatenate([ned[:1000], ned[3000:]]).std()
    assert inside / outside == pytest.approx(4.0, rel=0.1)


def test_changing_one_sensor_does_not_change_another_sensors_noise():
    sc = make_scenario([{"duration_s": 20}])
    base = SensorsSpec.model_validate({"preset": "consumer_mems"})
    other = SensorsSpec.model_validate(
        {"preset": "consumer_mems", "gps": {"pos_std_m": 9.0}, "odometer": {"speed_std_mps": 1.0}}
    )
    r1 = simulate_drive(sc, base, 4)
    r2 = simulate_drive(sc, other, 4)
    np.testing.assert_array_equal(r1.imu.columns["gyro_radps"], r2.imu.columns["gyro_radps"])
    np.testing.assert_array_equal(
        r1.magnetometer.columns["mag_uT"], r2.magnetometer.columns["mag_uT"]
    )
    assert not np.array_equal(r1.gps.columns["lat_rad"], r2.gps.columns["lat_rad"])
    # and within the IMU: another ARW leaves the bias draws alone
    r3 = simulate_drive(
        sc,
        SensorsSpec.model_validate({"preset": "consumer_mems", "imu": {"arw_deg_per_sqrt_h": 2.0}}),
        4,
    )
    assert r3.events[0]["gyro_bias_radps"] == r1.events[0]["gyro_bias_radps"]
