"""Builtin alignment: the paper's two-stage INITIAL ALIGNMENT (Fig. 2).

INIT takes position (and velocity) from GPS; COARSE levels from the mean
specific force, calibrates the gyro drift (mean rate minus the Earth rate seen
in the body frame) and takes the azimuth from the tilt-compensated magnetometer
with declination (or from a configured heading, gyrocompassing, or later from
the GNSS course once the vehicle moves); FINE is the navigation EKF run
stationary with zero-velocity updates, planned here and run by the navigator.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from fusionkit.errors import InputError
from fusionkit.nav import earth
from fusionkit.nav.attitude import dcm_from_euler, quat_from_euler
from fusionkit.plugin import (
    Alignment,
    AlignmentResult,
    BuildContext,
    ComponentSpec,
    Params,
    StreamData,
    hookimpl,
)


class TwoStageParams(Params):
    coarse_s: float = Field(60.0, gt=0, description="length of COARSE alignment [s]")
    fine_s: float = Field(120.0, ge=0, description="length of FINE alignment [s] (paper: 180 s in all)")
    start_s: float | None = Field(
        None, description="alignment start [s, input time scale]; default first IMU sample"
    )
    detect_motion: bool = Field(
        False, description="end FINE early when motion is detected (gyro/acc std thresholds)"
    )
    motion_gyro_radps: float = Field(0.02, gt=0)
    motion_acc_mps2: float = Field(0.3, gt=0)
    heading: Literal["magnetometer", "config", "gyrocompass", "gnss_course"] = Field(
        "magnetometer", description="azimuth source for COARSE"
    )
    yaw_deg: float = Field(0.0, description="initial heading when heading=config")
    yaw_std_deg: float = Field(3.0, gt=0, description="1-sigma of the coarse heading")
    course_min_speed_mps: float = Field(
        1.0,
        gt=0,
        description="heading: gnss_course: GNSS horizontal speed at which the course becomes the heading",
    )
    tilt_std_deg: float = Field(0.2, gt=0, description="1-sigma of the coarse roll/pitch")
    calibrate_gyro: bool = Field(
        True, description="take the stationary mean rate (minus Earth rate) as gyro drift"
    )


class TwoStage(Alignment):
    """COARSE (levelling, drift calibration, magnetic azimuth) then FINE (stationary EKF)."""

    def __init__(self, params: TwoStageParams, ctx: BuildContext):
        self.p = params

    def plan(self, imu_head: StreamData) -> tuple[float, float]:
        t0 = float(imu_head.t[0]) if self.p.start_s is None else float(self.p.start_s)
        t_coarse = t0 + self.p.coarse_s
        t_fine = t_coarse + self.p.fine_s
        if self.p.detect_motion and len(imu_head) > 10:
            t = imu_head.t
            g = imu_head.columns["gyro_radps"]
            a = imu_head.columns["acc_mps2"]
            dt = float(np.median(np.diff(t)))
            w = max(2, int(round(1.0 / dt)))  # 1 s windows
            n = (len(t) // w) * w
            gs = g[:n].reshape(-1, w, 3).std(axis=1).max(axis=1)
            acc = np.linalg.norm(a[:n], axis=1).reshape(-1, w).std(axis=1)
            moving = (gs > self.p.motion_gyro_radps) | (acc > self.p.motion_acc_mps2)
            tw = t[w - 1 : n : w]
            after = np.nonzero(moving & (tw > t0))[0]
            if after.size:
                t_move = float(tw[after[0]]) - 1.0
                if t_move < t_coarse:
                    t_coarse = max(t0 + 1.0, t_move)
                t_fine = min(t_fine, max(t_coarse, t_move))
        return t_coarse, t_fine

    def streams_needed(self) -> tuple[str, ...]:
        return ("gps", "magnetometer") if self.p.heading == "magnetometer" else ("gps",)

    def coarse(
        self,
        imu: StreamData,
        gps: StreamData | None,
        mag: StreamData | None,
        declination_rad: float,
    ) -> AlignmentResult:
        if len(imu) < 2:
            raise InputError(f"{imu.source}: alignment: fewer than 2 IMU samples in the COARSE window")
        f = imu.columns["acc_mps2"].mean(axis=0)
        w = imu.columns["gyro_radps"].mean(axis=0)
        roll = math.atan2(-f[1], -f[2])
        pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
        t_end = float(imu.t[-1])
        # INIT: position from GPS (the last fix inside the window, else the first one)
        if gps is not None and len(gps):
            ok = np.isfinite(gps.columns["lat_rad"])
            idx = np.nonzero(ok & (gps.t <= t_end))[0]
            if idx.size == 0:
                idx = np.nonzero(ok)[0][:1]
            if idx.size == 0:
                raise InputError(f"{gps.source}: alignment: no usable GPS fix for INIT")
            k = int(idx[-1])
            lat, lon, h = (float(gps.columns[c][k]) for c in ("lat_rad", "lon_rad", "h_m"))
            pos_source = "gps"
        else:
            raise InputError(f"{imu.source}: alignment needs a GPS stream for the INIT position")
        info: dict[str, object] = {
            "position": pos_source,
            "roll_deg": math.degrees(roll),
            "pitch_deg": math.degrees(pitch),
        }
        yaw_std = math.radians(self.p.yaw_std_deg)
        heading = self.p.heading
        if heading == "magnetometer":
            if mag is None or len(mag) == 0:
                raise InputError(
                    f"{imu.source}: alignment.params.heading: magnetometer, but there is no magnetometer "
                    "stream; give inputs.magnetometer or choose heading: config | gnss_course | gyrocompass"
                )
            sel = (mag.t >= imu.t[0]) & (mag.t <= t_end)
            m = mag.columns["mag_uT"][sel] if sel.any() else mag.columns["mag_uT"][:10]
            from fusionkit_builtins.aiding.magnetometer import mag_heading

            yaw = mag_heading(np.nanmean(m, axis=0), roll, pitch, declination_rad)
        elif heading == "config":
            yaw = math.radians(self.p.yaw_deg)
        elif heading == "gyrocompass":
            # the horizontal Earth rate points north: w_n = C_nb w_b
            c_level = dcm_from_euler(np.array([roll, pitch, 0.0]))
            wl = c_level @ w
            yaw = math.atan2(-wl[1], wl[0])
            wh = earth.OMEGA_IE * math.cos(lat)
            yaw_std = max(
                yaw_std, float(np.std(imu.columns["gyro_radps"][:, :2])) / max(wh, 1e-9) / math.sqrt(len(imu))
            )
        else:  # gnss_course: decided by the navigator once the vehicle moves
            yaw = 0.0
            yaw_std = math.pi
            info["heading_pending"] = True
            info["course_min_speed_mps"] = self.p.course_min_speed_mps
        info["yaw_deg"] = math.degrees(yaw)
        info["heading"] = heading
        rpy = np.array([roll, pitch, yaw])
        q = quat_from_euler(rpy)
        gyro_bias = np.zeros(3)
        if self.p.calibrate_gyro:
            dcm_nb = dcm_from_euler(rpy)
            w_ie_b = dcm_nb.T @ earth.omega_ie_n(lat)
            gyro_bias = w - (w_ie_b if heading != "gnss_course" else 0.0)
        nav = np.array([lat, lon, h, 0.0, 0.0, 0.0, *q])
        tilt = math.radians(self.p.tilt_std_deg)
        return AlignmentResult(
            nav,
            t_end,
            gyro_bias,
            np.zeros(3),
            np.array([tilt, tilt, yaw_std]),
            info,
            heading_pending=heading == "gnss_course",
            course_min_speed_mps=self.p.course_min_speed_mps if heading == "gnss_course" else 3.0,
        )


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "alignment",
            "two_stage",
            TwoStageParams,
            TwoStage,
            "paper's INITIAL ALIGNMENT: coarse (levelling, drift, magnetic azimuth) then fine (EKF)",
        ),
    ]
