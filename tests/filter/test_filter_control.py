"""Closed-loop truths of the damped error model: eq. 10's signs, Schuler/Foucault, eq. 7."""

from __future__ import annotations

import numpy as np
import pytest
from fk_filter_helpers import imu_noise, make_nav

from fusionkit.nav import damping, earth
from fusionkit.nav import errormodel as em

K1, K2 = 0.0205, 12.35e-6  # Table III (first row) in SI


def _rest_model(lat_deg=45.0, vertical_gain=0.0):
    nav = make_nav(lat_deg, [0.0, 0.0, 0.0], rpy_deg=(0.0, 0.0, 30.0), h=0.0)
    g = float(earth.gravity(nav[0], nav[2]))
    noise = imu_noise(beta=(0.0, 0.0, 0.0))
    F, Qc = em.Stancic15(vertical_gain=vertical_gain).continuous(nav, [0.0, 0.0, -g], noise)
    return nav, g, F


def test_stable_signs_damp_and_printed_signs_diverge():
    nav, g, F = _rest_model()
    L = em.control_matrix()
    ev_stable = np.linalg.eigvals(F - L @ em.control_gain(K1, K2))
    ev_printed = np.linalg.eigvals(F - L @ em.control_gain_printed(K1, K2))
    ev_free = np.linalg.eigvals(F)
    vertical = np.sqrt(-F[2, 11])  # free-inertial vertical root sqrt(2 g / R)
    # the only growing mode of the stable loop is the (undamped by design) vertical channel
    grow = ev_stable.real[ev_stable.real > 1e-5]
    assert grow.size == 1 and np.isclose(grow[0], vertical, rtol=1e-3)
    assert np.isclose(vertical, np.sqrt(2 * g / earth.A_WGS84), rtol=1e-2)  # e-folding ~9.5 min
    assert 540 < 1 / vertical < 590
    # printed eq. 10: both horizontal channels get a real root near +0.0047 1/s
    grow_p = np.sort(ev_printed.real[ev_printed.real > 1e-5])
    assert grow_p.size == 3
    r_m, r_p = earth.radii(nav[0])
    R = np.sqrt(r_m * r_p)
    expected = (-K1 + np.sqrt(K1**2 - 4 * g * (1 / R - K2))) / 2
    assert 0.004 < expected < 0.0055
    np.testing.assert_allclose(grow_p[1:], expected, rtol=2e-3)
    # the damped horizontal roots are those of s^2 + k1 s + g (1/R + k2), each channel's
    # pair moved by the Earth-rate coupling of the two channels (~ w_ie sin(lat), 1 %)
    roots = np.roots([1.0, K1, g * (1 / R + K2)])
    for r in roots:
        near = np.sort(np.abs(ev_stable - r))[:2]
        assert np.all(near < 2 * earth.OMEGA_IE)
    assert np.allclose(
        np.sort_complex(roots), np.sort_complex(damping.closed_loop_eigenvalues(K1, K2, g, R))
    )
    # undamped: no eigenvalue with a real part beyond the vertical one
    assert np.sum(ev_free.real > 1e-5) == 1


def test_control_matrix_and_gain_shapes():
    L = em.control_matrix()
    K = em.control_gain(K1, K2)
    assert L.shape == (15, 4) and K.shape == (4, 15)
    x = np.zeros(15)
    x[0], x[1] = 0.3, -0.2  # dVn, dVe
    u = -K @ x
    np.testing.assert_allclose(u, [-K1 * 0.3, K1 * 0.2, K2 * -0.2, -K2 * 0.3])
    assert np.all(em.Conventional15().control_matrix(None) == 0)
    assert np.all(em.Conventional15().control_gain(K1, K2) == 0)


def test_schuler_and_foucault_eigenvalues():
    """Vertical channel held: the horizontal modes are w_s +- w_ie sin(lat) and w_ie."""
    nav, g, F = _rest_model(45.0)
    keep = [0, 1, 3, 4, 5, 9, 10]  # dVn dVe phiN phiE phiD dlat dlon
    ev = np.linalg.eigvals(F[np.ix_(keep, keep)])
    im = np.sort(np.abs(ev.imag))[::-1]
    r_m, r_p = earth.radii(nav[0])
    ws = np.sqrt(g / np.sqrt(r_m * r_p))
    wf = earth.OMEGA_IE * np.sin(nav[0])
    # two pairs around Schuler, split by +- w_ie sin(lat) (about +-4.2 % at 45 deg)
    assert np.isclose(im[0], ws + wf, rtol=2e-3) and np.isclose(im[2], ws - wf, rtol=2e-3)
    assert 0.040 < wf / ws < 0.044
    assert np.isclose(im[4], earth.OMEGA_IE, rtol=1e-2)  # the 24-hour mode
    assert np.all(np.abs(ev.real) < 1e-9)  # undamped


