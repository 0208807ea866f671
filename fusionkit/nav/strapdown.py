"""Strapdown INS mechanization of the paper's section III (eqs. 1-6), dual rate.

The kernel propagates the navigation state ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]``
(radians, metres, m/s NED, ``q_nb`` scalar first) over blocks of IMU increments.
Per IMU sample ``k`` (interval ``dt_h = dt[k]``):

1. **Coning (eq. 3)** -- rotation vector ``phi_k = a_k + (sum_j c_j a_{k-j}) x a_k`` from
   the angular increment ``a_k`` and up to three previous ones (the sliding
   "current plus previous samples" form; 1-, 2- and 4-sample algorithms).
2. **Velocity increment** -- ``dv_b = u_k + 1/2 a_k x u_k + 1/6 a_k x (a_k x u_k)
   + (sum_j c_j a_{k-j}) x u_k + (sum_j c_j u_{k-j}) x a_k``: rotation compensation to
   second order plus sculling with the same coefficients (Ignagni's coning/sculling
   duality), resolved in the nav frame with ``q_nb(t_{k-1})`` and corrected for the
   nav-frame rotation, ``dv_n = (I - 1/2 [zeta x]) C_nb dv_b``, ``zeta = omega_in_n dt_h``.
3. **Velocity and position (eq. 4)** -- ``V += dv_n + a_cg dt_h``; latitude, longitude and
   height by the trapezoidal rule with the mid-group curvatures.
4. **Attitude** -- ``Q^P = Q^F * exp(phi)`` (eq. 1), then ``Q^F = dm * Q^P`` (eq. 2) with
   ``dm = conj(exp(1/2 zeta))``, and a first-order renormalisation.

Every ``low_rate_ratio`` samples (``dt_l``) the slow terms are recomputed at the
middle of the coming group (position and velocity extrapolated half a group ahead):
radii (eq. 5), ``omega_ie_n``, ``omega_en_n`` (eq. 4, corrected D sign), normal gravity
and the Coriolis/gravity acceleration of eq. 6,
``a_cg = g_n - (2 omega_ie_n + omega_en_n) x V_mid``. They are applied pro rata, so the
sum over a group is exactly eq. 6's ``dV_ccg = a_cg dt_l`` and the nav-frame rotation over
a group is exactly eq. 2's ``dm`` over ``dt_l`` (left and right quaternion factors
commute), while every sample still gets an exact output row.

The coefficients (sliding form, derived by matching the classical-coning error
series as in Ignagni 1990/1996; the 2-sample one is Savage's 1/12):

=====  ================================
order  c_1, c_2, c_3
=====  ================================
1      0 (no coning/sculling correction)
2      1/12
4      113/840, -13/420, 1/280
=====  ================================

Block splitting is exact: the ``carry`` vector holds the three previous increments and
the slow-rate terms, so propagating a drive in blocks of any sizes reproduces one call
bit for bit. See ``docs/strapdown.md``.

Examples
--------
>>> import numpy as np
>>> from fusionkit.nav import earth, strapdown
>>> lat = np.radians(45.0)
>>> nav = np.array([lat, 0.3, 100.0, 0, 0, 0, 1.0, 0, 0, 0])
>>> n = 100
>>> dt = np.full(n, 0.01)
>>> dth = np.tile(earth.omega_ie_n(lat) * 0.01, (n, 1))      # level, heading north
>>> dvb = np.tile(-earth.gravity_n(lat, 100.0) * 0.01, (n, 1))
>>> nav_end, carry = strapdown.propagate(nav, dt, dth, dvb)
>>> bool(np.abs(nav_end - nav).max() < 1e-12)
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fusionkit._jit import path_name
from fusionkit._jit.strapdown import CARRY_SIZE, propagate_kernel
from fusionkit.errors import InputError

__all__ = [
    "CARRY_SIZE",
    "StrapdownConfig",
    "increments_from_rates",
    "kernel_path",
    "new_carry",
    "propagate",
]

_F64 = np.dtype(np.float64)
_NO_OUT = np.empty((1, 10))


@dataclass(frozen=True)
class StrapdownConfig:
    """Options of the mechanization.

    Attributes
    ----------
    coning_order : int
        1, 2 or 4: number of angular increments in the coning/sculling correction
        (current plus ``order - 1`` previous samples). The paper uses 4.
    low_rate_ratio : int
        Fast samples per slow update (``dt_l = low_rate_ratio * dt_h``) of the
        Earth-rate, transport-rate, Coriolis and gravity terms; >= 1.
    hold_height : bool
        Keep ``h`` and ``vd`` at their initial values (no vertical channel):
        for Schuler tests and land vehicles.
    """

    coning_order: int = 4
    low_rate_ratio: int = 4
    hold_height: bool = False

    def __post_init__(self) -> None:
        if self.coning_order not in (1, 2, 4) or isinstance(self.coning_order, bool):
            raise InputError(
                f"StrapdownConfig: coning_order = {self.coning_order!r}, expected 1, 2 or 4"
            )
        if (
            not isinstance(self.low_rate_ratio, (int, np.integer))
            or isinstance(self.low_rate_ratio, bool)
            or self.low_rate_ratio < 1
        ):
            raise InputError(
                f"StrapdownConfig: low_rate_ratio = {self.low_rate_ratio!r}, "
                "expected an integer >= 1"
            )


_DEFAULT = StrapdownConfig()


def kernel_path() -> str:
    """``"numba"`` or ``"numpy"``: the path :func:`propagate` runs on."""
    return path_name()


def new_carry() -> np.ndarray:
    """A fresh carry (no sample history): shape ``(CARRY_SIZE,)``, float64 zeros."""
    return np.zeros(CARRY_SIZE)


def _arr(x: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    if not (isinstance(x, np.ndarray) and x.dtype == _F64 and x.flags.c_contiguous):
        x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != shape:
        raise InputError(f"strapdown.propagate: {name} has shape {x.shape}, expected {shape}")
    return x


def propagate(
    nav: Any,
    dt: Any,
    dtheta_b: Any,
    dvel_b: Any,
    out: np.ndarray | None = None,
    carry: np.ndarray | None = None,
    cfg: StrapdownConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Propagate the navigation state over a block of IMU increments (eqs. 1-6).

    Parameters
    ----------
    nav : array_like, shape (10,)
        State before the first sample: ``[lat_rad, lon_rad, h_m, vn, ve, vd, qw, qx, qy, qz]``
        (NED velocity [m/s], ``q_nb`` body FRD -> NED, scalar first).
    dt : array_like, shape (N,)
        Sample intervals ``t_k - t_{k-1}`` [s], all > 0.
    dtheta_b : array_like, shape (N, 3)
        Angular increments ``int omega_ib_b dt`` over each interval [rad], body frame.
    dvel_b : array_like, shape (N, 3)
        Velocity increments ``int f_b dt`` over each interval [m/s], body frame.
    out : ndarray, shape (N, 10), float64, C-contiguous, optional
        Filled with the state after each sample (``out[k]`` = state at ``t_k``).
    carry : ndarray, shape (CARRY_SIZE,), optional
        The ``carry`` returned by the previous call on the same drive; ``None`` starts
        fresh (no coning history, slow terms computed at the first sample). It is
        updated in place and returned; copy it first to branch.
    cfg : StrapdownConfig, optional
        Algorithm options (default: 4-sample coning, low-rate ratio 4, free height).

    Returns
    -------
    nav_end : ndarray, shape (10,)
        State after the last sample (``nav`` itself, copied, when ``N == 0``).
    carry : ndarray, shape (CARRY_SIZE,)
        Pass to the next call to continue the drive seamlessly.

    Raises
    ------
    InputError
        Wrong shapes, or a ``dt`` that is not positive and finite.
    """
    if cfg is None:
        cfg = _DEFAULT
    nav = _arr(nav, "nav", (10,))
    dt = np.asarray(dt, dtype=np.float64)
    if dt.ndim != 1:
        raise InputError(f"strapdown.propagate: dt has shape {dt.shape}, expected (N,)")
    n = dt.shape[0]
    if not dt.flags.c_contiguous:
        dt = np.ascontiguousarray(dt)
    dtheta_b = _arr(dtheta_b, "dtheta_b", (n, 3))
    dvel_b = _arr(dvel_b, "dvel_b", (n, 3))
    if carry is None:
        carry = np.zeros(CARRY_SIZE)
    elif not (
        isinstance(carry, np.ndarray)
        and carry.dtype == _F64
        and carry.shape == (CARRY_SIZE,)
        and carry.flags.c_contiguous
    ):
        raise InputError(
            f"strapdown.propagate: carry must be a float64 array of shape ({CARRY_SIZE},) "
            "from new_carry() or a previous call"
        )
    if out is None:
        out_arr = _NO_OUT
        write = False
    else:
        if not (
            isinstance(out, np.ndarray)
            and out.dtype == _F64
            and out.shape == (n, 10)
            and out.flags.c_contiguous
        ):
            raise InputError(
                f"strapdown.propagate: out must be a C-contiguous float64 array of shape ({n}, 10)"
            )
        out_arr = out
        write = True
    nav_end = np.empty(10)
    status = propagate_kernel(
        nav,
        dt,
        dtheta_b,
        dvel_b,
        out_arr,
        write,
        carry,
        int(cfg.coning_order),
        int(cfg.low_rate_ratio),
        bool(cfg.hold_height),
        nav_end,
    )
    if n == 0:
        nav_end[:] = nav
    if status:
        k = status - 1
        raise InputError(
            f"strapdown.propagate: dt[{k}] = {float(dt[k])!r}, "
            "expected a positive finite interval [s]"
        )
    return nav_end, carry


