"""IMU mounting (sensor frame -> body FRD) and lever arms.

Conventions (see ``docs/mounting.md`` for the worked drive_0708 example)
-----------------------------------------------------------------------
Mounting rotation
    A mounting ``[roll, pitch, yaw]`` in degrees is the attitude of the IMU's case
    axes *relative to the vehicle body frame*, with the same 3-2-1 construction as the
    vehicle attitude: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` with the active rotation
    matrices ``Rx``, ``Ry``, ``Rz``. ``R`` takes IMU-frame vectors to body FRD::

        f_b = R @ f_imu,    omega_b = R @ omega_imu

    (``R`` is ``dcm_b_imu`` the way ``dcm_nb`` is built from the vehicle's Euler
    angles; it is also ROS's ``rpy`` of a child frame ``imu_link`` in ``base_link``.)
    A *list* of rotations ``[rpy_1, ..., rpy_k]`` is applied in order, first ``rpy_1``
    to the raw IMU vector, then ``rpy_2`` to the result and so on: ``R = R_k @ ... @ R_1``.
    Typical use: a coarse axis flip first (``[180, 0, 180]``), then small residual
    misalignment angles measured in the already-flipped frame.
Lever arm
    ``lever_b`` is the position of a sensor (the GNSS antenna) relative to the IMU,
    resolved in body FRD [m] (the config's ``lever_arm_m``)::

        r_ant_n = r_imu_n + dcm_nb @ lever_b
        v_ant_n = v_imu_n + dcm_nb @ (omega_eb_b x lever_b)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "rotation_rpy",
    "mounting_dcm",
    "apply_mounting",
    "rpy_list_from_transposed",
    "lever_arm_pos_n",
    "lever_arm_vel_n",
    "offset_llh",
]

#: WGS-84 semi-major axis [m] and first eccentricity squared.
_A = 6378137.0
_E2 = 6.69437999014e-3

RpyInput = Sequence[float] | Sequence[Sequence[float]] | np.ndarray


def rotation_rpy(rpy_deg: Sequence[float] | np.ndarray) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (3, 3) for one ``[roll, pitch, yaw]`` in degrees."""
    r, p, y = np.deg2rad(np.asarray(rpy_deg, dtype=np.float64).reshape(3))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _as_list(rpy_deg: RpyInput) -> np.ndarray:
    a = np.asarray(rpy_deg, dtype=np.float64)
    if a.shape == (3,):
        return a.reshape(1, 3)
    if a.ndim == 2 and a.shape[1] == 3:
        return a
    raise ValueError(f"mounting_rpy_deg must be [r, p, y] or a list of them, got shape {a.shape}")


def mounting_dcm(rpy_deg: RpyInput) -> np.ndarray:
    """The IMU-to-body rotation ``R = R_k @ ... @ R_1`` (3, 3) of one or a list of rotations.

    Parameters
    ----------
    rpy_deg : [roll, pitch, yaw] or list of them [deg]
        Applied in order (the first to the raw IMU vector).

    Examples
    --------
    >>> np.round(mounting_dcm([180, 0, 180]), 12) + 0.0   # x back, y right, z up -> FRD
    array([[-1.,  0.,  0.],
           [ 0.,  1.,  0.],
           [ 0.,  0., -1.]])
    """
    R = np.eye(3)
    for rpy in _as_list(rpy_deg):
        R = rotation_rpy(rpy) @ R
    return R


