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
    max_start_speed_mps: float = Field(
        1.0,
        gt=0,
        description="GNSS horizontal speed at the start above which the start is not static (an error)",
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

    def _check_at_rest(self, gps: StreamData | None, t0: float, t1: float) -> None:
        """A static alignment of a moving vehicle levels on its acceleration and starts at zero
        velocity: stop, naming the GNSS speed at the start and the alignments that fit."""
        start = _speed_at_start(gps, t0, t1)
        if start is not None and start[1] > self.p.max_start_speed_mps:
            where = gps.source if gps is not None and gps.source else "inputs.gps"
            raise InputError(
                f"pipeline.alignment: two_stage needs a vehicle at rest, but the GNSS speed at the start "
                f"is {start[1]:.2f} m/s (t={start[0]:.3f}, {where}); use alignment name: in_motion "
                "(a moving start) or auto (chooses from the data)"
            )

    def coarse(
        self,
        imu: StreamData,
        gps: StreamData | None,
        mag: StreamData | None,
        declination_rad: float,
    ) -> AlignmentResult:
        if self.p.start_s is not None:
            imu = imu.select(imu.t >= self.p.start_s)
        if len(imu) < 2:
            raise InputError(f"{imu.source}: alignment: fewer than 2 IMU samples in the COARSE window")
        f = imu.columns["acc_mps2"].mean(axis=0)
        w = imu.columns["gyro_radps"].mean(axis=0)
        roll = math.atan2(-f[1], -f[2])
        pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
        t_end = float(imu.t[-1])
        self._check_at_rest(gps, float(imu.t[0]), t_end)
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
            if not sel.any():
                raise InputError(
                    f"{mag.source or 'inputs.magnetometer'}: alignment: no magnetometer sample in the "
                    f"COARSE window [{float(imu.t[0]):.3f}, {t_end:.3f}] s (the stream spans "
                    f"[{float(mag.t[0]):.3f}, {float(mag.t[-1]):.3f}] s); check the time scales or choose "
                    "pipeline.alignment.params.heading: config | gnss_course | gyrocompass"
                )
            m = mag.columns["mag_uT"][sel]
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
        info["method"] = "two_stage"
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


# ---- in-motion alignment -------------------------------------------------------------------


def _gnss_velocity_series(gps: StreamData, source: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """The antenna's GNSS velocity samples ``(t (M,), vel_n (M, 3))``: the stream's velocity
    columns (``velocity``; ``auto`` when any is finite), else differenced positions (at the
    midpoints of consecutive fixes, ``positions``)."""
    vel = gps.columns.get("vel_n_mps")
    if source != "positions" and vel is not None and np.isfinite(vel[:, :2]).any():
        return gps.t, vel
    lat, lon, h = (gps.columns[c] for c in ("lat_rad", "lon_rad", "h_m"))
    ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(h)
    t, lat, lon, h = gps.t[ok], lat[ok], lon[ok], h[ok]
    if len(t) < 2:
        return np.zeros(0), np.zeros((0, 3))
    r_m, r_p = earth.radii(lat[:-1])
    dt = np.diff(t)
    v = np.column_stack(
        [
            np.diff(lat) * (r_m + h[:-1]) / dt,
            np.diff(lon) * (r_p + h[:-1]) * np.cos(lat[:-1]) / dt,
            -np.diff(h) / dt,
        ]
    )
    return 0.5 * (t[1:] + t[:-1]), v


def _speed_at_start(gps: StreamData | None, t0: float, t1: float) -> tuple[float, float] | None:
    """``(t, horizontal GNSS speed)`` of the first GNSS velocity in ``[t0, t1]``, or None."""
    if gps is None or len(gps) < 2:
        return None
    t, vel = _gnss_velocity_series(gps)
    idx = np.nonzero((t >= t0 - 1e-9) & (t <= t1 + 1e-9) & np.isfinite(vel[:, :2]).all(axis=1))[0]
    if idx.size == 0:
        return None
    k = int(idx[0])
    return float(t[k]), float(math.hypot(vel[k, 0], vel[k, 1]))


def _rot(rv: np.ndarray) -> np.ndarray:
    """The rotation matrix of rotation vector ``rv`` (Rodrigues)."""
    a = float(np.linalg.norm(rv))
    k = np.array([[0.0, -rv[2], rv[1]], [rv[2], 0.0, -rv[0]], [-rv[1], rv[0], 0.0]])
    if a < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(a) / a * k + (1.0 - math.cos(a)) / a**2 * (k @ k)


def _roll_pitch(f_b: np.ndarray, f_n: np.ndarray, yaw: float) -> tuple[float, float]:
    """Roll and pitch with ``R_z(yaw) R_y(pitch) R_x(roll) f_b = f_n`` (directions matched)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    u = np.array([cy * f_n[0] + sy * f_n[1], -sy * f_n[0] + cy * f_n[1], f_n[2]])  # heading frame
    u = u / np.linalg.norm(u)
    b = f_b / np.linalg.norm(f_b)
    # x: cos(p) u_x - sin(p) u_z = b_x  (R_y(p)^T u = R_x(r) b, and R_x keeps x)
    r = math.hypot(u[0], u[2])
    alpha = math.atan2(-u[2], u[0])
    d = math.acos(max(-1.0, min(1.0, b[0] / r)))
    cands = [alpha + d, alpha - d]
    lev = math.atan2(b[0], math.hypot(b[1], b[2]))  # the static levelling's pitch
    pitch = min(cands, key=lambda p: abs(math.remainder(p - lev, 2 * math.pi)))
    pitch = math.remainder(pitch, 2 * math.pi)
    cp, sp = math.cos(pitch), math.sin(pitch)
    w = np.array([cp * u[0] - sp * u[2], u[1], sp * u[0] + cp * u[2]])
    roll = math.atan2(w[2], w[1]) - math.atan2(b[2], b[1])
    return math.remainder(roll, 2 * math.pi), pitch


def _spec_mean(sensors: object, field_name: str) -> float | None:
    imu = getattr(sensors, "imu", None)
    v = getattr(imu, field_name, None) if imu is not None else None
    if v is None:
        return None
    val = float(np.mean(np.abs(np.atleast_1d(np.asarray(v, float)))))
    return val if val > 0 else None


class InMotionParams(Params):
    start_s: float | None = Field(
        None, description="alignment start [s, input time scale]; default first IMU sample"
    )
    window_s: float = Field(
        2.0,
        gt=0,
        description="window over which the GNSS acceleration and the specific force are averaged [s]",
    )
    min_speed_mps: float = Field(
        3.0, gt=0, description="horizontal GNSS speed needed in the window (heading from the course) [m/s]"
    )
    min_epochs: int = Field(3, ge=2, description="GNSS velocity epochs needed in the window")
    max_wait_s: float = Field(
        120.0, gt=0, description="stop (error) when no window qualifies this long after the start [s]"
    )
    velocity_from: Literal["auto", "velocity", "positions"] = Field(
        "auto",
        description="GNSS velocity from the stream's velocity columns or from differenced positions "
        "(auto: the columns when the stream has them)",
    )
    sideslip_std_deg: float = Field(
        0.5, ge=0, description="1-sigma of the no-sideslip assumption (course against heading) [deg]"
    )
    tilt_std_floor_deg: float = Field(0.05, gt=0, description="lower bound of the roll/pitch 1-sigma [deg]")
    gyro_bias_std_deg_per_h: float | None = Field(
        None, gt=0, description="1-sigma of the (uncalibrated) gyro bias [deg/h]; default the IMU spec's"
    )
    acc_bias_std_mg: float | None = Field(
        None, gt=0, description="1-sigma of the accelerometer bias [mg]; default the IMU spec's"
    )


class InMotion(Alignment):
    """Alignment of a vehicle already moving, from the GNSS velocity and the IMU.

    - velocity: a line fitted through the window's GNSS velocities, at the window's end,
      moved from the antenna to the IMU with the lever arm;
    - heading: the course over ground of the IMU (no sideslip);
    - roll, pitch: the mean specific force over the window, expressed in the body frame at the
      window's end with the gyros, matched to the mean specific force that the GNSS
      acceleration implies in the navigation frame, ``a_n - g_n + (2 w_ie + w_en) x v_n``;
    - sensor biases: zero, their covariance the IMU spec's turn-on figures (or the params').

    No FINE: navigation starts at the end of the window.
    """

    def __init__(self, params: InMotionParams, ctx: BuildContext):
        self.p = params
        self.lever_b = np.asarray(ctx.lever_arm_m, float)
        self.sensors = ctx.sensors
        self.gps: StreamData | None = None
        self.window_s = params.window_s

    def streams_needed(self) -> tuple[str, ...]:
        return ("gps",)  # velocity and heading come from the GNSS

    def bind(self, gps: StreamData | None, mag: StreamData | None) -> None:
        self.gps = gps

    def _series(self) -> tuple[StreamData, np.ndarray, np.ndarray]:
        if self.gps is None or len(self.gps) < 2:
            raise InputError("inputs.gps: alignment in_motion needs a GNSS stream (velocity or positions)")
        t, v = _gnss_velocity_series(self.gps, self.p.velocity_from)
        return self.gps, t, v

    def plan(self, imu_head: StreamData) -> tuple[float, float]:
        t0 = float(imu_head.t[0]) if self.p.start_s is None else float(self.p.start_s)
        gps, t, vel = self._series()
        if len(t) > 1:  # room for min_epochs epochs at the stream's rate
            self.window_s = max(self.p.window_s, (self.p.min_epochs - 1) * float(np.median(np.diff(t))))
        speed = np.hypot(vel[:, 0], vel[:, 1])
        ok = np.isfinite(speed) & (t >= t0 - 1e-9)
        fast = ok & (speed >= self.p.min_speed_mps)
        # the window ends at the first epoch with min_epochs epochs in the last window_s, all fast
        for k in np.nonzero(fast)[0]:
            tk = float(t[k])
            if tk - t0 > self.p.max_wait_s:
                break
            if tk < t0 + self.window_s - 1e-9:
                continue
            sel = ok & (t > tk - self.window_s - 1e-9) & (t <= tk + 1e-9)
            if sel.sum() >= self.p.min_epochs and fast[sel].all():
                return tk, t0  # no FINE: navigation starts at the window's end
        vmax = float(np.max(speed[ok])) if ok.any() else float("nan")
        raise InputError(
            f"{gps.source or 'inputs.gps'}: alignment in_motion: no {self.window_s:g} s window with "
            f"{self.p.min_epochs} GNSS epochs at >= {self.p.min_speed_mps:g} m/s within "
            f"{self.p.max_wait_s:g} s of t={t0:.3f} (fastest {vmax:.2f} m/s); for a start at rest "
            "use alignment name: two_stage or auto"
        )

    def coarse(
        self,
        imu: StreamData,
        gps: StreamData | None,
        mag: StreamData | None,
        declination_rad: float,
    ) -> AlignmentResult:
        if gps is not None:
            self.gps = gps
        g, tv, vel = self._series()
        t_end = float(imu.t[-1])
        win = (tv > t_end - self.window_s - 1e-9) & (tv <= t_end + 1e-9) & np.isfinite(vel).all(axis=1)
        m = int(win.sum())
        if m < 2:
            raise InputError(
                f"{g.source or 'inputs.gps'}: alignment in_motion: fewer than 2 GNSS velocities in the "
                f"window ending at t={t_end:.3f}"
            )
        tw, vw = tv[win], vel[win]
        # the velocity at t_end and the mean acceleration: a line through the window's velocities
        dt = tw - t_end
        A = np.column_stack([np.ones_like(dt), dt])
        coef = np.linalg.lstsq(A, vw, rcond=None)[0]
        v_ant, acc_n = coef[0], coef[1]
        ta, tb = float(tw[0]), float(tw[-1])
        # position: the last fix at or before t_end
        okp = np.nonzero(np.isfinite(g.columns["lat_rad"]) & (g.t <= t_end + 1e-9))[0]
        if okp.size == 0:
            raise InputError(
                f"{g.source or 'inputs.gps'}: alignment in_motion: no GNSS fix before t={t_end:.3f}"
            )
        k = int(okp[-1])
        lat, lon, h = (float(g.columns[c][k]) for c in ("lat_rad", "lon_rad", "h_m"))
        # mean specific force over [ta, tb] in the body frame at t_end: C_{b(end) b(t)} from the
        # gyros, accumulated backwards (sample i averages over (t_{i-1}, t_i])
        ti = imu.t
        gyro = imu.columns["gyro_radps"]
        f_b = imu.columns["acc_mps2"]
        dti = np.diff(ti, prepend=ti[0] - (float(np.median(np.diff(ti))) if len(ti) > 1 else 0.01))
        sel = (ti > ta) & (ti <= tb + 1e-9)
        if sel.sum() < 2:
            sel = ti > t_end - self.window_s
        i_first = int(np.nonzero(sel)[0][0])
        C = np.eye(3)
        f_sum = np.zeros(3)
        for i in range(len(ti) - 1, i_first - 1, -1):  # once per run, window_s of samples
            if sel[i]:
                f_sum += C @ f_b[i]
            C = C @ _rot(gyro[i] * dti[i]).T  # C_{b(i) b(i-1)} = R(w dt)^T
        f_mean_b = f_sum / int(sel.sum())
        w_b = gyro[-min(len(ti), 10) :].mean(axis=0)
        g_n = np.asarray(earth.gravity_n(lat, h), float).reshape(3)
        w_ie = np.asarray(earth.omega_ie_n(lat), float).reshape(3)
        w_en = np.asarray(earth.omega_en_n(lat, h, v_ant), float).reshape(3)
        f_mean_n = acc_n - g_n + np.cross(2.0 * w_ie + w_en, v_ant)
        # heading from the course, roll/pitch, then the heading that gives the IMU no sideslip
        roll = pitch = 0.0
        yaw = math.atan2(v_ant[1], v_ant[0])
        for _ in range(3):
            dcm_nb = dcm_from_euler(np.array([roll, pitch, yaw]))
            v_imu = v_ant - dcm_nb @ np.cross(w_b, self.lever_b)
            v_b = dcm_nb.T @ v_imu
            yaw = math.remainder(yaw + math.atan2(v_b[1], v_b[0]), 2 * math.pi)
            roll, pitch = _roll_pitch(f_mean_b, f_mean_n, yaw)
        rpy = np.array([roll, pitch, yaw])
        dcm_nb = dcm_from_euler(rpy)
        v_imu = v_ant - dcm_nb @ np.cross(w_b, self.lever_b)
        lever_n = dcm_nb @ self.lever_b
        r_m, r_p = (float(r) for r in earth.radii(lat))
        dtp = t_end - float(g.t[k])
        nav = np.array(
            [
                lat + (v_imu[0] * dtp - lever_n[0]) / (r_m + h),
                lon + (v_imu[1] * dtp - lever_n[1]) / ((r_p + h) * math.cos(lat)),
                h - v_imu[2] * dtp + lever_n[2],
                *v_imu,
                *quat_from_euler(rpy),
            ]
        )
        # 1-sigma budget: the velocity noise (fit residuals or the file's std), the acceleration
        # slope's, the accelerometer bias, the no-sideslip assumption
        resid = vw - A @ coef
        sig_v = float(np.sqrt(np.sum(resid[:, :2] ** 2) / (2.0 * (m - 2)))) if m > 2 else 0.1
        vs = g.columns.get("vel_std_mps")
        if vs is not None and tv is g.t and np.isfinite(vs[win]).any():
            sig_v = max(sig_v, float(np.nanmean(vs[win][:, :2])))
        sig_v = max(sig_v, 0.01)
        sxx = max(float(np.sum((dt - dt.mean()) ** 2)), 1e-6)
        sig_a = sig_v / math.sqrt(sxx)
        sig_v_end = sig_v * math.sqrt(1.0 / m + dt.mean() ** 2 / sxx)
        gmag = float(np.linalg.norm(g_n))
        acc_bias = (
            self.p.acc_bias_std_mg * 1e-3 * 9.80665
            if self.p.acc_bias_std_mg is not None
            else (_spec_mean(self.sensors, "acc_bias_mg") or 0.0) * 1e-3 * 9.80665
        )
        gyro_bias = (
            math.radians(self.p.gyro_bias_std_deg_per_h) / 3600.0
            if self.p.gyro_bias_std_deg_per_h is not None
            else None
        )
        tilt = math.hypot(math.hypot(sig_a, acc_bias) / gmag, math.radians(self.p.tilt_std_floor_deg))
        speed = math.hypot(v_imu[0], v_imu[1])
        yaw_std = math.hypot(sig_v_end / max(speed, 0.1), math.radians(self.p.sideslip_std_deg))
        pos_std = np.full(3, 2.0)
        ps = g.columns.get("pos_std_m")
        if ps is not None and np.isfinite(ps[k]).all():
            pos_std = np.maximum(np.asarray(ps[k], float), 0.01)
        info: dict[str, object] = {
            "method": "in_motion",
            "position": "gps",
            "heading": "gnss_course",
            "speed_mps": speed,
            "window_s": tb - ta,
            "gnss_epochs": m,
            "roll_deg": math.degrees(roll),
            "pitch_deg": math.degrees(pitch),
            "yaw_deg": math.degrees(yaw),
            "tilt_std_deg": math.degrees(tilt),
            "yaw_std_deg": math.degrees(yaw_std),
        }
        return AlignmentResult(
            nav,
            t_end,
            np.zeros(3),
            np.zeros(3),
            np.array([tilt, tilt, yaw_std]),
            info,
            vel_std_mps=np.full(3, sig_v_end),
            pos_std_m=np.hypot(pos_std, sig_v_end * abs(dtp)),
            gyro_bias_std_radps=None if gyro_bias is None else np.full(3, gyro_bias),
            acc_bias_std_mps2=None if self.p.acc_bias_std_mg is None else np.full(3, acc_bias),
        )


# ---- auto: static or moving start ----------------------------------------------------------


class AutoParams(Params):
    start_s: float | None = Field(
        None,
        description="alignment start [s, input time scale], for both methods; default first IMU sample",
    )
    decide_s: float = Field(3.0, gt=0, description="the first seconds of data looked at [s]")
    moving_speed_mps: float = Field(
        1.0, gt=0, description="GNSS horizontal speed above which the start is a moving one [m/s]"
    )
    still_gyro_radps: float = Field(
        0.05, gt=0, description="without GNSS velocity: gyro std above which the vehicle moves [rad/s]"
    )
    still_acc_mps2: float = Field(
        0.3, gt=0, description="without GNSS velocity: std of |f| above which the vehicle moves [m/s^2]"
    )
    two_stage: TwoStageParams = Field(
        default_factory=TwoStageParams, description="params of two_stage, for a start at rest"
    )
    in_motion: InMotionParams = Field(
        default_factory=InMotionParams, description="params of in_motion, for a moving start"
    )


class Auto(Alignment):
    """``two_stage`` for a start at rest, ``in_motion`` for a moving one, chosen from the
    first ``decide_s`` of data: the GNSS speed decides (at most ``moving_speed_mps``: at rest);
    without a GNSS velocity there, the IMU's gyro and specific-force spread do."""

    def __init__(self, params: AutoParams, ctx: BuildContext):
        self.p = params
        st, mv = params.two_stage, params.in_motion
        if params.start_s is not None:
            st = st.model_copy(update={"start_s": st.start_s if st.start_s is not None else params.start_s})
            mv = mv.model_copy(update={"start_s": mv.start_s if mv.start_s is not None else params.start_s})
        self.static = TwoStage(st, ctx)
        self.moving = InMotion(mv, ctx)
        self.chosen: Alignment | None = None
        self.gps: StreamData | None = None
        self.why: dict[str, object] = {}

    def streams_needed(self) -> tuple[str, ...]:
        return self.static.streams_needed()  # the static method's needs cover the moving one's

    def bind(self, gps: StreamData | None, mag: StreamData | None) -> None:
        self.gps = gps
        self.static.bind(gps, mag)
        self.moving.bind(gps, mag)

    def plan(self, imu_head: StreamData) -> tuple[float, float]:
        t0 = float(imu_head.t[0]) if self.p.start_s is None else float(self.p.start_s)
        t1 = t0 + self.p.decide_s
        start = _speed_at_start(self.gps, t0, t1)
        if start is not None:
            moving = start[1] > self.p.moving_speed_mps
            self.why = {"decided_by": "gnss_speed", "start_speed_mps": start[1]}
        else:
            sel = (imu_head.t >= t0) & (imu_head.t <= t1)
            g = imu_head.columns["gyro_radps"][sel]
            a = np.linalg.norm(imu_head.columns["acc_mps2"][sel], axis=1)
            gs = float(g.std(axis=0).max()) if len(g) > 1 else 0.0
            as_ = float(a.std()) if len(a) > 1 else 0.0
            moving = gs > self.p.still_gyro_radps or as_ > self.p.still_acc_mps2
            self.why = {"decided_by": "imu_spread", "gyro_std_radps": gs, "acc_std_mps2": as_}
        self.chosen = self.moving if moving else self.static
        return self.chosen.plan(imu_head)

    def coarse(
        self,
        imu: StreamData,
        gps: StreamData | None,
        mag: StreamData | None,
        declination_rad: float,
    ) -> AlignmentResult:
        if self.chosen is None:
            self.plan(imu)
        assert self.chosen is not None
        res = self.chosen.coarse(imu, gps, mag, declination_rad)
        res.info.update({"chosen_by": "auto", **self.why})
        return res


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
        ComponentSpec(
            "alignment",
            "in_motion",
            InMotionParams,
            InMotion,
            "a vehicle already moving: velocity, heading from GNSS; tilt from GNSS-corrected specific force",
        ),
        ComponentSpec(
            "alignment",
            "auto",
            AutoParams,
            Auto,
            "two_stage for a start at rest, in_motion for a moving one, chosen from the first seconds",
        ),
    ]