def increments_from_rates(
    t: Any, gyro: Any, acc: Any, t_prev: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angular and velocity increments from rate samples.

    Samples are averages over the interval ending at their time stamp, so the
    increment of sample ``k`` is ``rate_k * (t_k - t_{k-1})``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], strictly increasing.
    gyro : array_like, shape (N, 3)
        Angular rates ``omega_ib_b`` [rad/s], body frame.
    acc : array_like, shape (N, 3)
        Specific force ``f_b`` [m/s^2], body frame.
    t_prev : float, optional
        Time of the sample before ``t[0]`` (the end of the previous block). ``None``
        assumes ``t[0] - t_prev = t[1] - t[0]`` (needs N >= 2).

    Returns
    -------
    dt : ndarray, shape (N,)
        Intervals [s].
    dtheta_b : ndarray, shape (N, 3)
        Angular increments [rad].
    dvel_b : ndarray, shape (N, 3)
        Velocity increments [m/s].
    """
    t = np.asarray(t, dtype=np.float64)
    gyro = np.asarray(gyro, dtype=np.float64)
    acc = np.asarray(acc, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if t.ndim != 1 or gyro.shape != (n, 3) or acc.shape != (n, 3):
        raise InputError(
            f"strapdown.increments_from_rates: shapes t {t.shape}, gyro {gyro.shape}, "
            f"acc {acc.shape}, expected (N,), (N, 3), (N, 3)"
        )
    if t_prev is None:
        if n < 2:
            raise InputError(
                "strapdown.increments_from_rates: t_prev is needed when fewer than 2 samples"
            )
        t_prev = float(2.0 * t[0] - t[1])
    dt = np.diff(t, prepend=t_prev)
    if n and not np.all(dt > 0.0):
        k = int(np.argmin(dt > 0.0))
        raise InputError(
            f"strapdown.increments_from_rates: t[{k}] = {float(t[k])!r} does not increase "
            f"(interval {float(dt[k])!r}), expected strictly increasing times"
        )
    return dt, gyro * dt[:, None], acc * dt[:, None]
