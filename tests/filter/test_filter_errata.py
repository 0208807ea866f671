"""Errata of eqs. 2 and 4 proven from independent truths (docs/paper-errata.md, items 1-2)."""

from __future__ import annotations

import numpy as np

from fusionkit.nav import attitude, earth


def test_eq2_nav_frame_update_is_the_conjugate():
    """At rest on the rotating Earth the attitude stays put only with dm = conj(exp(zeta/2))."""
    lat = np.radians(45.0)
    q = attitude.quat_from_euler(np.radians([3.0, -2.0, 70.0]))
    C = attitude.dcm_from_quat(q)
    w_in = earth.omega_ie_n(lat)  # at rest: omega_in = omega_ie
    w_ib_b = C.T @ w_in  # what the gyros measure
    dt, n = 1.0, 3600
    q_conj, q_plain = q.copy(), q.copy()
    dm_conj = attitude.quat_conjugate(attitude.quat_from_rotvec(w_in * dt))
    dm_plain = attitude.quat_from_rotvec(w_in * dt)
    for _ in range(n):
        dl = attitude.quat_from_rotvec(w_ib_b * dt)  # eq. 1: Q^P = Q^F * dlambda
        q_conj = attitude.quat_multiply(dm_conj, attitude.quat_multiply(q_conj, dl))  # eq. 2
        q_plain = attitude.quat_multiply(dm_plain, attitude.quat_multiply(q_plain, dl))
    err = lambda a: np.linalg.norm(  # noqa: E731
        attitude.rotvec_from_quat(attitude.quat_multiply(a, attitude.quat_conjugate(q)))
    )
    assert err(q_conj) < 1e-12
    assert np.isclose(err(q_plain), 2 * earth.OMEGA_IE * n * dt, rtol=1e-3)


def test_eq4_transport_rate_down_component():
    """[omega_en x] = C_ne d/dt(C_en) along an east-north motion, from the ECEF geometry."""
    lat0, lon0, h = np.radians(50.0), np.radians(10.0), 200.0
    vn, ve = 12.0, 25.0
    r_m, r_p = earth.radii(lat0)

    def pos(t):
        return lat0 + vn / (r_m + h) * t, lon0 + ve / ((r_p + h) * np.cos(lat0)) * t

    e = 1e-2
    c_ne = earth.dcm_ecef_to_ned(*pos(0.0))
    d_en = (earth.dcm_ecef_to_ned(*pos(e)).T - earth.dcm_ecef_to_ned(*pos(-e)).T) / (2 * e)
    W = c_ne @ d_en
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    assert np.isclose(w[2], -ve * np.tan(lat0) / (r_p + h), rtol=1e-6)  # printed: +
    np.testing.assert_allclose(w, earth.omega_en_n(lat0, h, [vn, ve, 0.0]), rtol=1e-5)
