"""Feedback of the estimate into the INS (eqs. 13-15), the sensor-state bookkeeping and P0."""

from __future__ import annotations

import numpy as np
import pytest
from fk_filter_helpers import imu_noise, jit_pair, make_nav

from fusionkit._jit import kalman as jk
from fusionkit.nav import attitude, earth
from fusionkit.nav import errormodel as em


def _random_error(rng, scale=1.0):
    x = np.zeros(15)
    x[0:3] = rng.normal(0, 1.0, 3) * scale
    x[3:6] = rng.normal(0, 0.02, 3) * scale
    x[9:11] = rng.normal(0, 2e-5, 2) * scale
    x[11] = rng.normal(0, 5.0) * scale
    x[6:9] = rng.normal(0, 1e-4, 3)
    x[12:15] = rng.normal(0, 1e-2, 3)
    return x


def _same_nav(a, b, tol=1e-9):
    np.testing.assert_allclose(a[:6], b[:6], rtol=0, atol=tol)
    qa, qb = a[6:10], b[6:10]
    assert min(np.abs(qa - qb).max(), np.abs(qa + qb).max()) < tol


@pytest.mark.parametrize("seed", range(5))
def test_known_error_is_removed_exactly(seed):
    rng = np.random.default_rng(seed)
    nav_true = make_nav(
        rng.uniform(-60, 60), rng.normal(0, 15, 3), rng.uniform(-170, 170, 3) * [0.1, 0.1, 1]
    )
    x = _random_error(rng)
    nav_c = em.apply_error(nav_true, x)
    # the convention: dcm_nb_computed = (I - [phi x]) dcm_nb_true to first order
    Cc = attitude.dcm_from_quat(nav_c[6:10])
    Ct = attitude.dcm_from_quat(nav_true[6:10])
    assert np.abs(Cc @ Ct.T - (np.eye(3) - attitude.skew(x[3:6]))).max() < np.dot(x[3:6], x[3:6])
    _same_nav(em.correct(nav_c, x), nav_true, 1e-12)
    _same_nav(em.Stancic15().correct(nav_c, x), nav_true, 1e-12)
    xe = em.nav_error(nav_c, nav_true)
    np.testing.assert_allclose(xe[em.IDX_NAV], x[em.IDX_NAV], rtol=1e-9, atol=1e-15)
    # compiled == plain
    fast, plain = jit_pair(jk.correct_nav)
    np.testing.assert_allclose(fast(nav_c, x), plain(nav_c, x), rtol=0, atol=1e-15)


def _rk4_ins(nav, f_b, w_b, T, h):
    """Nonlinear INS (nav_rates) by RK4; state (lat, lon, h, v, C)."""
    lat, lon, hh = nav[0:3]
    v = nav[3:6].copy()
    C = attitude.dcm_from_quat(nav[6:10])

    def rates(y):
        lat_, lon_, h_, v_, C_ = y
        p, vr, cr = em.nav_rates(lat_, h_, v_, C_, f_b, w_b)
        return p, vr, cr

    y = [lat, lon, hh, v, C]
    for _ in range(int(round(T / h))):

        def add(y, k, a):
            return [
                y[0] + a * k[0][0],
                y[1] + a * k[0][1],
                y[2] + a * k[0][2],
                y[3] + a * k[1],
                y[4] + a * k[2],
            ]

        k1 = rates(y)
        k2 = rates(add(y, k1, h / 2))
        k3 = rates(add(y, k2, h / 2))
        k4 = rates(add(y, k3, h))
        y = [
            y[0] + h / 6 * (k1[0][0] + 2 * k2[0][0] + 2 * k3[0][0] + k4[0][0]),
            y[1] + h / 6 * (k1[0][1] + 2 * k2[0][1] + 2 * k3[0][1] + k4[0][1]),
            y[2] + h / 6 * (k1[0][2] + 2 * k2[0][2] + 2 * k3[0][2] + k4[0][2]),
            y[3] + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
            y[4] + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]),
        ]
        u, _, vt = np.linalg.svd(y[4])
        y[4] = u @ vt
    out = np.zeros(10)
    out[0:3] = y[0], y[1], y[2]
    out[3:6] = y[3]
    out[6:10] = attitude.quat_from_dcm(y[4])
    return out


