"""damped_system() against a Monte Carlo of the continuous damped error system.

Truth: the continuous model x' = F x + L u + w with the control u = -K_d (H_d x_k + n_k) from
a noisy odometer-like velocity measurement at each 1 s block start, held over the block
(zero-order hold, applied continuously), simulated by its exact discretisation (Van Loan's
expm for Phi and Qd, the augmented expm for the input matrix). damped_system() works from
the Taylor-series Phi, Qd of the hot path.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from fk_filter_helpers import imu_noise, make_nav
from scipy.linalg import expm

from fusionkit.nav import attitude
from fusionkit.nav import errormodel as em
from fusionkit.nav import kalman as kf

K1, K2 = 0.0205, 12.35e-6


def _setup():
    nav = make_nav(45.0, [15.0, -8.0, 0.0], rpy_deg=(1.0, -2.0, -28.0))
    f_n = np.array([0.3, -0.2, -9.81])
    model = em.Stancic15(vertical_gain=3.0)  # vertical held: the test is about the horizontal loop
    # A quiet IMU (ARW 0.05 deg/rt-h, calibrated drift 1 deg/h, bias 0.1 mg) and a noisy damping
    # measurement (2 m/s): the regime where the measurement noise fed through the control
    # dominates. (With a raw 2e-4 rad/s drift the damped loop's steady velocity error
    # eps / k2 ~ 16 m/s would dominate everything else.)
    noise = dataclasses.replace(
        imu_noise(),
        gyro_psd=np.full(3, 1.5e-5**2),
        acc_psd=np.full(3, 1e-4**2),
        gyro_bias_std=np.full(3, 5e-6),
        gyro_gm_std=np.full(3, 2e-6),
        acc_bias_std=np.full(3, 1e-3),
        acc_rw_psd=np.full(3, 1e-10),
    )
    F, Qc = model.continuous(nav, f_n, noise)
    L = em.control_matrix()
    K_u = em.control_gain(K1, K2)
    # odometer-derived velocity error: d = dV_NE + (phi x v)_NE + n
    H_d = np.zeros((2, 15))
    H_d[:, 0:2] = np.eye(2)
    H_d[:, 3:6] = -attitude.skew(nav[3:6])[0:2]
    R_d = np.diag([2.0, 2.0]) ** 2
    return nav, f_n, model, noise, F, Qc, L, K_u, H_d, R_d


def _exact_zoh(F, Qc, L, h):
    Phi_h, Qd_h = em.van_loan(F, Qc, h)
    n, p = L.shape
    M = np.zeros((n + p, n + p))
    M[:n, :n] = F
    M[:n, n:] = L
    Gam_h = expm(M * h)[:n, n:]
    return Phi_h, Qd_h, Gam_h


def test_damped_system_matches_monte_carlo():
    rng = np.random.default_rng(200)  # (12 seeds: NEES mean 4.988, sd 0.043, expected 5, 0.041)
    nav, f_n, model, noise, F, Qc, L, K_u, H_d, R_d = _setup()
    dt, n_blocks, n_runs = 1.0, 150, 6000
    Phi, Qd = model.system(nav, f_n, noise, dt)
    Phi_d, Qd_d = em.damped_system(Phi, Qd, L, K_u, H_d, R_d, dt, F=F)
    P0 = model.initial_covariance(
        noise, [3.0, 3.0, 3.0], [0.05, 0.05, 0.05], np.radians([0.01, 0.01, 0.1]), nav
    )
    m0 = np.zeros(15)
    m0[0], m0[1] = 1.0, -0.5
    sd = np.sqrt(np.diag(P0)) + 1e-30

    def factor(cov):  # B with B B' = cov (scaled eigendecomposition: cov is ill-conditioned)
        w, V = np.linalg.eigh(cov / np.outer(sd, sd))
        return (V * np.sqrt(np.clip(w, 0, None))) * sd[:, None]

    def sample(B, n):
        return rng.normal(size=(n, 15)) @ B.T

    Phi_x, Qd_x, Gam_x = _exact_zoh(F, Qc, L, dt)
    K_d = K_u[:, 0:2]
    x = m0 + sample(factor(P0), n_runs)
    Bq = factor(Qd_x)
    mean, P = m0.copy(), P0.copy()
    P_naive = P0.copy()
    for _ in range(n_blocks):
        d = x @ H_d.T + rng.normal(size=(n_runs, 2)) * np.sqrt(np.diag(R_d))
        u = -d @ K_d.T
        x = x @ Phi_x.T + u @ Gam_x.T + sample(Bq, n_runs)
        mean = Phi_d @ mean
        P = Phi_d @ P @ Phi_d.T + Qd_d
        # without the measurement-noise term L K R K' L' (control treated as noise-free)
        Pd_naive = Phi_d @ P_naive @ Phi_d.T + Qd
        P_naive = Pd_naive
    S = np.cov(x.T)
    damped = [0, 1, 3, 4, 5]  # dVn dVe phiN phiE phiD
    ratio = np.diag(S)[damped] / np.diag(P)[damped]
    assert np.all(np.abs(ratio - 1) < 0.08), ratio  # 6000 runs: sampling spread ~1.8 %
    for i in (9, 10):  # position errors integrate the damped velocity errors
        assert abs(S[i, i] / P[i, i] - 1) < 0.08
    # the means follow x <- Phi_d x (the measured d is spent on the control)
    se = np.sqrt(np.diag(S) / n_runs)
    assert np.all(np.abs(x.mean(0) - mean)[damped] < 4 * se[damped])
    # run-averaged NEES of the damped states in the chi-square band
    e = (x - mean)[:, damped]
    Pi = np.linalg.inv(P[np.ix_(damped, damped)])
    nees = np.einsum("ri,ij,rj->r", e, Pi, e).mean()
    lo, hi = kf.chi2_band(len(damped), n_runs, 0.99)
    assert lo <= nees <= hi
    # leaving out L K_d R K_d' L' makes the velocity covariance far too small
    assert np.all(np.diag(S)[[0, 1]] / np.diag(P_naive)[[0, 1]] > 1.5)


def test_damped_system_reduces_to_plain_without_gain_and_checks_shapes():
    nav, f_n, model, noise, F, Qc, L, K_u, H_d, R_d = _setup()
    Phi, Qd = model.system(nav, f_n, noise, 1.0)
    Pd, Qdd = em.damped_system(Phi, Qd, L, np.zeros((4, 15)), H_d, R_d, 1.0)
    np.testing.assert_array_equal(Pd, Phi)
    np.testing.assert_allclose(Qdd, Qd, rtol=0, atol=0)
    n, p = L.shape
    M = np.zeros((n + p, n + p))
    M[:n, :n] = F
    M[:n, n:] = L
    G_exact = expm(M)[:n, n:]
    G = em.discrete_control(Phi, L, 1.0, F=F)
    np.testing.assert_allclose(G, G_exact, rtol=1e-9, atol=1e-12 * np.abs(G_exact).max())
    np.testing.assert_allclose(
        model.control_input(nav, f_n, noise, 1.0), G_exact, rtol=1e-9, atol=1e-12
    )
    # without F: the trapezoid, exact to second order; its error is
    # sum_k>=2 F^k L dt^(k+1) (1/(2 k!) - 1/(k+1)!) = F^2 L dt^3 / 12 + F^3 L dt^4 / 24 + ...
    from math import factorial

    Gt = em.discrete_control(Phi, L, 1.0)
    err = sum(
        np.linalg.matrix_power(F, k) @ L * (1 / (2 * factorial(k)) - 1 / factorial(k + 1))
        for k in range(2, 9)
    )
    np.testing.assert_allclose(Gt - G_exact, err, rtol=0, atol=1e-9 * np.abs(G_exact).max())
    # impulse at the block start: Phi L dt
    np.testing.assert_allclose(em.discrete_control(Phi, L, 1.0, application="impulse"), Phi @ L)
    import pytest

    with pytest.raises(ValueError, match="meas_states"):
        em.damped_system(Phi, Qd, L, K_u, H_d, R_d, 1.0, meas_states=[0])


def test_system_control_returns_system_and_exact_gamma():
    nav, f_n, model, noise, F, Qc, L, K_u, H_d, R_d = _setup()
    for dt in (0.25, 1.0):
        Phi, Qd, G = model.system_control(nav, f_n, noise, dt)
        Phi2, Qd2 = model.system(nav, f_n, noise, dt)
        np.testing.assert_array_equal(Phi, Phi2)
        np.testing.assert_array_equal(Qd, Qd2)
        G_exact = _exact_zoh(F, Qc, L, dt)[2]
        np.testing.assert_allclose(G, G_exact, rtol=1e-9, atol=1e-13 * np.abs(G_exact).max())
    _, _, G0 = em.Conventional15().system_control(nav, f_n, noise, 1.0)
    assert G0.shape == (15, 4) and not np.any(G0)