def apply_mounting(
    gyro: np.ndarray, acc: np.ndarray, rpy_deg: RpyInput
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate IMU-frame rates into body FRD: ``(R @ gyro, R @ acc)`` row-wise.

    Parameters
    ----------
    gyro : ndarray (N, 3) or (3,)   angular rates in the IMU frame [rad/s]
    acc : ndarray (N, 3) or (3,)    specific forces in the IMU frame [m/s^2]
    rpy_deg : one ``[roll, pitch, yaw]`` or a list of them [deg], see :func:`mounting_dcm`

    Returns
    -------
    gyro_b, acc_b : ndarrays of the input shapes, body frame (FRD)
    """
    R = mounting_dcm(rpy_deg)
    return np.asarray(gyro, dtype=np.float64) @ R.T, np.asarray(acc, dtype=np.float64) @ R.T


def rpy_list_from_transposed(rpy_deg: Sequence[float]) -> list[list[float]]:
    """Express a mounting triple given in the *transposed* convention as a fusionkit list.

    Some tools (Groves-style code such as rtklibexplorer/GNSS_IMU) build
    ``C = (Rz(yaw) Ry(pitch) Rx(roll))^T`` from the triple and use ``f_b = C f_imu``.
    Since ``C = Rx(-roll) Ry(-pitch) Rz(-yaw)``, the same rotation in fusionkit's
    convention is the list ``[[0, 0, -yaw], [0, -pitch, 0], [-roll, 0, 0]]``.

    Returns
    -------
    list of three [roll, pitch, yaw] rotations [deg] with ``mounting_dcm(list) == C``.
    """
    r, p, y = (float(v) for v in rpy_deg)
    return [[0.0, 0.0, -y], [0.0, -p, 0.0], [-r, 0.0, 0.0]]


def lever_arm_pos_n(dcm_nb: np.ndarray, lever_b: Sequence[float] | np.ndarray) -> np.ndarray:
    """NED offset of the lever-arm end from the IMU: ``dcm_nb @ lever_b`` [m].

    Parameters
    ----------
    dcm_nb : ndarray (3, 3) or (N, 3, 3)   body-to-NED rotation
    lever_b : ndarray (3,) or (N, 3)       antenna position relative to the IMU, FRD [m]

    Returns
    -------
    ndarray (3,) or (N, 3)   north, east, down offset [m]
    """
    C = np.asarray(dcm_nb, dtype=np.float64)
    lb = np.asarray(lever_b, dtype=np.float64)
    return np.einsum("...ij,...j->...i", C, lb)


def lever_arm_vel_n(
    dcm_nb: np.ndarray, omega_eb_b: np.ndarray, lever_b: Sequence[float] | np.ndarray
) -> np.ndarray:
    """Velocity of the lever-arm end relative to the IMU: ``dcm_nb @ (omega_eb_b x lever_b)``.

    Parameters
    ----------
    dcm_nb : ndarray (3, 3) or (N, 3, 3)
    omega_eb_b : ndarray (3,) or (N, 3)
        Body rate relative to the Earth, body frame [rad/s]
        (``omega_ib_b - dcm_nb.T @ omega_ie_n``; the gyro rate is close enough for a car).
    lever_b : ndarray (3,) or (N, 3), FRD [m]

    Returns
    -------
    ndarray (3,) or (N, 3)   NED velocity offset [m/s]
    """
    w = np.asarray(omega_eb_b, dtype=np.float64)
    lb = np.asarray(lever_b, dtype=np.float64)
    return lever_arm_pos_n(dcm_nb, np.cross(w, lb))


def offset_llh(
    lat_rad: np.ndarray | float,
    lon_rad: np.ndarray | float,
    h_m: np.ndarray | float,
    d_ned_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geodetic position moved by a small NED offset (WGS-84 radii of curvature).

    Parameters
    ----------
    lat_rad, lon_rad, h_m : scalars or (N,)
    d_ned_m : ndarray (3,) or (N, 3)   offset [m] (a lever arm of a few metres)

    Returns
    -------
    lat_rad, lon_rad, h_m of the moved point
    """
    lat = np.asarray(lat_rad, dtype=np.float64)
    d = np.asarray(d_ned_m, dtype=np.float64)
    s2 = np.sin(lat) ** 2
    rn = _A / np.sqrt(1.0 - _E2 * s2)  # prime vertical
    rm = rn * (1.0 - _E2) / (1.0 - _E2 * s2)  # meridian
    h = np.asarray(h_m, dtype=np.float64)
    return (
        lat + d[..., 0] / (rm + h),
        np.asarray(lon_rad, dtype=np.float64) + d[..., 1] / ((rn + h) * np.cos(lat)),
        h - d[..., 2],
    )