def test_eq13_would_count_the_tilt_twice():
    """A tilted INS at rest: the tilt-induced velocity is already in dV; eqs. 14-15 plus the
    attitude reset restore the truth, eq. 13 on top of that does not."""
    nav_true = make_nav(45.0, [0.0, 0.0, 0.0], rpy_deg=(0.0, 0.0, 0.0), h=0.0)
    lat, h = nav_true[0], nav_true[2]
    g = float(earth.gravity(lat, h))
    C = attitude.dcm_from_quat(nav_true[6:10])
    f_b = C.T @ np.array([0.0, 0.0, -g])
    w_b = C.T @ earth.omega_ie_n(lat)
    phi0 = np.array([2e-3, -1e-3, 5e-3])
    x0 = np.zeros(15)
    x0[3:6] = phi0
    T = 10.0
    nav_c = _rk4_ins(em.apply_error(nav_true, x0), f_b, w_b, T, 0.05)
    nav_t = _rk4_ins(nav_true, f_b, w_b, T, 0.05)
    _same_nav(nav_t, nav_true, 1e-9)  # the truth is at rest
    x_true = em.nav_error(nav_c, nav_t)
    # the velocity error already holds the tilt-induced part (eq. 9: dVn' = -f_D phiE = g phiE,
    # dVe' = f_D phiN = -g phiN): the very term eq. 13 subtracts, integrated over T
    assert np.isclose(x_true[0], g * phi0[1] * T, rtol=0.02)
    assert np.isclose(x_true[1], -g * phi0[0] * T, rtol=0.02)
    corrected = em.correct(nav_c, x_true)
    _same_nav(corrected, nav_t, 1e-9)
    # eq. 13 applied as well (with any dt_l) moves the velocity off the truth by g phi dt_l
    twice = corrected.copy()
    dt_l = 1.0
    twice[3] -= g * x_true[4] * dt_l
    twice[4] += g * x_true[3] * dt_l
    assert abs(twice[3] - nav_t[3]) > 0.5 * g * abs(phi0[1])


def test_apply_control_moves_the_error_by_L_u_dt():
    rng = np.random.default_rng(3)
    nav_t = make_nav(30.0, [10.0, -4.0, 0.0])
    x0 = _random_error(rng, 0.1)
    x0[em.IDX_SENSOR] = 0.0
    nav_c = em.apply_error(nav_t, x0)
    u = np.array([0.02, -0.01, 3e-5, -2e-5])
    dt = 0.5
    x1 = em.nav_error(em.apply_control(nav_c, u, dt), nav_t)
    # velocity exact; tilt to second order in (phi, u dt) (rotation composition)
    bound = 2 * np.linalg.norm(x0[3:6]) * np.linalg.norm(u[2:] * dt)
    np.testing.assert_allclose(x1 - x0, em.control_matrix() @ u * dt, rtol=0, atol=bound + 1e-12)


def test_sensor_errors_and_reset():
    rng = np.random.default_rng(4)
    nav = make_nav(30.0, [1.0, 2.0, 0.0], rpy_deg=(3.0, -2.0, 120.0))
    x = _random_error(rng)
    P = np.diag(rng.uniform(0.5, 2.0, 15))
    gb, ab = em.Stancic15().sensor_errors(nav, x)
    np.testing.assert_array_equal(gb, x[6:9])
    np.testing.assert_array_equal(ab, x[12:15])
    gn, an = em.Stancic15(frame="ned").sensor_errors(nav, x)
    C = attitude.dcm_from_quat(nav[6:10])
    np.testing.assert_allclose(C @ gn, x[6:9], rtol=1e-12)
    np.testing.assert_allclose(C @ an, x[12:15], rtol=1e-12)
    x2, P2 = em.Stancic15().reset_sensor_states(x, P)
    assert np.all(x2[em.IDX_SENSOR] == 0) and np.all(x2[em.IDX_NAV] == x[em.IDX_NAV])
    np.testing.assert_array_equal(P2, P)
    assert x2 is not x and P2 is not P


