"""INIT -> COARSE -> FINE: the alignment hand-over, and the heading from the GNSS course.

:meth:`Initialiser.align` gathers the COARSE window from the IMU blocks, runs the alignment
plugin and builds the filter's first state and covariance. While the alignment's heading is
pending (:attr:`fusionkit.plugin.AlignmentResult.heading_pending`), :meth:`Initialiser.heading_from_course`
takes it from the course of the first GNSS fix fast enough, and until then follows the fixes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from fusionkit.engine.ekf import Ekf
from fusionkit.engine.recorder import RunRecorder
from fusionkit.errors import InputError
from fusionkit.nav import earth
from fusionkit.nav.attitude import euler_from_quat, quat_from_euler
from fusionkit.plugin import Alignment, AlignmentResult, ErrorModel, Fix, ImuNoise, StreamData

__all__ = ["Aligned", "Initialiser"]


@dataclass
class Aligned:
    """The outcome of :meth:`Initialiser.align`."""

    result: AlignmentResult
    coarse: StreamData  # the IMU samples of COARSE (already used)
    rest: StreamData  # the samples of the gathered blocks after COARSE (to navigate)
    t_fine: float  # end of FINE [s]


class Initialiser:
    """The alignment hand-over and the GNSS-course heading.

    Parameters
    ----------
    alignment : the alignment plugin
    model : the error model (state names)
    noise : the IMU noise (P0)
    rec : events
    """

    def __init__(self, alignment: Alignment, model: ErrorModel, noise: ImuNoise, rec: RunRecorder):
        self.alignment = alignment
        self.model = model
        self.noise = noise
        self.rec = rec
        self.heading_pending = False
        self.course_min_speed = 3.0
        self._i_pos = [model.index(n) for n in ("dlat", "dlon", "dh")]
        self._i_vel = [model.index(n) for n in ("dVn", "dVe", "dVd")]
        self._i_yaw = model.index("phiD")

    def align(
        self,
        first: StreamData,
        blocks: Iterator[StreamData],
        prepare: Callable[[StreamData], StreamData],
        gps: StreamData | None,
        mag: StreamData | None,
        declination_rad: float,
    ) -> Aligned:
        """Gather the COARSE window (it may span several IMU blocks) and run the coarse alignment."""
        self.alignment.bind(gps, mag)
        t_coarse, t_fine = self.alignment.plan(first)
        head = [first]
        while head[-1].t[-1] < t_coarse:
            nxt = next(blocks, None)
            if nxt is None:
                break
            head.append(prepare(nxt))
        imu0 = StreamData.concat(head)
        in_coarse = imu0.t <= t_coarse
        if in_coarse.sum() < 2:
            raise InputError(f"{imu0.source or 'inputs.imu'}: alignment: COARSE window has no IMU samples")
        coarse = imu0.select(in_coarse)
        res = self.alignment.coarse(coarse, gps, mag, declination_rad)
        self.heading_pending = bool(res.heading_pending)
        self.course_min_speed = float(res.course_min_speed_mps)
        self.rec.event(
            res.t, "COARSE done", **{k: v for k, v in res.info.items() if isinstance(v, (int, float, str))}
        )
        return Aligned(res, coarse, imu0.select(~in_coarse), t_fine)

    def initial_covariance(self, res: AlignmentResult, cfg: Any, nav: np.ndarray) -> np.ndarray:
        """``P0`` from the GNSS spec's position figures (or ``filter.init_pos_std_m``), the
        configured velocity sigma and the alignment's attitude sigmas."""
        spec_gps = getattr(cfg.sensors, "gps", None)
        pos_std = np.full(3, cfg.filter.init_pos_std_m)
        if spec_gps is not None and np.any(spec_gps.si().pos_std_m > 0):
            pos_std = np.maximum(spec_gps.si().pos_std_m, 0.01)
        if res.pos_std_m is not None:
            pos_std = np.asarray(res.pos_std_m, float)
        vel_std = np.full(3, cfg.filter.init_vel_std_mps)
        if res.vel_std_mps is not None:
            vel_std = np.asarray(res.vel_std_mps, float)
        att_std = np.asarray(res.att_std_rad, float)
        P = self.model.initial_covariance(self.noise, pos_std, vel_std, att_std, nav)
        # the alignment's own sensor-error sigmas replace the spec's (an uncalibrated start)
        for names, std in (
            (("wdrN", "wdrE", "wdrD"), res.gyro_bias_std_radps),
            (("BN", "BE", "BD"), res.acc_bias_std_mps2),
        ):
            if std is not None and all(n in self.model.state_names for n in names):
                idx = [self.model.index(n) for n in names]
                P[np.ix_(idx, idx)] = 0.0
                P[idx, idx] = np.asarray(std, float) ** 2
        return P

    def heading_from_course(self, nav: np.ndarray, ekf: Ekf, fix: Fix | None, in_fine: bool) -> np.ndarray:
        """With the heading pending: the yaw from the course of ``fix`` once the vehicle is fast
        enough (the velocity from the fix, the position reset to it); slower, outside FINE, the
        INS follows the fix (no heading yet, so no inertial navigation: INIT of Fig. 2)."""
        if fix is None:
            return nav
        vel = fix.vel_n_mps
        if not np.isfinite(vel).all():
            return nav
        speed = math.hypot(vel[0], vel[1])
        if speed < self.course_min_speed:
            if not in_fine:
                nav = self.reset_to_fix(nav, ekf, fix)
                nav[3:6] = vel
            return nav
        rpy = euler_from_quat(nav[6:10])
        rpy[2] = math.atan2(vel[1], vel[0])
        nav[6:10] = quat_from_euler(rpy)
        nav[3:6] = vel
        ekf.x[ekf.nav_idx] = 0.0
        ekf.reset_block([self._i_yaw], [math.radians(5.0) ** 2])
        ekf.reset_block(self._i_vel, [0.3**2] * 3)
        nav = self.reset_to_fix(nav, ekf, fix)  # the position coasted without a heading until now
        self.heading_pending = False
        self.rec.event(fix.t, "heading from GNSS course", yaw_deg=math.degrees(rpy[2]), speed_mps=speed)
        return nav

    def reset_to_fix(self, nav: np.ndarray, ekf: Ekf, fix: Fix) -> np.ndarray:
        """INS position := the fix moved from the antenna to the IMU; its P block := the fix's R."""
        from fusionkit._jit.navigator import dcm_from_quat1

        lat, lon, h = fix.lat_rad, fix.lon_rad, fix.h_m
        lever_n = dcm_from_quat1(nav[6:10]) @ fix.lever_arm_b_m
        r_m, r_p = (float(r) for r in earth.radii(lat))
        scale = (r_m + h, (r_p + h) * math.cos(lat), -1.0)
        nav[0] = lat - lever_n[0] / scale[0]
        nav[1] = lon - lever_n[1] / scale[1]
        nav[2] = h + lever_n[2]
        ekf.reset_block(self._i_pos, [float(fix.pos_var_m2[j]) / scale[j] ** 2 for j in range(3)])
        return nav
