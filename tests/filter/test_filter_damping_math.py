"""Eqs. 7-8 and Table III's gains."""

from __future__ import annotations

import numpy as np
import pytest

from fusionkit.nav import damping


def test_gains_from_xi_w0_round_trip():
    k1, k2 = damping.gains_from_xi_w0(0.7, 0.01)
    assert np.isclose(k1, 0.014) and np.isclose(k2, 1e-4 / damping.G_NOMINAL)
    xi, w0 = damping.xi_w0_from_gains(k1, k2)
    assert np.isclose(xi, 0.7) and np.isclose(w0, 0.01)
    # with the Schuler term the closed loop's natural frequency is exactly w0
    k1s, k2s = damping.gains_from_xi_w0(0.7, 0.01, schuler=True)
    ev = damping.closed_loop_eigenvalues(k1s, k2s)
    assert np.isclose(abs(ev[0]), 0.01, rtol=1e-12)
    assert np.isclose(-ev[0].real / abs(ev[0]), 0.7, rtol=1e-12)


def test_table3_mapping():
    a = damping.table3_gains(20.5, 12.35)
    b = damping.table3_gains(20.5, 10.35)
    assert a.k1_per_s == pytest.approx(0.0205) and a.k2_per_m == pytest.approx(12.35e-6)
    assert a.w0_radps == pytest.approx(0.01100, abs=1e-5)  # sqrt(g k2)
    assert a.xi == pytest.approx(0.931, abs=1e-3)
    assert a.period_s == pytest.approx(571, abs=1)
    assert b.w0_radps == pytest.approx(0.01007, abs=1e-5)
    assert b.xi == pytest.approx(1.017, abs=1e-3)
    assert b.period_s == pytest.approx(624, abs=1)
    # both far faster than Schuler (84.4 min) and stable at 1 Hz
    assert a.period_s < 5060 / 8
    damping.check_stable(a.k1_per_s, a.k2_per_m, 1.0)
    damping.check_stable(b.k1_per_s, b.k2_per_m, 1.0)
    # the Schuler term raises w0 by ~0.6 %
    assert a.w0_schuler_radps / a.w0_radps == pytest.approx(1.0064, abs=5e-4)


def test_literal_table3_gains_are_rejected_with_a_one_line_message():
    with pytest.raises(
        ValueError, match=r"k1_per_s=20.5, k2_per_m=12.35 .*dt=1 s.*k1\*dt=20.5 > 0.5"
    ) as ei:
        damping.check_stable(20.5, 12.35, 1.0)
    msg = str(ei.value)
    assert "\n" not in msg and "k1_per_s=0.0205" in msg and "k2_per_m=1.235e-05" in msg
    with pytest.raises(ValueError, match="must be >= 0"):
        damping.check_stable(-0.01, 1e-5, 1.0)
    with pytest.raises(ValueError, match="finite"):
        damping.check_stable(float("nan"), 1e-5, 1.0)
    assert damping.stability_problem(0.0205, 12.35e-6, 1.0) is None
    assert damping.stability_problem(0.0, 0.0, 1.0) is None  # no damping is stable (Schuler)


def test_discrete_loop_matrix_predicts_divergence():
    """Spectral radius of the held-control loop vs a fine simulation of the same loop."""

    def simulate(k1, k2, dt, steps=40, sub=200):
        g, R = damping.G_NOMINAL, damping.R_NOMINAL
        x = np.array([1.0, 0.0])
        for _ in range(steps):
            u = -np.array([k1, k2]) * x[0]
            h = dt / sub
            for _ in range(sub):  # RK2 of dV' = g phi + u_v, phi' = -dV/R + u_phi
                k = np.array([g * x[1] + u[0], -x[0] / R + u[1]])
                y = x + 0.5 * h * k
                x = x + h * np.array([g * y[1] + u[0], -y[0] / R + u[1]])
        return abs(x[0])

    for k1, dt in ((0.0205, 1.0), (0.3, 1.0), (2.5, 1.0), (0.0205, 120.0)):
        rho = max(abs(np.linalg.eigvals(damping.discrete_loop_matrix(k1, 12.35e-6, dt))))
        end = simulate(k1, 12.35e-6, dt)
        if rho < 1:
            assert end < 1.0
        else:
            assert end > 10.0
    # k1 dt = 2.5: the velocity loop overshoots every step and diverges
    assert max(abs(np.linalg.eigvals(damping.discrete_loop_matrix(2.5, 12.35e-6, 1.0)))) > 1
    assert "k1*dt=2.5 > 0.5" in damping.stability_problem(2.5, 12.35e-6, 1.0)


def test_w0_min_and_table1_drift_units():
    """Eq. 7 holds for Table III's w0 with Table I's drift read as deg/s, not as rad/s."""
    tilt = np.radians(2.5)
    w0 = damping.table3_gains().w0_radps
    for drift in (9e-3, 5.075e-3, 6.515e-3):
        assert damping.w0_min(np.radians(drift), tilt) < w0  # deg/s: satisfied
        assert damping.w0_min(drift, tilt) > 10 * w0  # rad/s: impossible
    assert damping.w0_min(1e-4, 1e-2) == pytest.approx(1.46e-2)