def test_initial_covariance_matches_monte_carlo_of_euler_errors():
    rng = np.random.default_rng(5)
    rpy = np.radians([4.0, -6.0, 130.0])
    nav = make_nav(50.0, [0.0, 0.0, 0.0], rpy_deg=np.degrees(rpy), h=300.0)
    att_std = np.radians([0.3, 0.5, 2.0])
    P = em.Stancic15().initial_covariance(
        imu_noise(), [3.0, 4.0, 6.0], [0.1, 0.2, 0.3], att_std, nav
    )
    N = 20000
    d = rng.normal(0, 1, (N, 3)) * att_std
    q_t = nav[6:10]
    q_c = attitude.quat_from_euler(rpy + d)
    phi = -attitude.rotvec_from_quat(attitude.quat_multiply(q_c, attitude.quat_conjugate(q_t)))
    S = np.cov(phi.T)
    np.testing.assert_allclose(S, P[3:6, 3:6], rtol=0, atol=0.03 * np.max(np.diag(P[3:6, 3:6])))
    np.testing.assert_allclose(np.diag(S), np.diag(P[3:6, 3:6]), rtol=0.05)
    dlat, dlon, dh = earth.ned_to_dlla(np.array([3.0, 4.0, 6.0]), nav[0], nav[2])
    assert np.isclose(np.sqrt(P[9, 9]), dlat) and np.isclose(np.sqrt(P[10, 10]), dlon)
    assert np.isclose(np.sqrt(P[11, 11]), 6.0)
    np.testing.assert_allclose(np.sqrt(np.diag(P[0:3, 0:3])), [0.1, 0.2, 0.3])
    n = imu_noise()
    np.testing.assert_allclose(np.diag(P[6:9, 6:9]), n.gyro_bias_std**2 + n.gyro_gm_std**2)
    np.testing.assert_allclose(np.diag(P[12:15, 12:15]), n.acc_bias_std**2)
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_measured_control_is_the_covariance_of_the_damped_error():
    """PREDICTION damping: d = H x + n, u = -K_d d applied for dt. The true error after the epoch
    is x + L u dt; measured_control's (x, P) must be its mean and covariance (Monte Carlo)."""
    rng = np.random.default_rng(11)
    n = 15
    A = rng.standard_normal((n, n)) * 0.1
    P0 = A @ A.T + np.diag(rng.uniform(0.01, 0.2, n))
    x_hat = rng.standard_normal(n) * 0.05
    L = em.control_matrix()
    K_d = em.control_gain(0.1116, 3.67e-4)[:, [0, 1]]
    H = np.zeros((2, n))
    H[0, 0] = H[1, 1] = 1.0
    H[:, 3:6] = [[0.0, 0.2, 0.5], [-0.2, 0.0, -9.0]]  # the odometer's tilt/heading coupling
    R = np.array([[0.04, 0.01], [0.01, 0.02]])
    dt = 0.9
    x_new, P_new, u = em.measured_control(x_hat, P0, L, K_d, H @ x_hat, H, R, dt)
    np.testing.assert_allclose(u, -K_d @ (H @ x_hat))
    N = 200_000
    x_true = x_hat + rng.multivariate_normal(np.zeros(n), P0, N)
    noise = rng.multivariate_normal(np.zeros(2), R, N)
    d = x_true @ H.T + noise  # what the odometer measures, run by run
    after = x_true - (d @ K_d.T) @ L.T * dt  # + L u dt with u = -K_d d
    err = after - x_new  # the estimate's error
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=5 * np.sqrt(np.diag(P_new) / N).max())
    cov = np.cov(err.T)
    scale = np.sqrt(np.outer(np.diag(P_new), np.diag(P_new)))
    assert np.max(np.abs(cov - P_new) / scale) < 0.02
    assert np.allclose(P_new, P_new.T)
    # without gain nothing moves
    x0, P1, u0 = em.measured_control(x_hat, P0, L, 0 * K_d, H @ x_hat, H, R, dt)
    np.testing.assert_array_equal(x0, x_hat)
    np.testing.assert_allclose(P1, P0)
    assert not u0.any()
