"""Compiled Earth-model and attitude primitives shared by the kernels (one implementation each).

Scalars in, scalars (tuples) out, except the quaternion-to-DCM kernels which return a
(3, 3) array. Other kernels call these (see :func:`fusionkit._jit.njit`); numba compiles
them into the caller, and since nothing here uses fastmath, a call gives bit for bit the
result of the same expressions written inline.

The *leaf* kernels (those that call no other kernel: :func:`ellipsoid_w2`,
:func:`ellipsoid_w2_sin2`, :func:`radii_w2`, :func:`somigliana`, :func:`gravity_height`,
:func:`rotvec_series`, :func:`quat_mul`)
use only arithmetic and ``np.sqrt``, so their plain-Python source (``kernel.py_func``) also
broadcasts over numpy arrays: :mod:`fusionkit.nav.earth` evaluates its radii and gravity
through it, :mod:`fusionkit.nav.attitude` its quaternion product and rotation-vector series.

Two spellings of ``w^2 = 1 - e^2 sin^2(lat)``
    :func:`ellipsoid_w2` takes ``sin(lat)`` and evaluates ``(e^2 s) s``; :func:`ellipsoid_w2_sin2`
    takes ``s^2`` and evaluates ``e^2 (s^2)``. They differ in the last bit for some
    latitudes. The strapdown kernel and :func:`fusionkit.nav.earth.radii` use the first; the
    error-model kernel, :func:`fusionkit.nav.earth.gravity` and :func:`gravity` the second,
    each exactly as before the kernels were shared (results are unchanged bit for bit).
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit import njit
from fusionkit.constants import (
    A_WGS84,
    E2_WGS84,
    F_WGS84,
    G_EQUATOR,
    K_SOMIGLIANA,
    M_WGS84,
)

__all__ = [
    "dcm_from_quat",
    "dcm_from_quat1",
    "ellipsoid_w2",
    "ellipsoid_w2_sin2",
    "gravity",
    "gravity_height",
    "quat_from_rotvec",
    "quat_mul",
    "radii",
    "radii_w2",
    "rotvec_series",
    "somigliana",
]


# --- WGS-84 radii and normal gravity ------------------------------------------------------------
@njit
def ellipsoid_w2(s: float) -> float:
    """``w^2 = 1 - e^2 s^2`` from ``s = sin(lat)``, evaluated as ``1 - (e^2 s) s`` [-]."""
    return 1.0 - E2_WGS84 * s * s


@njit
def ellipsoid_w2_sin2(s2: float) -> float:
    """``w^2 = 1 - e^2 s2`` from ``s2 = sin(lat)^2`` [-] (see the module docstring)."""
    return 1.0 - E2_WGS84 * s2


@njit
def radii_w2(w2: float) -> tuple[float, float]:
    """Meridian and prime-vertical radii ``(R_M, R_P)`` [m] (eq. 5) from ``w^2 = 1 - e^2 sin^2 lat``.

    ``R_P = a / w``, ``R_M = a (1 - e^2) / (w^2 w)``.
    """
    w = np.sqrt(w2)
    r_p = A_WGS84 / w
    r_m = A_WGS84 * (1.0 - E2_WGS84) / (w2 * w)
    return r_m, r_p


@njit
def somigliana(s2: float, w: float) -> float:
    """WGS-84 normal gravity on the ellipsoid [m/s^2], Somigliana's closed formula.

    ``g_e (1 + k s2) / w`` with ``s2 = sin(lat)^2`` and ``w = sqrt(1 - e^2 s2)``.
    """
    return G_EQUATOR * (1.0 + K_SOMIGLIANA * s2) / w


@njit
def gravity_height(s2: float, h: float) -> tuple[float, float]:
    """WGS-84 second-order height correction of normal gravity and its derivative in ``h``.

    ``factor = 1 - 2/a (1 + f + m - 2 f s2) h + 3 h^2 / a^2`` [-] and
    ``d factor / dh`` [1/m], with ``s2 = sin(lat)^2`` and ``h`` the ellipsoidal height [m];
    normal gravity is ``somigliana(s2, w) * factor``.
    """
    lin = 2.0 / A_WGS84 * (1.0 + F_WGS84 + M_WGS84 - 2.0 * F_WGS84 * s2)
    factor = 1.0 - lin * h + 3.0 * h * h / (A_WGS84 * A_WGS84)
    return factor, -lin + 6.0 * h / (A_WGS84 * A_WGS84)


@njit
def radii(lat: float) -> tuple[float, float]:
    """``(R_M, R_P)`` [m] at geodetic latitude ``lat`` [rad] (as :func:`fusionkit.nav.earth.radii`)."""
    return radii_w2(ellipsoid_w2(math.sin(lat)))


@njit
def gravity(lat: float, h: float) -> float:
    """WGS-84 normal gravity [m/s^2] at ``lat`` [rad], height ``h`` [m] (as ``earth.gravity``)."""
    s = math.sin(lat)
    s2 = s * s
    return somigliana(s2, np.sqrt(ellipsoid_w2_sin2(s2))) * gravity_height(s2, h)[0]


# --- attitude ------------------------------------------------------------------------------------
@njit
def rotvec_series(a2: float) -> tuple[float, float]:
    """Small-angle series of ``(cos(a/2), sin(a/2)/a)`` in ``a2 = a^2`` [rad^2]:
    ``(1 - a2/8 + a2^2/384, 1/2 - a2/48 + a2^2/3840)`` (error O(a^6))."""
    return 1.0 - a2 / 8.0 + a2 * a2 / 384.0, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0


@njit
def quat_from_rotvec(x: float, y: float, z: float, small2: float) -> tuple[float, float, float, float]:
    """Quaternion ``(w, x, y, z)`` of the rotation vector ``(x, y, z)`` [rad] (exp of half the angle).

    ``w = cos(a/2)``, vector part ``sin(a/2)/a * rv``; below ``a^2 < small2`` [rad^2] the
    series ``1 - a^2/8 + a^4/384`` and ``1/2 - a^2/48 + a^4/3840`` are used (the strapdown
    kernel uses ``small2 = 1e-4``, the error feedback ``1e-6``). The conjugate (negated vector
    part) is the quaternion of ``-rv``, bit for bit.
    """
    a2 = x * x + y * y + z * z
    if a2 < small2:
        w, k = rotvec_series(a2)
    else:
        a = math.sqrt(a2)
        w = math.cos(0.5 * a)
        k = math.sin(0.5 * a) / a
    return w, k * x, k * y, k * z


@njit
def quat_mul(
    pw: float, px: float, py: float, pz: float, qw: float, qx: float, qy: float, qz: float
) -> tuple[float, float, float, float]:
    """Hamilton product ``p * q`` of scalar-first quaternions, as ``(w, x, y, z)``."""
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


@njit
def dcm_from_quat1(q: np.ndarray) -> np.ndarray:
    """``dcm_nb`` (3, 3) of one scalar-first *unit* quaternion ``q`` (4,) (``1 - 2 (y^2 + z^2)`` form)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out = np.empty((3, 3))
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


@njit
def dcm_from_quat(q: np.ndarray) -> np.ndarray:
    """``dcm_nb`` (3, 3) of a scalar-first quaternion ``q`` (4,) of any non-zero norm.

    The homogeneous form ``(w^2 + x^2 - y^2 - z^2) / |q|^2``, ``2 (x y - w z) / |q|^2``, ...
    """
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    nq = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    C = np.empty((3, 3))
    C[0, 0] = (qw * qw + qx * qx - qy * qy - qz * qz) * nq
    C[0, 1] = 2.0 * (qx * qy - qw * qz) * nq
    C[0, 2] = 2.0 * (qx * qz + qw * qy) * nq
    C[1, 0] = 2.0 * (qx * qy + qw * qz) * nq
    C[1, 1] = (qw * qw - qx * qx + qy * qy - qz * qz) * nq
    C[1, 2] = 2.0 * (qy * qz - qw * qx) * nq
    C[2, 0] = 2.0 * (qx * qz - qw * qy) * nq
    C[2, 1] = 2.0 * (qy * qz + qw * qx) * nq
    C[2, 2] = (qw * qw - qx * qx - qy * qy + qz * qz) * nq
    return C
