"""Attitude algebra: quaternions, direction cosine matrices, Euler angles, rotation vectors.

Conventions
-----------
Quaternions
    Scalar-first ``q = [w, x, y, z]``, Hamilton product (``i j = k``). A
    quaternion ``q_nb`` maps body vectors into the navigation frame,
    ``v_n = q_nb * v_b * conj(q_nb)``, exactly like ``dcm_nb`` (``v_n = dcm_nb @ v_b``);
    composition reads ``q_nc = q_nb * q_bc``. Functions returning a quaternion
    from another representation give the one with ``w >= 0``.
DCM
    ``dcm_ab`` (3x3) maps frame-``b`` coordinates to frame ``a``.
Euler angles
    ``rpy = [roll, pitch, yaw]`` [rad] of the 3-2-1 (z-y-x) sequence:
    ``dcm_nb = Rz(yaw) Ry(pitch) Rx(roll)``. Outputs have roll and yaw in
    ``[-pi, pi)`` and pitch in ``[-pi/2, pi/2]``; at pitch = +-pi/2 (gimbal lock)
    roll and yaw are not unique.
Rotation vectors
    ``rv = angle * axis`` [rad]; ``exp`` of ``[rv x]`` is the DCM. Outputs have
    ``|rv| <= pi``. Small angles use Taylor series, so nothing divides by zero.

Every function batches over leading axes (``(..., 4)``, ``(..., 3)``, ``(..., 3, 3)``).
The converters come in ``X_from_Y`` / ``Y_from_X`` pairs (the ``from_*``/``as_*``
pairs of scipy's ``Rotation``): quaternion <-> DCM, Euler <-> DCM, Euler <->
quaternion, rotation vector <-> quaternion, rotation vector <-> DCM.

Examples
--------
>>> import numpy as np
>>> from fusionkit.nav import attitude as att
>>> q = att.quat_from_euler([0.0, 0.0, np.pi / 2])      # yaw 90 deg: body x points East
>>> np.round(att.quat_rotate(q, [1.0, 0.0, 0.0]), 12)
array([0., 1., 0.])
>>> np.allclose(att.dcm_from_quat(q) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
True
>>> rpy = np.array([0.1, -0.2, 3.0])
>>> np.allclose(att.euler_from_dcm(att.dcm_from_euler(rpy)), rpy)
True
>>> np.allclose(att.rotvec_from_quat(att.quat_from_rotvec([0.0, 0.0, 1e-9])), [0.0, 0.0, 1e-9])
True
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fusionkit._jit import geo as _geo
from fusionkit._jit import plain

__all__ = [
    "dcm_from_euler",
    "dcm_from_quat",
    "dcm_from_rotvec",
    "euler_from_dcm",
    "euler_from_quat",
    "quat_conjugate",
    "quat_from_dcm",
    "quat_from_euler",
    "quat_from_rotvec",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "rotvec_from_dcm",
    "rotvec_from_quat",
    "skew",
    "wrap_angle",
]

# The compiled kernels' arithmetic-only sources, which broadcast over arrays: one implementation.
_quat_mul = plain(_geo.quat_mul)
_rotvec_series = plain(_geo.rotvec_series)

#: Below this squared angle [rad^2] the small-angle series are used (error < 1e-20).
_SMALL2 = 1e-6


def _f(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def wrap_angle(a: Any) -> np.ndarray:
    """Wrap angles [rad] into ``[-pi, pi)``.

    Parameters
    ----------
    a : array_like, shape (...)

    Returns
    -------
    ndarray, shape (...)
    """
    a = _f(a)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def skew(v: Any) -> np.ndarray:
    """Skew-symmetric cross-product matrix ``[v x]``, so ``skew(a) @ b == cross(a, b)``.

    Parameters
    ----------
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    v = _f(v)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def quat_multiply(p: Any, q: Any) -> np.ndarray:
    """Hamilton product ``p * q`` (scalar first).

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    p = _f(p)
    q = _f(q)
    return np.stack(_quat_mul(*np.moveaxis(p, -1, 0), *np.moveaxis(q, -1, 0)), axis=-1)


def quat_conjugate(q: Any) -> np.ndarray:
    """Conjugate ``[w, -x, -y, -z]`` (the inverse of a unit quaternion: ``q_bn`` from ``q_nb``).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    q = _f(q).copy()
    q[..., 1:] *= -1.0
    return q


