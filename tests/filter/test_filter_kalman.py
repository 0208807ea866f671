"""The EKF algebra, the eq. 12 gate, the recovery rule and statistical consistency."""

from __future__ import annotations

import numpy as np
import pytest
from fk_filter_helpers import imu_noise, jit_pair, make_nav

from fusionkit._jit import kalman as jk
from fusionkit.nav import errormodel as em
from fusionkit.nav import kalman as kf


def _spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T + n * np.eye(n))


def _problem(rng, n=15, m=6, p=4):
    x = rng.normal(size=n)
    P = _spd(rng, n)
    Phi = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    Phi[np.abs(Phi) < 0.05] = 0.0  # some sparsity, as in the error model
    Qd = _spd(rng, n, 0.01)
    G = rng.normal(size=(n, p))
    u = rng.normal(size=p)
    H = np.zeros((m, n))
    H[np.arange(m), rng.choice(n, m, replace=False)] = 1.0
    H[0, 3] += 0.5
    R = _spd(rng, m, 0.5)
    z = H @ (Phi @ x + G @ u) + rng.normal(size=m)
    return x, P, Phi, Qd, G, u, z, H, R


def test_epoch_step_equals_predict_update():
    rng = np.random.default_rng(0)
    x, P, Phi, Qd, G, u, z, H, R = _problem(rng)
    xm, Pm = kf.predict(x, P, Phi, Qd, G, u)
    xp, Pp, nu, S = kf.update(xm, Pm, z, H, R)
    xo, Po, shock, acc = kf.epoch_step(x, P, Phi, Qd, G, u, z, H, R, np.inf)
    assert acc
    np.testing.assert_allclose(xo, xp, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Po, Pp, rtol=1e-10, atol=1e-12)
    assert np.isclose(shock, kf.nis(nu, S), rtol=1e-10)
    assert np.array_equal(Po, Po.T)
    # Joseph form == the textbook (I - K H) P for the optimal gain, but stays PSD
    K = Pm @ H.T @ np.linalg.inv(S)
    np.testing.assert_allclose(Pp, (np.eye(15) - K @ H) @ Pm, rtol=1e-8, atol=1e-10)
    # compiled == plain
    fast, plain = jit_pair(jk.epoch_step)
    a = fast(x, P, Phi, Qd, z, H, R, 1e9)
    b = plain(x, P, Phi, Qd, z, H, R, 1e9)
    for v, w in zip(a[:2], b[:2]):
        np.testing.assert_allclose(v, w, rtol=1e-12, atol=1e-13)
    assert a[3] == b[3] and np.isclose(a[2], b[2], rtol=1e-12)


def test_epoch_step_prediction_only_and_rejection():
    rng = np.random.default_rng(1)
    x, P, Phi, Qd, G, u, z, H, R = _problem(rng)
    xm, Pm = kf.predict(x, P, Phi, Qd, G, u)
    xo, Po, shock, acc = kf.epoch_step(x, P, Phi, Qd, G, u, None, None, None)
    assert not acc and shock == 0.0
    np.testing.assert_allclose(xo, xm, rtol=1e-12)
    np.testing.assert_allclose(Po, Pm, rtol=1e-12)
    xo, Po, shock, acc = kf.epoch_step(x, P, Phi, Qd, None, None, z, H, R)
    xm0, _ = kf.predict(x, P, Phi, Qd)
    _, _, nu, S = kf.update(xm0, Pm, z, H, R)
    assert acc and np.isclose(shock, kf.nis(nu, S))
    # a gross outlier: rejected, the prediction is the output (the paper's rule)
    zj = z + 1e3
    xo, Po, shock, acc = kf.epoch_step(x, P, Phi, Qd, G, u, zj, H, R, kf.chi2_threshold(0.999, 6))
    assert not acc and shock > kf.chi2_threshold(0.999, 6)
    np.testing.assert_allclose(xo, xm, rtol=1e-12)
    np.testing.assert_allclose(Po, Pm, rtol=1e-12)
    # a non-positive-definite S is a rejection, not a crash
    xo, Po, shock, acc = kf.epoch_step(x, P, Phi, Qd, G, u, z, H, -1e6 * np.eye(6))
    assert not acc and shock == np.inf


def test_gate_statistic_and_thresholds():
    from scipy.stats import chi2

    for prob, row in kf._CHI2_TABLE.items():
        for d, v in enumerate(row, start=1):
            assert np.isclose(v, chi2.ppf(prob, d), rtol=1e-12)
    assert np.isclose(kf.chi2_threshold(0.97, 12), chi2.ppf(0.97, 12))
    with pytest.raises(ValueError, match="probability"):
        kf.chi2_threshold(1.0, 3)
    nu = np.array([3.0, -1.0])
    S = np.array([[4.0, 1.0], [1.0, 2.0]])
    shock, thr, ok = kf.innovation_gate(nu, S, 0.95)
    assert np.isclose(shock, nu @ np.linalg.inv(S) @ nu)
    assert thr == kf.chi2_threshold(0.95, 2) and ok == (shock <= thr)
    # the printed eq. 12 (S, not S^-1) scales with the filter's own uncertainty
    printed = nu @ S @ nu
    assert np.isclose(nu @ (10 * S) @ nu, 10 * printed)
    assert np.isclose(kf.nis(nu, 10 * S), shock / 10)


