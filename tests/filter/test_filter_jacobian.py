"""F of eq. 9 against a numerical Jacobian of the continuous strapdown dynamics.

Truth: the error rate of a computed state ``true (+) x`` (``delta = computed - true``,
``dcm_nb_computed = exp(-[phi x]) dcm_nb_true``, measured IMU = true + sensor errors)
driven by the nonlinear ``nav_rates``; its central-difference Jacobian at ``x = 0``.
The conventional model is that Jacobian exactly; the Stancic model differs only in the
entries eq. 9 neglects (dR/dlat, dg/dlat), by no more than those terms' size.
"""

from __future__ import annotations

import numpy as np
import pytest
from fk_filter_helpers import STATES, imu_noise, jit_pair, make_nav

from fusionkit._jit import kalman as jk
from fusionkit.nav import attitude, earth
from fusionkit.nav import errormodel as em

BETA = np.array([1 / 300.0, 1 / 200.0, 1 / 100.0])
#: central-difference steps per state (dV m/s, phi rad, drift rad/s, dlat/dlon rad, dh m, B m/s^2)
STEPS = np.array([1e-2] * 3 + [1e-5] * 3 + [1e-5] * 3 + [1e-5, 1e-5, 10.0] + [1e-2] * 3)
#: typical state magnitudes, to compare entries of very different units on one scale
SCALE = np.array([1.0] * 3 + [1e-3] * 3 + [1e-5] * 3 + [1e-6, 1e-6, 5.0] + [1e-2] * 3)


def error_rate(nav_true, f_b, w_b, x, body_frame: bool) -> np.ndarray:
    lat, lon, h = nav_true[0:3]
    v = nav_true[3:6]
    C = attitude.dcm_from_quat(nav_true[6:10])
    bg = x[6:9]
    ba = x[12:15]
    if body_frame:
        dg_b, da_b = bg, ba
    else:  # NED sensor states: the body error whose NED projection they are
        dg_b, da_b = C.T @ bg, C.T @ ba
    Cc = attitude.dcm_from_rotvec(-x[3:6]) @ C
    p_t, v_t, c_t = em.nav_rates(lat, h, v, C, f_b, w_b)
    p_c, v_c, c_c = em.nav_rates(lat + x[9], h + x[11], v + x[0:3], Cc, f_b + da_b, w_b + dg_b)
    E_dot = c_c @ C.T + Cc @ c_t.T
    phi_dot = (
        -np.array([E_dot[2, 1] - E_dot[1, 2], E_dot[0, 2] - E_dot[2, 0], E_dot[1, 0] - E_dot[0, 1]])
        / 2
    )
    out = np.zeros(15)
    out[0:3] = v_c - v_t
    out[3:6] = phi_dot
    out[6:9] = -BETA * bg
    out[9:12] = p_c - p_t
    return out


def numerical_jacobian(nav, f_b, w_b, body_frame: bool) -> np.ndarray:
    J = np.zeros((15, 15))
    for j in range(15):
        e = np.zeros(15)
        e[j] = STEPS[j]
        J[:, j] = (
            error_rate(nav, f_b, w_b, e, body_frame) - error_rate(nav, f_b, w_b, -e, body_frame)
        ) / (2 * STEPS[j])
    return J


def scaled(A: np.ndarray) -> np.ndarray:
    return A * SCALE[None, :] / SCALE[:, None]


def _case(lat, vel, rpy, f_b):
    nav = make_nav(lat, vel, rpy)
    C = attitude.dcm_from_quat(nav[6:10])
    w_b = np.array([0.02, -0.05, 0.3])  # body rates (do not enter F, but exercise the truth)
    f_b = np.asarray(f_b, dtype=float)
    return nav, C @ f_b, f_b, w_b


@pytest.mark.parametrize("case", STATES)
@pytest.mark.parametrize("body_frame", [True, False])
def test_conventional_is_the_exact_jacobian(case, body_frame):
    nav, f_n, f_b, w_b = _case(*case)
    J = numerical_jacobian(nav, f_b, w_b, body_frame)
    F = em._f_matrix(nav, f_n, BETA, body_frame, 0.0, True)
    d = np.abs(scaled(J) - scaled(F))
    tol = 1e-7 * np.abs(scaled(F)).max() + 1e-6 * np.abs(scaled(F))
    assert np.all(d <= tol), np.unravel_index(np.argmax(d - tol), d.shape)
    if body_frame:
        Fc = em.F_conventional(nav, f_n, BETA)
        np.testing.assert_array_equal(Fc, F)


# Entries where eq. 9's neglect of dR/dlat and dg/dlat shows: the dlat column of the
# velocity, tilt and position rows.
NEGLECTED = {(r, 9) for r in (0, 1, 2, 3, 4, 5, 9, 10)}


