"""Damping of the INS error loop: gains (eqs. 7-8), Table III's numbers, stability.

The control of eq. 10 with the stable signs (:func:`fusionkit.nav.errormodel.control_gain`)
turns each horizontal channel of eq. 9 into (Earth rate neglected)::

    s^2 + k1 s + g (1/R + k2) = 0

so ``w0^2 = g (1/R + k2) ~ g k2`` and ``2 xi w0 = k1`` (eq. 8: ``k1 = 2 xi w0``,
``k2 = w0^2 / g``, which neglects the Schuler term ``g/R``, 1.3 % of ``g k2`` at
Table III's gains). In steady state a constant horizontal gyro drift ``eps`` leaves a
tilt ``|phi| = k1 eps / (g (1/R + k2)) ~ 2 xi eps / w0``: eq. 7 (``w0 > 1.46 eps/|phi|``)
is that condition with ``xi = 0.73``.

Units: ``k1`` in 1/s, ``k2`` in 1/m. Table III prints ``k1 = 20.5``, ``k2 = 12.35`` /
``10.35``: read as 1e-3 1/s and 1e-6 1/m (:func:`table3_gains`); literally they are
unstable at 1 Hz (:func:`check_stable`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusionkit.constants import G0

__all__ = [
    "G_NOMINAL",
    "R_NOMINAL",
    "EQ7_COEFF",
    "gains_from_xi_w0",
    "xi_w0_from_gains",
    "w0_min",
    "steady_state_tilt",
    "Table3Gains",
    "table3_gains",
    "closed_loop_eigenvalues",
    "discrete_loop_matrix",
    "stability_problem",
    "check_stable",
]

#: Gravity used in eq. 8 [m/s^2] (standard gravity; the loop is insensitive to 0.3 %).
G_NOMINAL: float = G0
#: Earth radius of the Schuler term [m] (mean radius).
R_NOMINAL: float = 6.371e6
#: Eq. 7's coefficient, ``2 xi`` with ``xi = 0.73``.
EQ7_COEFF: float = 1.46
#: Largest ``k1 dt`` accepted (the velocity loop removes at most half its error per step).
K1_DT_MAX: float = 0.5


def gains_from_xi_w0(
    xi: float, w0_radps: float, g: float = G_NOMINAL, schuler: bool = False, r_m: float = R_NOMINAL
) -> tuple[float, float]:
    """Eq. 8: ``k1 = 2 xi w0`` [1/s], ``k2 = w0^2 / g`` [1/m].

    With ``schuler=True``, ``k2 = w0^2/g - 1/R`` so that the closed loop's natural
    frequency is exactly ``w0`` (eq. 8 neglects the ``g/R`` term).
    """
    k1 = 2.0 * xi * w0_radps
    k2 = w0_radps**2 / g - (1.0 / r_m if schuler else 0.0)
    return k1, k2


def xi_w0_from_gains(
    k1_per_s: float,
    k2_per_m: float,
    g: float = G_NOMINAL,
    schuler: bool = False,
    r_m: float = R_NOMINAL,
) -> tuple[float, float]:
    """Inverse of :func:`gains_from_xi_w0`: ``w0 = sqrt(g k2)`` (``sqrt(g (1/R + k2))`` with
    ``schuler=True``), ``xi = k1 / (2 w0)``."""
    w0 = float(np.sqrt(g * (k2_per_m + (1.0 / r_m if schuler else 0.0))))
    return (k1_per_s / (2.0 * w0) if w0 > 0 else float("inf")), w0


def w0_min(drift_radps: float, tilt_rad: float, coeff: float = EQ7_COEFF) -> float:
    """Eq. 7: the lowest natural frequency ``1.46 |drift| / |tilt|`` [rad/s].

    ``drift_radps``: horizontal gyro drift projected on E or N [rad/s]; ``tilt_rad``:
    the tilt allowed to persist (the linear zone, |phi| < 2-3 deg).
    """
    return coeff * abs(drift_radps) / abs(tilt_rad)


def steady_state_tilt(
    k1_per_s: float,
    k2_per_m: float,
    drift_radps: float,
    g: float = G_NOMINAL,
    r_m: float = R_NOMINAL,
) -> float:
    """Steady-state tilt [rad] of the damped channel under a constant drift eps.

    ``|phi| = k1 eps / (g (1/R + k2))`` (eq. 7 with ``k1 = 2 xi w0`` and ``xi = 0.73``).
    """
    return k1_per_s * abs(drift_radps) / (g * (1.0 / r_m + k2_per_m))


@dataclass(frozen=True)
class Table3Gains:
    """Table III's printed gains in SI and what they mean (see :func:`table3_gains`)."""

    k1_printed: float
    k2_printed: float
    k1_per_s: float
    k2_per_m: float
    w0_radps: float
    xi: float
    period_s: float
    w0_schuler_radps: float
    xi_schuler: float