def quat_normalize(q: Any) -> np.ndarray:
    """Scale to unit norm.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    q = _f(q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_rotate(q: Any, v: Any) -> np.ndarray:
    """Rotate vectors: ``q * v * conj(q)``, e.g. ``v_n = quat_rotate(q_nb, v_b)``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternion.
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    q = _f(q)
    v = _f(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def dcm_from_quat(q: Any) -> np.ndarray:
    """DCM of a quaternion: ``dcm_nb`` from ``q_nb``.

    The quaternion is normalised first.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    c = np.empty(q.shape[:-1] + (3, 3))
    c[..., 0, 0] = w * w + x * x - y * y - z * z
    c[..., 0, 1] = 2.0 * (x * y - w * z)
    c[..., 0, 2] = 2.0 * (x * z + w * y)
    c[..., 1, 0] = 2.0 * (x * y + w * z)
    c[..., 1, 1] = w * w - x * x + y * y - z * z
    c[..., 1, 2] = 2.0 * (y * z - w * x)
    c[..., 2, 0] = 2.0 * (x * z - w * y)
    c[..., 2, 1] = 2.0 * (y * z + w * x)
    c[..., 2, 2] = w * w - x * x - y * y + z * z
    return c


def quat_from_dcm(dcm: Any) -> np.ndarray:
    """Quaternion of a DCM by Shepperd's method (stable for every rotation), ``w >= 0``.

    Shepperd (1978): the largest of ``4w^2, 4x^2, 4y^2, 4z^2`` (from the trace
    and the diagonal) is taken as pivot, so no small square root is divided by.

    Parameters
    ----------
    dcm : array_like, shape (..., 3, 3)
        A rotation matrix ``dcm_nb``.

    Returns
    -------
    ndarray, shape (..., 4)
        ``q_nb``, unit norm, ``w >= 0``.
    """
    c = _f(dcm)
    c00, c01, c02 = c[..., 0, 0], c[..., 0, 1], c[..., 0, 2]
    c10, c11, c12 = c[..., 1, 0], c[..., 1, 1], c[..., 1, 2]
    c20, c21, c22 = c[..., 2, 0], c[..., 2, 1], c[..., 2, 2]
    tr = c00 + c11 + c22
    # Four candidates, each scaled by 4*pivot component (unnormalised).
    cand = np.stack(
        [
            np.stack([1.0 + tr, c21 - c12, c02 - c20, c10 - c01], axis=-1),
            np.stack([c21 - c12, 1.0 + 2.0 * c00 - tr, c01 + c10, c02 + c20], axis=-1),
            np.stack([c02 - c20, c01 + c10, 1.0 + 2.0 * c11 - tr, c12 + c21], axis=-1),
            np.stack([c10 - c01, c02 + c20, c12 + c21, 1.0 + 2.0 * c22 - tr], axis=-1),
        ],
        axis=-2,
    )
    piv = np.stack([tr, c00, c11, c22], axis=-1)
    idx = np.argmax(piv, axis=-1)
    q = np.take_along_axis(cand, idx[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def dcm_from_euler(rpy: Any) -> np.ndarray:
    """DCM ``dcm_nb = Rz(yaw) Ry(pitch) Rx(roll)`` from 3-2-1 Euler angles.

    Parameters
    ----------
    rpy : array_like, shape (..., 3)
        ``[roll, pitch, yaw]`` [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    e = _f(rpy)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    sp, cp = np.sin(e[..., 1]), np.cos(e[..., 1])
    sy, cy = np.sin(e[..., 2]), np.cos(e[..., 2])
    c = np.empty(e.shape[:-1] + (3, 3))
    c[..., 0, 0] = cp * cy
    c[..., 0, 1] = -cr * sy + sr * sp * cy
    c[..., 0, 2] = sr * sy + cr * sp * cy
    c[..., 1, 0] = cp * sy
    c[..., 1, 1] = cr * cy + sr * sp * sy
    c[..., 1, 2] = -sr * cy + cr * sp * sy
    c[..., 2, 0] = -sp
    c[..., 2, 1] = sr * cp
    c[..., 2, 2] = cr * cp
    return c


def _euler_from_elements(c00: Any, c10: Any, c20: Any, c21: Any, c22: Any) -> np.ndarray:
    roll = np.arctan2(c21, c22)
    pitch = np.arctan2(-c20, np.hypot(c21, c22))
    yaw = np.arctan2(c10, c00)
    return np.stack([wrap_angle(roll), pitch, wrap_angle(yaw)], axis=-1)


def euler_from_dcm(dcm: Any) -> np.ndarray:
    """3-2-1 Euler angles of ``dcm_nb``.

    Parameters
    ----------
    dcm : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
        ``[roll, pitch, yaw]`` [rad]; roll, yaw in ``[-pi, pi)``, pitch in ``[-pi/2, pi/2]``.
    """
    c = _f(dcm)
    return _euler_from_elements(
        c[..., 0, 0], c[..., 1, 0], c[..., 2, 0], c[..., 2, 1], c[..., 2, 2]
    )


def quat_from_euler(rpy: Any) -> np.ndarray:
    """Quaternion ``q_nb = qz(yaw) * qy(pitch) * qx(roll)`` from 3-2-1 Euler angles.

    Parameters
    ----------
    rpy : array_like, shape (..., 3)
        ``[roll, pitch, yaw]`` [rad].

    Returns
    -------
    ndarray, shape (..., 4)
        ``q_nb`` (sign as produced by the half-angle formula; ``w >= 0`` for
        angles within ``[-pi, pi]``).
    """
    e = 0.5 * _f(rpy)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    sp, cp = np.sin(e[..., 1]), np.cos(e[..., 1])
    sy, cy = np.sin(e[..., 2]), np.cos(e[..., 2])
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def euler_from_quat(q: Any) -> np.ndarray:
    """3-2-1 Euler angles of ``q_nb`` (normalised first).

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    ndarray, shape (..., 3)
        ``[roll, pitch, yaw]`` [rad], ranges as :func:`euler_from_dcm`.
    """
    q = quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    c00 = w * w + x * x - y * y - z * z
    c10 = 2.0 * (x * y + w * z)
    c20 = 2.0 * (x * z - w * y)
    c21 = 2.0 * (y * z + w * x)
    c22 = w * w - x * x - y * y + z * z
    return _euler_from_elements(c00, c10, c20, c21, c22)


def quat_from_rotvec(rv: Any) -> np.ndarray:
    """Quaternion ``[cos(a/2), sin(a/2) rv/a]`` of a rotation vector (exp); series for small a.

    Parameters
    ----------
    rv : array_like, shape (..., 3)
        Rotation vector [rad].

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternion (``w >= 0`` when ``|rv| <= pi``).
    """
    rv = _f(rv)
    a2 = np.sum(rv * rv, axis=-1)
    small = a2 < _SMALL2
    a = np.sqrt(a2)
    a_safe = np.where(small, 1.0, a)
    w_small, k_small = _rotvec_series(a2)
    w = np.where(small, w_small, np.cos(0.5 * a))
    k = np.where(small, k_small, np.sin(0.5 * a) / a_safe)
    return np.concatenate([w[..., None], k[..., None] * rv], axis=-1)


def rotvec_from_quat(q: Any) -> np.ndarray:
    """Rotation vector of a quaternion (``log``), ``|rv| <= pi``, series for small angles.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternion (normalised first; ``q`` and ``-q`` give the same result).

    Returns
    -------
    ndarray, shape (..., 3)
        Rotation vector [rad].
    """
    q = quat_normalize(q)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w = q[..., 0]
    v = q[..., 1:]
    s2 = np.sum(v * v, axis=-1)
    s = np.sqrt(s2)
    small = s2 < _SMALL2 * 1e-2
    # 2 atan(s/w)/s = 2/w (1 - x^2/3 + x^4/5), x = s/w, w ~ 1 here.
    x2 = s2 / (w * w)
    k_small = 2.0 / w * (1.0 - x2 / 3.0 + x2 * x2 / 5.0)
    k = np.where(small, k_small, 2.0 * np.arctan2(s, w) / np.where(small, 1.0, s))
    return k[..., None] * v


def dcm_from_rotvec(rv: Any) -> np.ndarray:
    """DCM of a rotation vector by Rodrigues' formula ``I + a1 [rv x] + a2 [rv x]^2``.

    ``a1 = sin(a)/a``, ``a2 = (1 - cos a)/a^2``, with series for small ``a``.

    Parameters
    ----------
    rv : array_like, shape (..., 3)
        Rotation vector [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    rv = _f(rv)
    a2 = np.sum(rv * rv, axis=-1)
    small = a2 < _SMALL2
    a = np.sqrt(a2)
    a_safe = np.where(small, 1.0, a)
    c1 = np.where(small, 1.0 - a2 / 6.0 + a2 * a2 / 120.0, np.sin(a) / a_safe)
    c2 = np.where(small, 0.5 - a2 / 24.0 + a2 * a2 / 720.0, (1.0 - np.cos(a)) / (a_safe * a_safe))
    k = skew(rv)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + c1[..., None, None] * k + c2[..., None, None] * (k @ k)


def rotvec_from_dcm(dcm: Any) -> np.ndarray:
    """Rotation vector of a DCM (through :func:`quat_from_dcm`, stable up to angle pi).

    Parameters
    ----------
    dcm : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
        Rotation vector [rad], ``|rv| <= pi``.
    """
    return rotvec_from_quat(quat_from_dcm(dcm))