@pytest.mark.parametrize("case", STATES)
@pytest.mark.parametrize("body_frame", [True, False])
def test_stancic_differs_only_by_the_neglected_terms(case, body_frame):
    nav, f_n, f_b, w_b = _case(*case)
    lat, h = nav[0], nav[2]
    J = numerical_jacobian(nav, f_b, w_b, body_frame)
    F = em.F_stancic(nav, f_n, BETA, body_frame)
    d = np.abs(J - F)
    dsc = np.abs(scaled(J) - scaled(F))
    tol = 1e-7 * np.abs(scaled(F)).max() + 1e-6 * np.abs(scaled(F))
    for i in range(15):
        for j in range(15):
            if (i, j) not in NEGLECTED:
                assert dsc[i, j] <= tol[i, j], (i, j)
    # Bounds of the neglected terms: relative radius change 3 e^2 |sin cos| / W^2 times the
    # transport-rate terms (|V|/R^2 per unit R), and |dg/dlat| <= g (k + e^2/2) |sin 2 lat|.
    r_m, r_p = earth.radii(lat)
    s, c = np.sin(lat), np.cos(lat)
    e2 = earth.E2_WGS84
    drel = 3 * e2 * abs(s * c) / (1 - e2 * s * s)  # (dR/dlat)/R bound
    speed = np.linalg.norm(nav[3:6]) + 1e-12
    rate_bound = speed / (r_m + h) * drel / max(c, 1e-3) ** 2
    dg_bound = 1.01 * earth.gravity(lat, h) * (earth.K_SOMIGLIANA + e2 / 2) * abs(np.sin(2 * lat))
    v_bound = speed * rate_bound
    for i, j in NEGLECTED:
        bound = {0: v_bound, 1: v_bound, 2: v_bound + dg_bound}.get(i, rate_bound)
        numerical = tol[i, j] * SCALE[i] / SCALE[j]  # the test's own tolerance, unscaled
        assert d[i, j] <= 1.01 * bound + numerical, (i, j, d[i, j], bound)
    if abs(s * c) > 0.1:  # the terms are really there (not accidentally identical)
        assert d[2, 9] > 0.1 * dg_bound


def test_printed_eq9_rows_reproduced_where_correct():
    """The corrected F keeps eq. 9's printed coefficients (checked symbolically at one state)."""
    nav = make_nav(45.0, [12.0, -7.0, 0.4])
    lat, h = nav[0], nav[2]
    vn, ve, vd = nav[3:6]
    r_m, r_p = earth.radii(lat)
    rm, rp = r_m + h, r_p + h
    we = earth.OMEGA_IE
    s, c, t = np.sin(lat), np.cos(lat), np.tan(lat)
    lam = ve / (rp * c)  # lambda dot
    phd = vn / rm  # phi dot (latitude rate)
    f_n = np.array([0.3, -0.4, -9.8])
    F = em.F_stancic(nav, f_n, BETA, body_frame=False)
    ok = np.isclose
    # dVn row
    assert ok(F[0, 9], -ve * c * (2 * we + lam / c**2))
    assert ok(F[0, 11], ve * lam * s / rp - vd * phd / rm)
    assert ok(F[0, 0], vd / rm) and ok(F[0, 1], -2 * (we + lam) * s) and ok(F[0, 2], phd)
    # dVe row: the second (2 w_e + lambda') cos(lat) term multiplies dVd (printed: dVn)
    assert ok(F[1, 9], 2 * we * (vn * c - vd * s) + lam * vn / c)
    assert ok(F[1, 11], -lam / rp * (vd * c + vn * s))
    assert ok(F[1, 0], (2 * we + lam) * s)
    assert ok(F[1, 1], (vd + vn * t) / rp)
    assert ok(F[1, 2], (2 * we + lam) * c)
    # dVd row, with dg/dh the WGS-84 free-air gradient (~ -2 g / R)
    g = earth.gravity(lat, h)
    assert ok(F[2, 9], 2 * we * ve * s)
    assert ok(
        F[2, 11] - (vn * phd / rm + ve * lam * c / rp), -2 * g / np.sqrt(r_m * r_p), rtol=1e-2
    )
    assert ok(F[2, 0], -2 * phd) and ok(F[2, 1], -2 * (we + lam) * c)
    # tilt rows
    assert ok(F[3, 9], -we * s) and ok(F[3, 11], -lam * c / rp) and ok(F[3, 1], 1 / rp)
    assert ok(F[3, 4], -(we + lam) * s) and ok(F[3, 5], phd)
    assert ok(F[4, 11], phd / rm) and ok(F[4, 0], -1 / rm)
    assert ok(F[4, 3], (we + lam) * s) and ok(F[4, 5], (we + lam) * c)
    assert ok(F[5, 9], -(we * c + lam / c)) and ok(F[5, 11], lam * s / rp)
    assert ok(F[5, 1], -t / rp) and ok(F[5, 3], -phd) and ok(F[5, 4], -(we + lam) * c)
    # position rows
    assert ok(F[9, 11], -phd / rm) and ok(F[9, 0], 1 / rm)
    assert ok(F[10, 9], lam * t) and ok(F[10, 11], -lam / rp) and ok(F[10, 1], 1 / (rp * c))
    assert F[11, 2] == -1.0
    # specific-force terms
    assert ok(F[0, 4], -f_n[2]) and ok(F[0, 5], f_n[1]) and ok(F[1, 3], f_n[2])
    assert ok(F[1, 5], -f_n[0]) and ok(F[2, 3], -f_n[1]) and ok(F[2, 4], f_n[0])


