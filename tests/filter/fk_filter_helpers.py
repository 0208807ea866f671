"""Helpers of the filter tests: linearisation points, an IMU noise spec, kernel pairs."""

from __future__ import annotations

import numpy as np

from fusionkit.nav import attitude
from fusionkit.plugin import ImuNoise


def make_nav(lat_deg: float, vel_n, rpy_deg=(2.0, -3.0, 40.0), h: float = 120.0) -> np.ndarray:
    """A navigation state at ``lat_deg`` with velocity ``vel_n`` and attitude ``rpy_deg``."""
    nav = np.zeros(10)
    nav[0] = np.radians(lat_deg)
    nav[1] = np.radians(20.0)
    nav[2] = h
    nav[3:6] = vel_n
    nav[6:10] = attitude.quat_from_euler(np.radians(rpy_deg))
    return nav


#: (lat_deg, vel_n, rpy_deg, f_b): speeds 0-30 m/s, lat 0-60 deg, non-zero manoeuvre forces.
STATES = [
    (0.0, [0.0, 0.0, 0.0], (0.0, 0.0, 0.0), [0.0, 0.0, -9.78]),
    (30.0, [10.0, 5.0, 0.2], (2.0, -3.0, 40.0), [1.5, 0.8, -9.8]),
    (45.0, [-20.0, 22.0, -0.5], (-4.0, 5.0, 135.0), [-2.0, 3.0, -9.6]),
    (60.0, [25.0, -15.0, 1.0], (8.0, 1.0, -100.0), [0.5, -2.5, -10.2]),
]


def imu_noise(beta=(1 / 300.0, 1 / 200.0, 1 / 100.0)) -> ImuNoise:
    """A tactical/automotive-grade IMU with distinct per-axis figures."""
    b = np.asarray(beta, dtype=float)
    return ImuNoise(
        gyro_psd=np.array([1.0, 1.5, 2.0]) * (3e-4) ** 2,
        acc_psd=np.array([1.0, 1.2, 2.0]) * (7e-4) ** 2,
        gyro_bias_std=np.full(3, 2e-4),
        acc_bias_std=np.full(3, 2e-2),
        gyro_gm_beta=b,
        gyro_gm_std=np.array([5e-5, 6e-5, 7e-5]),
        gyro_rw_psd=np.full(3, 1e-12),
        acc_rw_psd=np.full(3, 4e-8),
    )


def jit_pair(kernel):
    """``(compiled, plain)`` versions of a ``fusionkit._jit.njit`` kernel."""
    return kernel, getattr(kernel, "py_func", kernel)