def table3_gains(k1: float = 20.5, k2: float = 12.35, g: float = G_NOMINAL) -> Table3Gains:
    """Map Table III's printed ``k1``, ``k2`` (units 1e-3 1/s and 1e-6 1/m) to SI.

    ``k1 = 20.5 -> 0.0205 1/s``; ``k2 = 12.35 -> 12.35e-6 1/m`` gives
    ``w0 = sqrt(g k2) = 11.0 mrad/s`` (period 571 s), ``xi = k1/(2 w0) = 0.93``;
    ``k2 = 10.35`` gives 10.1 mrad/s (624 s), ``xi = 1.02``. The ``*_schuler`` fields
    include the ``g/R`` term of the exact characteristic polynomial.
    """
    k1s = k1 * 1e-3
    k2s = k2 * 1e-6
    xi, w0 = xi_w0_from_gains(k1s, k2s, g)
    xis, w0s = xi_w0_from_gains(k1s, k2s, g, schuler=True)
    return Table3Gains(k1, k2, k1s, k2s, w0, xi, 2.0 * np.pi / w0, w0s, xis)


def closed_loop_eigenvalues(
    k1_per_s: float, k2_per_m: float, g: float = G_NOMINAL, r_m: float = R_NOMINAL
) -> np.ndarray:
    """Roots of ``s^2 + k1 s + g (1/R + k2)`` [1/s] (the horizontal channel, continuous)."""
    return np.roots([1.0, k1_per_s, g * (1.0 / r_m + k2_per_m)])


def discrete_loop_matrix(
    k1_per_s: float, k2_per_m: float, dt: float, g: float = G_NOMINAL, r_m: float = R_NOMINAL
) -> np.ndarray:
    """Transition (2, 2) of ``[dV_N, phi_E]`` over one update step with the control held.

    ``dV' = g phi + u_v``, ``phi' = -dV/R + u_phi``, ``u = -[k1; k2] dV_k`` constant over
    ``dt`` (zero-order hold): ``x+ = (exp(A dt) - Gamma K) x``. Its spectral radius
    must be below 1.
    """
    A = np.array([[0.0, g], [-1.0 / r_m, 0.0]])
    K = np.array([[k1_per_s, 0.0], [k2_per_m, 0.0]])
    # exp(A dt) and Gamma = int_0^dt exp(A s) ds by series (|A dt| small for dt << 800 s)
    E = np.eye(2)
    G = np.eye(2) * dt
    term = np.eye(2)
    for k in range(1, 30):
        term = term @ A * (dt / k)
        E = E + term
        G = G + term * (dt / (k + 1))
    return E - G @ K


def stability_problem(k1_per_s: float, k2_per_m: float, dt: float, prefix: str = "") -> str | None:
    """``None`` if the gains are usable at update interval ``dt`` [s], else a one-line reason.

    ``prefix`` is the params' name prefix of the pair (``maneuver_`` for ``maneuver_k1_per_s``),
    so the message names the keys the user typed."""
    k1n, k2n = f"{prefix}k1_per_s", f"{prefix}k2_per_m"
    vals = f"{k1n}={k1_per_s:g}, {k2n}={k2_per_m:g}"
    if not (np.isfinite(k1_per_s) and np.isfinite(k2_per_m)):
        return f"damping gains must be finite, got {vals}"
    if k1_per_s < 0.0 or k2_per_m < 0.0:
        return f"damping gains must be >= 0 (negative gains destabilise the loop), got {vals}"
    if dt <= 0.0:
        return f"update interval must be > 0 s, got dt={dt:g}"
    hint = ""
    if k1_per_s >= 1.0 or k2_per_m >= 1e-3:
        # suggest the smallest change that looks like a unit slip and makes the pair stable: k1 in
        # 1e-3 1/s, or k2 in 1e-6 1/m, or both; a value that is fine as it is stays as it is
        k1s, k2s = k1_per_s * 1e-3, k2_per_m * 1e-6
        options = []
        if k1_per_s >= 1.0:
            options.append(((k1s, k2_per_m), f"{k1n}={k1s:g}"))
        if k2_per_m >= 1e-3:
            options.append(((k1_per_s, k2s), f"{k2n}={k2s:g}"))
        if k1_per_s >= 1.0 and k2_per_m >= 1e-3:
            options.append(((k1s, k2s), f"{k1n}={k1s:g}, {k2n}={k2s:g}"))
        fixes = [text for (a, b), text in options if stability_problem(a, b, dt) is None]
        if fixes:
            hint = f"; Table III's numbers are in 1e-3 1/s and 1e-6 1/m ({fixes[0]})"
    if k1_per_s * dt > K1_DT_MAX:
        return (
            f"damping gains {vals} are unstable at dt={dt:g} s: "
            f"k1*dt={k1_per_s * dt:g} > {K1_DT_MAX:g}{hint}"
        )
    rho = float(np.max(np.abs(np.linalg.eigvals(discrete_loop_matrix(k1_per_s, k2_per_m, dt)))))
    if rho > 1.0 + 1e-9:  # (k1 = 0 is marginal, |lambda| = 1: undamped, not unstable)
        return (
            f"damping gains {vals} are unstable at dt={dt:g} s: "
            f"discrete loop spectral radius {rho:.6g} > 1{hint}"
        )
    return None


def check_stable(k1_per_s: float, k2_per_m: float, dt: float, prefix: str = "") -> None:
    """Raise ``ValueError`` (one line naming the values) if the gains are unstable at ``dt``.

    Rejects negative or non-finite gains, ``k1 dt > 0.5``, and a discrete horizontal
    loop (:func:`discrete_loop_matrix`) with spectral radius >= 1.
    """
    msg = stability_problem(k1_per_s, k2_per_m, dt, prefix)
    if msg is not None:
        raise ValueError(msg)