def _cv_monte_carlo(n_runs=400, n_steps=60, seed=11):
    """1-D constant velocity, position measured, exact discretisation.

    Returns the run-averaged NEES and NIS per epoch and every Shock value.
    """
    rng = np.random.default_rng(seed)
    dt, q, r = 1.0, 0.05, 1.0
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    Phi, Qd = em.van_loan(F, np.diag([0.0, q]), dt)
    H = np.array([[1.0, 0.0]])
    R = np.array([[r]])
    P0 = np.diag([4.0, 1.0])
    Lq = np.linalg.cholesky(Qd)
    truth = rng.normal(size=(n_runs, 2)) @ np.linalg.cholesky(P0).T
    est = np.zeros((n_runs, 2))
    P = P0.copy()
    nees, nis, shocks = [], [], []
    for _ in range(n_steps):
        truth = truth @ Phi.T + rng.normal(size=(n_runs, 2)) @ Lq.T
        z = truth @ H.T + rng.normal(size=(n_runs, 1)) * np.sqrt(r)
        xs, ns = [], []
        for i in range(n_runs):  # through the compiled per-epoch step, as the navigator does
            xo, Po, shock, acc = kf.epoch_step(est[i], P, Phi, Qd, None, None, z[i], H, R)
            xs.append(xo)
            ns.append(shock)
        est = np.array(xs)
        P = Po
        e = est - truth
        nees.append(np.einsum("ri,ij,rj->r", e, np.linalg.inv(P), e).mean())
        nis.append(np.mean(ns))
        shocks.extend(ns)
    return np.array(nees), np.array(nis), np.array(shocks)


def test_nees_and_nis_consistent_on_a_linear_system():
    n_runs = 400
    nees, nis, shocks = _cv_monte_carlo(n_runs)
    lo, hi = kf.chi2_band(2, n_runs, 0.95)
    inside = np.mean((nees >= lo) & (nees <= hi))
    assert inside >= 0.88, inside  # 95 % expected
    lo1, hi1 = kf.chi2_band(1, n_runs, 0.95)
    assert np.mean((nis >= lo1) & (nis <= hi1)) >= 0.88
    # overall averages, over all runs and epochs
    lo_all, hi_all = kf.chi2_band(2, n_runs * len(nees), 0.99)
    assert lo_all <= nees.mean() <= hi_all
    # NIS RMS of the normalised innovations near 1
    assert abs(np.sqrt(shocks.mean()) - 1.0) < 0.03
    # the gate at 0.99 rejects ~1 % of consistent measurements
    rate = np.mean(shocks > kf.chi2_threshold(0.99, 1))
    assert 0.005 < rate < 0.016


def test_nees_of_the_ins_error_model_with_gps_updates():
    """15 states, GPS position + velocity at 1 Hz: MC NEES in the chi-square band."""
    rng = np.random.default_rng(7)
    nav = make_nav(45.0, [15.0, -8.0, 0.0], rpy_deg=(1.0, -2.0, 60.0))
    f_n = np.array([0.6, -0.4, -9.81])
    noise = imu_noise()
    model = em.Stancic15()
    Phi, Qd = model.system(nav, f_n, noise, 1.0)
    P0 = model.initial_covariance(
        noise, [3.0, 3.0, 5.0], [0.1, 0.1, 0.1], np.radians([0.5, 0.5, 3.0]), nav
    )
    # scale to O(1) numbers for the sampling (the filter itself runs unscaled)
    sd = np.sqrt(np.diag(P0))
    H = np.zeros((6, 15))
    r_m = 6.37e6
    H[0:3, 9:12] = np.diag([r_m, r_m * np.cos(nav[0]), -1.0])  # NED metres from dlat, dlon, dh
    H[3:6, 0:3] = np.eye(3)
    R = np.diag([2.0, 2.0, 4.0, 0.05, 0.05, 0.1]) ** 2

    def sample(cov, n):
        w, V = np.linalg.eigh(cov / np.outer(sd, sd))
        return (rng.normal(size=(n, 15)) * np.sqrt(np.clip(w, 0, None))) @ V.T * sd

    n_runs, n_steps = 200, 100
    truth = sample(P0, n_runs)
    est = np.zeros((n_runs, 15))
    P = P0.copy()
    Lr = np.linalg.cholesky(R)
    nees = []
    for _ in range(n_steps):
        truth = truth @ Phi.T + sample(Qd, n_runs)
        z = truth @ H.T + rng.normal(size=(n_runs, 6)) @ Lr.T
        xm = est @ Phi.T
        xm1, Pm = kf.predict(est[0], P, Phi, Qd)
        S = H @ Pm @ H.T + R
        K = Pm @ H.T @ np.linalg.inv(S)
        est = xm + (z - xm @ H.T) @ K.T
        x1, P, nu, _ = kf.update(xm1, Pm, z[0], H, R)
        np.testing.assert_allclose(x1, est[0], rtol=1e-8, atol=1e-12 * sd.max())
        e = (est - truth) / sd
        Pn = P / np.outer(sd, sd)
        nees.append(np.einsum("ri,ij,rj->r", e, np.linalg.inv(Pn), e).mean())
    nees = np.array(nees)
    lo, hi = kf.chi2_band(15, n_runs, 0.95)
    assert np.mean((nees >= lo) & (nees <= hi)) >= 0.88
    assert np.all(np.linalg.eigvalsh(P / np.outer(sd, sd)) > 0)


