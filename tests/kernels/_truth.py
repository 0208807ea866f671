"""Exact IMU increments for analytic trajectories (tests only).

Increments are integrals of analytic rates over each sample interval, computed
with 8-point Gauss-Legendre quadrature per interval: for the smooth, slowly
varying integrands used here that is exact to rounding (~1e-16 relative).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fusionkit.nav import attitude as att
from fusionkit.nav import earth

_X, _W = np.polynomial.legendre.leggauss(8)


def integrate(t: np.ndarray, t_prev: float, f: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """``int_{t_{k-1}}^{t_k} f(s) ds`` for each k; ``f`` maps times (M,) to values (M, 3)."""
    t0 = np.concatenate([[t_prev], t[:-1]])
    half = 0.5 * (t - t0)
    mid = 0.5 * (t + t0)
    s = mid[:, None] + half[:, None] * _X[None, :]  # (N, 8)
    vals = f(s.ravel()).reshape(t.shape[0], _X.shape[0], 3)
    return np.einsum("nkj,k->nj", vals, _W) * half[:, None]


class StationaryMotion:
    """Vehicle fixed at (lat, lon, h) whose attitude q_nb(t) is given analytically.

    ``omega_nb_b(t)`` must be the body rate of ``q_nb`` relative to the (fixed) NED frame.
    """

    def __init__(
        self,
        lat: float,
        lon: float,
        h: float,
        q_nb: Callable[[np.ndarray], np.ndarray],
        omega_nb_b: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        self.lat, self.lon, self.h = lat, lon, h
        self.q_nb = q_nb
        self.omega_nb_b = omega_nb_b
        self.w_ie_n = earth.omega_ie_n(lat)
        self.g_n = earth.gravity_n(lat, h)

    def increments(self, t: np.ndarray, t_prev: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        def gyro(s: np.ndarray) -> np.ndarray:
            c_bn = np.swapaxes(att.dcm_from_quat(self.q_nb(s)), -1, -2)
            return self.omega_nb_b(s) + c_bn @ self.w_ie_n

        def acc(s: np.ndarray) -> np.ndarray:
            c_bn = np.swapaxes(att.dcm_from_quat(self.q_nb(s)), -1, -2)
            return -(c_bn @ self.g_n)

        dt = np.diff(t, prepend=t_prev)
        return dt, integrate(t, t_prev, gyro), integrate(t, t_prev, acc)

    def nav0(self, t0: float) -> np.ndarray:
        return np.concatenate(
            [[self.lat, self.lon, self.h, 0.0, 0.0, 0.0], self.q_nb(np.array([t0]))[0]]
        )


def classical_coning(a: float, omega: float) -> tuple[Callable, Callable]:
    """q_nb(t) of classical coning (half-angle a, cone frequency omega) and its body rate."""
    ca, sa = np.cos(0.5 * a), np.sin(0.5 * a)

    def q(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        return np.stack(
            [np.full_like(s, ca), np.zeros_like(s), sa * np.cos(omega * s), sa * np.sin(omega * s)],
            axis=-1,
        )

    def w(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        return np.stack(
            [
                np.full_like(s, -2.0 * omega * sa * sa),
                -omega * np.sin(a) * np.sin(omega * s),
                omega * np.sin(a) * np.cos(omega * s),
            ],
            axis=-1,
        )

    return q, w


def roll_oscillation(theta0: float, omega: float) -> tuple[Callable, Callable]:
    """q_nb(t) = Rx(theta0 sin(omega t)) (a sculling motion with gravity) and its body rate."""

    def q(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        r = theta0 * np.sin(omega * s)
        z = np.zeros_like(s)
        return np.stack([np.cos(0.5 * r), np.sin(0.5 * r), z, z], axis=-1)

    def w(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        z = np.zeros_like(s)
        return np.stack([theta0 * omega * np.cos(omega * s), z, z], axis=-1)

    return q, w


class TangentPlaneMotion:
    """A trajectory given analytically in the tangent frame ``n0`` at (lat0, lon0, h0).

    ``kin(s) -> (p, v, a, c_n0b, w_n0b_b)``: position, velocity, acceleration in ``n0``
    (shapes (M, 3)), attitude ``C_n0b`` (M, 3, 3) and its body rate (M, 3). Then
    ``r_e = r_e0 + C_en0 p``, ``C_eb = C_en0 C_n0b``, ``omega_ib_b = w_n0b_b + C_be omega_ie_e``
    and ``f_b = C_be (r_e'' + 2 omega_ie_e x r_e' - g_e(r_e))`` with the INS's own normal
    gravity ``g_e``, so the truth is exact for the mechanization's Earth model.
    """

    def __init__(self, lat0: float, lon0: float, h0: float, kin: Callable) -> None:
        self.kin = kin
        self.c_en0 = earth.dcm_ecef_to_ned(lat0, lon0).T
        self.r_e0 = earth.lla_to_ecef(lat0, lon0, h0)
        self.w_ie_e = np.array([0.0, 0.0, earth.OMEGA_IE])

    def _ecef(self, s: np.ndarray) -> tuple[np.ndarray, ...]:
        p, v, a, c_n0b, w_b = self.kin(np.asarray(s, dtype=float))
        c = self.c_en0
        return self.r_e0 + p @ c.T, v @ c.T, a @ c.T, c @ c_n0b, w_b

    def increments(self, t: np.ndarray, t_prev: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        def gyro(s: np.ndarray) -> np.ndarray:
            _, _, _, c_eb, w_b = self._ecef(s)
            return w_b + np.einsum("nji,j->ni", c_eb, self.w_ie_e)

        def acc(s: np.ndarray) -> np.ndarray:
            r_e, v_e, a_e, c_eb, _ = self._ecef(s)
            lat, lon, h = earth.ecef_to_lla(r_e)
            g_e = np.einsum("nji,nj->ni", earth.dcm_ecef_to_ned(lat, lon), earth.gravity_n(lat, h))
            f_e = a_e + 2.0 * np.cross(self.w_ie_e, v_e) - g_e
            return np.einsum("nji,nj->ni", c_eb, f_e)

        dt = np.diff(t, prepend=t_prev)
        return dt, integrate(t, t_prev, gyro), integrate(t, t_prev, acc)

    def nav(self, t: np.ndarray) -> np.ndarray:
        """True navigation states (N, 10) at times t."""
        r_e, v_e, _, c_eb, _ = self._ecef(np.atleast_1d(np.asarray(t, dtype=float)))
        lat, lon, h = earth.ecef_to_lla(r_e)
        c_ne = earth.dcm_ecef_to_ned(lat, lon)
        v_n = np.einsum("nij,nj->ni", c_ne, v_e)
        q = att.quat_from_dcm(c_ne @ c_eb)
        return np.concatenate([lat[:, None], lon[:, None], h[:, None], v_n, q], axis=1)


def _rz(psi: np.ndarray) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    r = np.zeros(psi.shape + (3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    return r


def circle(radius: float, speed: float) -> Callable:
    """Constant-speed level circle ``p = r [sin wt, 1 - cos wt, 0]`` heading along the track."""
    w = speed / radius

    def kin(s: np.ndarray) -> tuple[np.ndarray, ...]:
        psi = w * s
        c, sn, z = np.cos(psi), np.sin(psi), np.zeros_like(psi)
        p = radius * np.stack([sn, 1.0 - c, z], axis=-1)
        v = speed * np.stack([c, sn, z], axis=-1)
        a = speed * w * np.stack([-sn, c, z], axis=-1)
        wb = np.stack([z, z, np.full_like(psi, w)], axis=-1)
        return p, v, a, _rz(psi), wb

    return kin


def yaw_sculling(theta0: float, omega: float, acc: float) -> Callable:
    """Classical sculling about the vertical: yaw ``theta0 sin(wt)`` while accelerating
    ``acc sin(wt)`` north (in phase), starting at rest."""

    def kin(s: np.ndarray) -> tuple[np.ndarray, ...]:
        z = np.zeros_like(s)
        sw, cw = np.sin(omega * s), np.cos(omega * s)
        p = np.stack([acc / omega * (s - sw / omega), z, z], axis=-1)
        v = np.stack([acc / omega * (1.0 - cw), z, z], axis=-1)
        a = np.stack([acc * sw, z, z], axis=-1)
        wb = np.stack([z, z, theta0 * omega * cw], axis=-1)
        return p, v, a, _rz(theta0 * sw), wb

    return kin