def test_vertical_gain_term():
    nav = make_nav(30.0, [0.0, 0.0, 0.0])
    r_m, r_p = earth.radii(nav[0])
    g = earth.gravity(nav[0], nav[2])
    F0 = em.F_stancic(nav, [0, 0, -9.8], BETA, vertical_gain=0.0)
    F3 = em.F_stancic(nav, [0, 0, -9.8], BETA, vertical_gain=3.0)
    assert np.isclose(F3[2, 11] - F0[2, 11], 3.0 * g / np.sqrt(r_m * r_p))
    # (k - 2) g / R: k = 2 cancels the free-inertial term to within the ellipsoid's 0.5 %
    F2 = em.F_stancic(nav, [0, 0, -9.8], BETA, vertical_gain=2.0)
    assert abs(F2[2, 11]) < 0.01 * abs(F0[2, 11])


@pytest.mark.parametrize("case", STATES)
@pytest.mark.parametrize("frame", ["body", "ned"])
def test_kernel_equals_numpy_reference(case, frame, noise):
    nav, f_n, _, _ = _case(*case)
    m = em.Stancic15(frame=frame, vertical_gain=0.5)
    F, Qc = m.continuous(nav, f_n, noise)
    Fr = em.F_stancic(nav, f_n, noise.gyro_gm_beta, frame == "body", vertical_gain=0.5)
    # (the numpy reference takes dg/dh as a central difference of earth.gravity: 1e-11 relative)
    np.testing.assert_allclose(F, Fr, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(Qc, em.noise_psd(nav, noise), rtol=1e-12, atol=1e-30)
    mc = em.Conventional15()
    Fc, _ = mc.continuous(nav, f_n, noise)
    # numpy's dR/dlat, dg/dlat are central differences (1e-10 relative); the kernel's analytic
    Fcr = em.F_conventional(nav, f_n, noise.gyro_gm_beta)
    np.testing.assert_allclose(
        scaled(Fc), scaled(Fcr), rtol=1e-8, atol=1e-12 * np.abs(scaled(Fcr)).max()
    )
    # compiled == plain
    fast, plain = jit_pair(jk.fill_system)
    qp = em.noise_pack(noise)
    A1, B1, A2, B2 = (np.empty((15, 15)) for _ in range(4))
    fast(A1, B1, nav, f_n, qp, 0.5, frame == "body", True)
    plain(A2, B2, nav, f_n, qp, 0.5, frame == "body", True)
    np.testing.assert_allclose(A1, A2, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(B1, B2, rtol=1e-12, atol=1e-300)


def test_kernel_earth_terms_match_earth_module():
    """The kernel's inline radii/gravity are fusionkit.nav.earth's (tested through F entries)."""
    for lat_deg in (0.0, 17.0, 45.0, 71.0):
        nav = make_nav(lat_deg, [3.0, 4.0, 0.0], h=850.0)
        lat, h = nav[0], nav[2]
        F, _ = em.Stancic15().continuous(nav, [0, 0, -9.8], imu_noise())
        r_m, r_p = earth.radii(lat)
        assert np.isclose(F[9, 0], 1 / (r_m + h), rtol=1e-13)
        assert np.isclose(F[3, 1], 1 / (r_p + h), rtol=1e-13)
        g_h = (earth.gravity(lat, h + 1) - earth.gravity(lat, h - 1)) / 2
        vterm = 3.0 / (r_m + h) * (3.0 / (r_m + h)) + 4.0 / (r_p + h) * 4.0 / (r_p + h)
        assert np.isclose(F[2, 11] - vterm, g_h, rtol=1e-9)