def test_gps_jumps_are_rejected_and_recovery_adopts_a_persistent_one():
    rng = np.random.default_rng(9)
    n = 15
    P = np.diag(
        np.r_[
            np.full(3, 0.1**2),
            np.full(3, 1e-6),
            np.full(3, 1e-10),
            np.full(3, 9.0),
            np.full(3, 1e-4),
        ]
    )
    Phi = np.eye(n)
    Qd = np.diag(
        np.r_[
            np.full(3, 1e-4),
            np.full(3, 1e-10),
            np.full(3, 1e-14),
            np.full(3, 0.01),
            np.full(3, 1e-10),
        ]
    )
    H = np.zeros((3, n))
    H[:, 9:12] = np.eye(3)  # position states in metres here (a simplification for the rule)
    R = np.eye(3) * 4.0
    thr = kf.chi2_threshold(0.999, 3)
    for jump in (50.0, 100.0, 500.0):
        z = np.array([jump, 0.0, 0.0]) + rng.normal(0, 2, 3)
        _, _, shock, acc = kf.epoch_step(np.zeros(n), P, Phi, Qd, None, None, z, H, R, thr)
        assert not acc and shock > thr
    # transient: 3 bad epochs then good ones -> never "recover"
    rec = kf.GateRecovery(max_consecutive=5)
    actions = [rec.decide("gps", a).action for a in [False, False, False, True, False]]
    assert actions == ["reject", "reject", "reject", "accept", "reject"]
    # persistent 100 m jump: rejected 5 times, then recover -> accepted, state follows
    rec = kf.GateRecovery(max_consecutive=5)
    x = np.zeros(n)
    Pk = P.copy()
    log = []
    for _ in range(12):
        z = np.array([100.0, 0.0, 0.0]) + rng.normal(0, 2, 3)
        xo, Po, shock, acc = kf.epoch_step(x, Pk, Phi, Qd, None, None, z, H, R, thr)
        d = rec.decide("gps", acc)
        if d.action == "recover":
            xm, Pm = kf.predict(x, Pk, Phi, Qd)
            nu = z - H @ xm
            Pw, alpha = rec.recover(Pm, H, R, nu)
            assert alpha > 1 and np.isclose(kf.nis(nu, H @ Pw @ H.T + R), 3.0, rtol=1e-2)
            xo, Po, _, _ = kf.update(xm, Pw, z, H, R)
        log.append(d.action)
        x, Pk = xo, Po
    assert log[:5] == ["reject"] * 5 and log[5] == "recover"
    assert all(a == "accept" for a in log[6:])
    assert abs(x[9] - 100.0) < 10.0


def test_inflate_to_fit_keeps_correlations():
    rng = np.random.default_rng(2)
    P = _spd(rng, 6)
    H = np.zeros((2, 6))
    H[0, 1] = H[1, 4] = 1.0
    R = np.eye(2) * 0.1
    nu = np.array([40.0, -25.0])
    Pw, alpha = kf.inflate_to_fit(P, H, R, nu, target=2.0, states=[1, 4])
    assert np.isclose(kf.nis(nu, H @ Pw @ H.T + R), 2.0, rtol=1e-2)
    c = lambda A: A / np.sqrt(np.outer(np.diag(A), np.diag(A)))  # noqa: E731
    np.testing.assert_allclose(c(Pw), c(P), rtol=1e-12)
    np.testing.assert_allclose(Pw[[0, 2, 3, 5]][:, [0, 2, 3, 5]], P[[0, 2, 3, 5]][:, [0, 2, 3, 5]])
    assert np.all(np.linalg.eigvalsh(Pw) > 0)
    same, a1 = kf.inflate_to_fit(P, H, R, np.array([0.1, 0.1]), target=2.0)
    assert a1 == 1.0 and np.array_equal(same, P)
