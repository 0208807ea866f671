"""Compiled helpers of the navigation loop (per block and per epoch, never per sample in Python).

Each is a plain loop over float64 arrays; with ``FUSIONKIT_JIT=0`` the same source
runs as Python (tests hold the two equal).
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit import njit
from fusionkit._jit.geo import dcm_from_quat1

__all__ = ["compensate_increments", "dcm_from_quat1", "epoch_prep", "reset_core_states"]


@njit
def compensate_increments(
    dt: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    i0: int,
    i1: int,
    gyro_bias: np.ndarray,
    acc_bias: np.ndarray,
    dtheta: np.ndarray,
    dvel: np.ndarray,
    stats: np.ndarray,
) -> None:
    """Increments of samples ``i0..i1-1`` with the bias estimates removed, and block statistics.

    ``dtheta[k] = (gyro[i] - gyro_bias) dt[i]``, ``dvel[k] = (acc[i] - acc_bias) dt[i]``
    (k = i - i0). ``stats`` (9,) accumulates: [0:3] sum of dvel, [3] sum of dt,
    [4] max |gyro| over the axes, [5] max |gyro_z|, [6] sum |acc|, [7] sum |acc|^2,
    [8] number of samples, [9] max horizontal (body x-y) specific force [m/s^2].
    """
    for i in range(i0, i1):
        k = i - i0
        d = dt[i]
        na2 = 0.0
        for a in range(3):
            g = gyro[i, a]
            f = acc[i, a]
            dtheta[k, a] = (g - gyro_bias[a]) * d
            dv = (f - acc_bias[a]) * d
            dvel[k, a] = dv
            stats[a] += dv
            ag = abs(g)
            if ag > stats[4]:
                stats[4] = ag
            na2 += f * f
        if abs(gyro[i, 2]) > stats[5]:
            stats[5] = abs(gyro[i, 2])
        stats[6] += math.sqrt(na2)
        stats[7] += na2
        stats[3] += d
        stats[8] += 1.0
        fxy = math.sqrt(acc[i, 0] * acc[i, 0] + acc[i, 1] * acc[i, 1])
        if fxy > stats[9]:
            stats[9] = fxy


@njit
def reset_core_states(x: np.ndarray, gyro_cal: np.ndarray, acc_cal: np.ndarray) -> None:
    """After the feedback of the core 15-state models (state order of ``fusionkit.nav.errormodel``):
    zero the navigation errors, move the body-frame gyro (6:9) and accelerometer (12:15) error
    estimates into the IMU calibration and zero them. In place."""
    for i in range(6):
        x[i] = 0.0
    for i in range(9, 12):
        x[i] = 0.0
    for a in range(3):
        gyro_cal[a] += x[6 + a]
        acc_cal[a] += x[12 + a]
        x[6 + a] = 0.0
        x[12 + a] = 0.0


@njit
def epoch_prep(
    nav: np.ndarray, stats: np.ndarray, f_b: np.ndarray, gyro_still: float, acc_still: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """What an epoch needs from its block, in one call.

    Returns ``dcm_nb`` (3, 3) of ``nav``, the mean specific force in the nav frame ``f_n`` (3,)
    and whether the block was a standstill (largest |gyro| below ``gyro_still`` [rad/s] and the
    spread of |acc| below ``acc_still`` [m/s^2], over at least 5 samples). ``f_b`` (3,) is updated
    in place to the block's mean specific force when the block has samples (``stats`` as filled by
    :func:`compensate_increments`).
    """
    dcm = dcm_from_quat1(nav[6:10])
    if stats[3] > 0.0:
        for a in range(3):
            f_b[a] = stats[a] / stats[3]
    f_n = np.empty(3)
    for r in range(3):
        f_n[r] = dcm[r, 0] * f_b[0] + dcm[r, 1] * f_b[1] + dcm[r, 2] * f_b[2]
    still = False
    if stats[8] >= 5.0:
        mean = stats[6] / stats[8]
        var = max(stats[7] / stats[8] - mean * mean, 0.0)
        still = stats[4] < gyro_still and var < acc_still * acc_still
    return dcm, f_n, still
