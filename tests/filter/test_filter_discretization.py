"""Taylor-series discretisation (the hot path) against Van Loan's exact expm."""

from __future__ import annotations

import numpy as np
import pytest
from fk_filter_helpers import STATES, imu_noise, jit_pair, make_nav

from fusionkit._jit import kalman as jk
from fusionkit.nav import attitude
from fusionkit.nav import errormodel as em

SCALE = np.array([1.0] * 3 + [1e-3] * 3 + [1e-5] * 3 + [1e-6, 1e-6, 5.0] + [1e-2] * 3)


def _scaled(A):
    return A * SCALE[None, :] / SCALE[:, None]


def _corr_err(Q, Qref):
    d = np.sqrt(np.outer(np.diag(Qref), np.diag(Qref)))
    return np.max(np.abs(Q - Qref) / d)


def _system(case, frame="body"):
    lat, vel, rpy, f_b = case
    nav = make_nav(lat, vel, rpy)
    f_n = attitude.dcm_from_quat(nav[6:10]) @ np.asarray(f_b)
    F, Qc = em.Stancic15(frame=frame).continuous(nav, f_n, imu_noise())
    return nav, f_n, F, Qc


@pytest.mark.parametrize("case", STATES[1:])
@pytest.mark.parametrize("dt", [0.01, 0.05, 0.25, 1.0])
def test_taylor_matches_van_loan(case, dt):
    _, _, F, Qc = _system(case)
    Phi_r, Qd_r = em.van_loan(F, Qc, dt)
    Phi, Qd = em.taylor_discretize(F, Qc, dt, order=5)
    assert np.max(np.abs(_scaled(Phi) - _scaled(Phi_r))) < 1e-9
    # every covariance entry within 1e-4 of sqrt(Q_ii Q_jj) (5e-5 measured at dt = 1 s)
    assert _corr_err(Qd, Qd_r) < 1e-4
    assert np.min(np.linalg.eigvalsh(Qd / np.sqrt(np.outer(np.diag(Qd), np.diag(Qd))))) > -1e-9


def test_taylor_error_falls_with_order_and_dt():
    _, _, F, Qc = _system(STATES[2])
    for dt in (0.1, 1.0):
        Phi_r, Qd_r = em.van_loan(F, Qc, dt)
        errs, qerrs = [], []
        for order in (2, 3, 4, 5, 6):
            Phi, Qd = em.taylor_discretize(F, Qc, dt, order)
            errs.append(max(np.max(np.abs(_scaled(Phi) - _scaled(Phi_r))), 1e-15))
            qerrs.append(_corr_err(Qd, Qd_r))
        assert all(b <= a for a, b in zip(errs, errs[1:])) and errs[-1] <= 1e-14
        # order 4 still misses the ARW -> tilt -> velocity -> position chain (a dt^5 term):
        # the reason the default order is 5
        assert all(b < a for a, b in zip(qerrs, qerrs[1:]))
        assert qerrs[2] > 1e-2 > 1e-4 > qerrs[3]
    # order 2 is the textbook Qc dt + (F Qc + Qc F') dt^2 / 2
    dt = 0.1
    _, Qd2 = em.taylor_discretize(F, Qc, dt, 2)
    np.testing.assert_allclose(
        Qd2, Qc * dt + (F @ Qc + Qc @ F.T) * dt**2 / 2, rtol=1e-12, atol=1e-30
    )


def test_van_loan_against_closed_form_scalar():
    """1-D Gauss-Markov: Phi = exp(-b dt), Qd = q (1 - exp(-2 b dt)) / (2 b)."""
    b, q, dt = 0.2, 3.0, 0.7
    Phi, Qd = em.van_loan(np.array([[-b]]), np.array([[q]]), dt)
    assert np.isclose(Phi[0, 0], np.exp(-b * dt), rtol=1e-13)
    assert np.isclose(Qd[0, 0], q * (1 - np.exp(-2 * b * dt)) / (2 * b), rtol=1e-12)
    # integrated random walk (constant velocity) : Qd = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    Qc = np.diag([0.0, q])
    Phi, Qd = em.van_loan(F, Qc, dt)
    np.testing.assert_allclose(
        Qd, q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]), rtol=1e-12
    )
    Phi_t, Qd_t = em.taylor_discretize(F, Qc, dt, 3)
    np.testing.assert_allclose(Qd_t, Qd, rtol=1e-12)
    np.testing.assert_allclose(Phi_t, Phi, rtol=1e-14)


@pytest.mark.parametrize("frame", ["body", "ned"])
def test_system_paths_agree(frame):
    nav, f_n, F, Qc = _system(STATES[3], frame)
    noise = imu_noise()
    fast = em.Stancic15(frame=frame).system(nav, f_n, noise, 1.0)
    ref = em.Stancic15(frame=frame, discretization="van_loan").system(nav, f_n, noise, 1.0)
    assert np.max(np.abs(_scaled(fast[0]) - _scaled(ref[0]))) < 1e-9
    assert _corr_err(fast[1], ref[1]) < 1e-4
    # the second call with the same ImuNoise object reuses the packed figures
    again = em.Stancic15(frame=frame).system(nav, f_n, noise, 1.0)
    np.testing.assert_array_equal(again[0], fast[0])


def test_compiled_equals_plain():
    _, _, F, Qc = _system(STATES[1])
    fast, plain = jit_pair(jk.discretize_taylor)
    for order in (1, 3, 5):
        a = fast(F, Qc, 0.5, order)
        b = plain(F, Qc, 0.5, order)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-300)


def _turn(t, w, v=10.0, yaw0=0.3):
    """A level car turning at ``w`` [rad/s]: state and NED specific force at time t."""
    from fusionkit.nav import earth

    yaw = yaw0 + w * t
    nav = make_nav(45.0, [v * np.cos(yaw), v * np.sin(yaw), 0.0], rpy_deg=(0, 0, np.degrees(yaw)))
    g = float(earth.gravity(nav[0], nav[2]))
    a_c = v * w  # centripetal, perpendicular to the velocity
    return nav, np.array([-a_c * np.sin(yaw), a_c * np.cos(yaw), -g])


def _propagate(model, noise, T, nsub, w):
    Phi = np.eye(15)
    h = T / nsub
    for k in range(nsub):
        nav, f_n = _turn((k + 0.5) * h, w)  # mid-interval linearisation point
        Phi = model.system(nav, f_n, noise, h)[0] @ Phi
    return Phi


def test_sub_blocks_keep_the_linearisation_accurate_in_turns():
    """The covariance-rate recommendation of docs/error-model.md.

    One 1 s block linearised at mid-block misstates the velocity sensitivity to gyro drift
    by ~0.18 * turn rate * dt (5 % at 0.3 rad/s); 0.25 s sub-blocks bring it below 0.5 %.
    Truth: 200 sub-steps along the turn.
    """
    model, noise = em.Stancic15(), imu_noise()
    for w, one_max, four_max in ((0.05, 0.015, 1e-3), (0.3, 0.08, 5e-3), (0.6, 0.16, 1e-2)):
        ref = _propagate(model, noise, 1.0, 200, w)
        errs = []
        for nsub in (1, 4):
            Phi = _propagate(model, noise, 1.0, nsub, w)
            errs.append(
                np.linalg.norm(Phi[0:3, 6:9] - ref[0:3, 6:9]) / np.linalg.norm(ref[0:3, 6:9])
            )
        assert errs[0] < one_max and errs[1] < four_max and errs[1] < errs[0] / 10, (w, errs)