def test_schuler_period_from_zero_crossings():
    """Time domain: a 1e-4 rad tilt makes dVn oscillate with the 84.4 min Schuler period."""
    nav, g, _ = _rest_model(45.0, vertical_gain=3.0)  # vertical held (oscillatory, not divergent)
    m = em.Stancic15(vertical_gain=3.0)
    noise = imu_noise(beta=(0.0, 0.0, 0.0))
    dt = 5.0
    Phi, _ = m.system(nav, [0.0, 0.0, -g], noise, dt)
    x = np.zeros(15)
    x[4] = 1e-4  # phiE
    vn = []
    for _ in range(int(3 * 3600 / dt)):
        x = Phi @ x
        vn.append(x[0])
    vn = np.array(vn)
    t = dt * np.arange(1, vn.size + 1)
    idx = np.nonzero(np.sign(vn[1:]) != np.sign(vn[:-1]))[0]
    tz = t[idx] - vn[idx] * dt / (vn[idx + 1] - vn[idx])  # linear interpolation
    half_periods = np.diff(tz)
    r_m, r_p = earth.radii(nav[0])
    T = 2 * np.pi * np.sqrt(np.sqrt(r_m * r_p) / g)
    assert 5000 < T < 5080  # ~84.4 min
    assert np.isclose(2 * half_periods.mean(), T, rtol=5e-3)


def test_eq7_is_the_steady_state_tilt_of_the_damped_loop():
    """Constant east drift: the damped north channel settles at phi_E = k1 eps / (g (1/R + k2))."""
    nav, g, _ = _rest_model(45.0, vertical_gain=3.0)
    m = em.Stancic15(frame="ned", vertical_gain=3.0)
    noise = imu_noise(beta=(0.0, 0.0, 0.0))
    dt = 1.0
    Phi, _ = m.system(nav, [0.0, 0.0, -g], noise, dt)
    L = em.control_matrix()
    # the loop the navigator runs each epoch: predict (Phi), then the control u = -K x held over dt
    G = L * dt
    eps = np.radians(9e-3)  # Table I's x drift read as 9e-3 deg/s
    xi = 0.73
    w0 = 0.011
    k1, k2 = damping.gains_from_xi_w0(xi, w0, g)
    K = em.control_gain(k1, k2)
    x = np.zeros(15)
    x[7] = eps  # wdrE (constant: beta = 0)
    for _ in range(3000):
        x = (np.eye(15) - G @ K) @ (Phi @ x)
    r_m, r_p = earth.radii(nav[0])
    R = np.sqrt(r_m * r_p)
    phi_ss = damping.steady_state_tilt(k1, k2, eps, g, R)
    assert np.isclose(abs(x[4]), phi_ss, rtol=0.02)
    # eq. 7 with xi = 0.73 is exactly this relation: w0_min(eps, phi_ss) = w0 (to 1.3 %, g/R)
    assert np.isclose(damping.w0_min(eps, phi_ss), w0, rtol=0.02)
    # the undamped INS does not settle: the tilt swings with amplitude ~eps / w_schuler
    x = np.zeros(15)
    x[7] = eps
    amp = 0.0
    for _ in range(3000):
        x = Phi @ x
        amp = max(amp, abs(x[4]))
    ws = np.sqrt(g / R)
    assert amp > 0.5 * eps / ws > 3 * phi_ss


@pytest.mark.parametrize("k2", [12.35e-6, 10.35e-6])
def test_damped_velocity_error_decays_at_xi_w0(k2):
    """Free response of the damped model from dVn = 1 m/s follows the 2nd-order envelope."""
    nav, g, _ = _rest_model(45.0, vertical_gain=3.0)
    m = em.Stancic15(vertical_gain=3.0)
    noise = imu_noise(beta=(0.0, 0.0, 0.0))
    Phi, _ = m.system(nav, [0.0, 0.0, -g], noise, 1.0)
    G = em.control_matrix() * 1.0  # the navigator's epoch: predict, then apply u = -K x for 1 s
    K = em.control_gain(K1, k2)
    x = np.zeros(15)
    x[0] = 1.0
    A = (np.eye(15) - G @ K) @ Phi
    for _ in range(600):
        x = A @ x
    roots = damping.closed_loop_eigenvalues(K1, k2, g)
    slowest = -np.max(roots.real)
    assert abs(x[0]) < 3.0 * np.exp(-slowest * 600) + 1e-3
