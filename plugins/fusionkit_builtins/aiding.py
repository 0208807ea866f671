"""Builtin aiding sources: GPS, odometer, ZUPT, non-holonomic constraints, magnetometer heading.

Each turns a measurement and the INS state into ``(z, H, R)`` with
``z = INS-predicted - measured`` (delta = computed - true). Error-state indices
are looked up by name in the error model (``dVn, dVe, dVd, phiN, phiE, phiD,
dlat, dlon, dh``), so any error model that uses these names works.

Linearisations (derived in docs/aiding.md)
- attitude: ``C_nb_computed = (I - [phi x]) C_nb``, so a body vector ``l`` seen in
  the nav frame is off by ``[(C_nb l) x] phi``;
- body velocity ``v_b = C_bn v_n``: ``delta v_b = C_bn dV - C_bn [v_n x] phi``;
- yaw: ``d yaw = (C20 C00 phiN + C20 C10 phiE) / (C00^2 + C10^2) - phiD``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from fusionkit.nav.earth import A_WGS84, E2_WGS84
from fusionkit.plugin import (
    AidingSource,
    BuildContext,
    ComponentSpec,
    ErrorModel,
    Measurement,
    Params,
    StreamData,
    hookimpl,
    njit,
)

NAV_NAMES = ("dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "dlat", "dlon", "dh")


def _nav_index(model: ErrorModel) -> np.ndarray:
    cached = getattr(model, "_fk_nav_index", None)
    if cached is None:
        cached = np.array([model.index(n) for n in NAV_NAMES], dtype=np.int64)
        try:
            model._fk_nav_index = cached  # type: ignore[attr-defined]
        except AttributeError:  # pragma: no cover - slotted models
            pass
    return cached


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@njit
def gps_measurement(
    nav: np.ndarray,
    dcm_nb: np.ndarray,
    fix: np.ndarray,
    lever_b: np.ndarray,
    omega_b: np.ndarray,
    dt_x: float,
    use_pos: bool,
    use_vel: bool,
    iv: np.ndarray,
    n: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z, H, R)`` of a loosely coupled GPS fix, z = INS antenna - fix (NED metres, m/s).

    ``fix`` (12,) = [lat, lon, h, vn, ve, vd, var_pn, var_pe, var_pd, var_vn, var_ve, var_vd];
    ``iv`` (9,) the indices of dVn, dVe, dVd, phiN, phiE, phiD, dlat, dlon, dh. The
    velocity rows are dropped when ``use_vel`` is false or the fix's velocity is NaN.
    """
    a = A_WGS84
    e2 = E2_WGS84
    lat = nav[0]
    h = nav[2]
    s = math.sin(lat)
    w = math.sqrt(1.0 - e2 * s * s)
    r_p = a / w + h
    r_m = a * (1.0 - e2) / (w * w * w) + h
    cl = math.cos(lat)
    ln = np.zeros(3)
    for r in range(3):
        ln[r] = dcm_nb[r, 0] * lever_b[0] + dcm_nb[r, 1] * lever_b[1] + dcm_nb[r, 2] * lever_b[2]
    has_vel = use_vel and not (math.isnan(fix[3]) or math.isnan(fix[4]) or math.isnan(fix[5]))
    m = (3 if use_pos else 0) + (3 if has_vel else 0)
    z = np.zeros(m)
    H = np.zeros((m, n))
    R = np.zeros((m, m))
    r0 = 0
    if use_pos:
        z[0] = (lat - fix[0]) * r_m + ln[0] + nav[3] * dt_x
        z[1] = (nav[1] - fix[1]) * r_p * cl + ln[1] + nav[4] * dt_x
        z[2] = -(h - fix[2]) + ln[2] + nav[5] * dt_x
        H[0, iv[6]] = r_m
        H[1, iv[7]] = r_p * cl
        H[2, iv[8]] = -1.0
        # (I - [phi x]) C_nb l = l_n + [l_n x] phi
        H[0, iv[4]] += -ln[2]
        H[0, iv[5]] += ln[1]
        H[1, iv[3]] += ln[2]
        H[1, iv[5]] += -ln[0]
        H[2, iv[3]] += -ln[1]
        H[2, iv[4]] += ln[0]
        for r in range(3):
            R[r, r] = fix[6 + r]
        r0 = 3
    if has_vel:
        # antenna velocity: v_n + C_nb (omega_b x l_b)
        cx = omega_b[1] * lever_b[2] - omega_b[2] * lever_b[1]
        cy = omega_b[2] * lever_b[0] - omega_b[0] * lever_b[2]
        cz = omega_b[0] * lever_b[1] - omega_b[1] * lever_b[0]
        for r in range(3):
            lv = dcm_nb[r, 0] * cx + dcm_nb[r, 1] * cy + dcm_nb[r, 2] * cz
            z[r0 + r] = nav[3 + r] + lv - fix[3 + r]
            H[r0 + r, iv[r]] = 1.0
            R[r0 + r, r0 + r] = fix[9 + r]
    return z, H, R


def _bins(t: np.ndarray, rate_hz: float) -> tuple[int, int, float]:
    """Thinning a stream sampled at ``t`` to ``rate_hz``: samples per bin ``k``, the number of
    samples in whole bins, and the median sample interval [s]."""
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(1.0 / (rate_hz * dt))))
    return k, (len(t) // k) * k, dt


def _bin_mean(x: np.ndarray, k: int, n: int) -> np.ndarray:
    """Mean of each bin of ``k`` consecutive rows of ``x[:n]`` (leading axis)."""
    return x[:n].reshape(-1, k, *x.shape[1:]).mean(axis=1)


def _count(counts: dict[str, int], key: str) -> None:
    counts[key] = counts.get(key, 0) + 1


# --- GPS ---------------------------------------------------------------------------------------
class GpsParams(Params):
    use_position: bool = Field(True, description="use the position fix")
    use_velocity: bool = Field(True, description="use the velocity fix")
    pos_std_m: float | None = Field(None, gt=0, description="1-sigma per axis; default sensors.gps.pos_std_m")
    vel_std_mps: float | None = Field(
        None, gt=0, description="1-sigma per axis; default sensors.gps.vel_std_mps"
    )
    use_file_std: bool = Field(
        True, description="per-epoch std columns of the file (RTKLIB) win over the spec"
    )
    std_scale: float = Field(
        1.0, gt=0, description="multiply the file's std by this (RTKLIB stds are optimistic)"
    )
    min_std_m: float = Field(0.0, ge=0, description="floor on the position std [m]")
    max_quality: int | None = Field(
        None, ge=1, description="RTKLIB Q above this counts as absent (1=fix, 2=float)"
    )
    latency_s: float = Field(0.0, description="receiver latency: time of validity = t - latency [s]")
    vel_latency_s: float = Field(
        0.0, description="velocity valid this much before the position (a filtered velocity) [s]"
    )


class Gps(AidingSource):
    """GPS position and velocity fix (loosely coupled), with lever arm and quality gating."""

    stream: ClassVar[str] = "gps"

    def __init__(self, params: GpsParams, ctx: BuildContext):
        self.p = params
        spec = getattr(ctx.sensors, "gps", None)
        si = spec.si() if spec is not None else None
        # per NED axis (3,); a spec of zero (an ideal receiver) still needs a finite R
        self.pos_std = (
            np.full(3, params.pos_std_m)
            if params.pos_std_m
            else (np.maximum(si.pos_std_m, 0.01) if si is not None else np.full(3, 3.0))
        )
        self.vel_std = (
            np.full(3, params.vel_std_mps)
            if params.vel_std_mps
            else (np.maximum(si.vel_std_mps, 0.005) if si is not None else np.full(3, 0.1))
        )
        self.lever_b = np.asarray(ctx.options.get("lever_arm_m", (0.0, 0.0, 0.0)), float)
        self.min_sats = int(ctx.options.get("min_sats", 4))
        self.max_pdop = float(ctx.options.get("max_pdop", 1e9))
        self.counts: dict[str, int] = {}
        self.t = np.zeros(0)

    def bind(self, data: StreamData | None) -> None:
        if data is None:
            return
        c = data.columns
        n = len(data)
        self.t = data.t - self.p.latency_s
        self.lat = c["lat_rad"]
        self.lon = c["lon_rad"]
        self.h = c["h_m"]
        self.vel = c.get("vel_n_mps", np.full((n, 3), np.nan))
        if self.p.vel_latency_s and n > 1:
            # the velocity at the fix's time is the one reported vel_latency_s later
            tv = data.t + self.p.vel_latency_s
            self.vel = np.column_stack(
                [np.interp(tv, data.t, self.vel[:, i], right=np.nan) for i in range(3)]
            )
        sats = c.get("sats", np.full(n, 99.0))
        pdop = c.get("pdop", np.full(n, 1.0))
        ok = np.isfinite(self.lat) & np.isfinite(self.lon) & np.isfinite(self.h)
        self.low_quality = ~(
            (np.nan_to_num(sats, nan=99.0) >= self.min_sats) & (np.nan_to_num(pdop, nan=1.0) <= self.max_pdop)
        )
        if self.p.max_quality is not None and "quality" in c:
            q = c["quality"]
            self.low_quality |= q > self.p.max_quality  # 0 = unknown quality (native files): kept
        self.low_quality &= ok
        self.missing = ~ok
        pos_std = np.broadcast_to(self.pos_std, (n, 3)).copy()
        vel_std = np.broadcast_to(self.vel_std, (n, 3)).copy()
        if self.p.use_file_std:
            fs = c.get("pos_std_m")
            if fs is not None:
                pos_std = np.where(np.isfinite(fs) & (fs > 0), fs * self.p.std_scale, pos_std)
            fv = c.get("vel_std_mps")
            if fv is not None:
                vel_std = np.where(np.isfinite(fv) & (fv > 0), fv * self.p.std_scale, vel_std)
        self.pos_var = np.maximum(pos_std, self.p.min_std_m) ** 2
        self.vel_var = vel_std**2
        # one row per fix for the compiled measurement builder
        self.fix = np.ascontiguousarray(
            np.column_stack([self.lat, self.lon, self.h, self.vel, self.pos_var, self.vel_var])
        )
        self._omega0 = np.zeros(3)

    def epochs(self) -> np.ndarray | None:
        return self.t

    def usable(self, k: int) -> bool:
        """A fix the filter may use (present, enough satellites, finite)."""
        return not (self.missing[k] or self.low_quality[k])

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: dict[str, Any]) -> Measurement | None:
        if self.missing[k]:
            _count(self.counts, "missing")
            return None
        if self.low_quality[k]:
            _count(self.counts, "low_quality")
            return None
        iv = _nav_index(model)
        omega = ctx.get("omega_ib_b")
        z, H, R = gps_measurement(
            nav,
            ctx["dcm_nb"],
            self.fix[k],
            self.lever_b,
            self._omega0 if omega is None else omega,
            float(ctx.get("dt_extrap", 0.0)),
            self.p.use_position,
            self.p.use_velocity,
            iv,
            model.n_states,
        )
        if z.shape[0] == 0:
            return None
        return Measurement(z, H, R, "gps", float(self.t[k]))


# --- odometer ----------------------------------------------------------------------------------
class OdometerParams(Params):
    role: Literal["damping", "update"] = Field(
        "damping",
        description="damping: drives the control signals in PREDICTION (the paper); update: EKF measurement",
    )
    speed_std_mps: float | None = Field(
        None, gt=0, description="1-sigma; default sensors.odometer.speed_std_mps"
    )
    nhc: bool = Field(True, description="with role=update, add the non-holonomic constraint (v_y = v_z = 0)")
    nhc_std_mps: float = Field(0.1, gt=0)
    rate_hz: float = Field(1.0, gt=0, description="use the odometer at most this often [Hz]")
    min_speed_mps: float = Field(0.0, ge=0)


class Odometer(AidingSource):
    """Odometer speed along body x: damping signal in PREDICTION, or a body-velocity measurement."""

    stream: ClassVar[str] = "odometer"

    def __init__(self, params: OdometerParams, ctx: BuildContext):
        self.p = params
        self.role = params.role
        spec = getattr(ctx.sensors, "odometer", None)
        self.std = params.speed_std_mps or max(float(getattr(spec, "speed_std_mps", 0.05)), 0.01)
        # the scale-factor uncertainty (1-sigma fraction) enters R in proportion to the speed
        self.scale_std = float(spec.si().scale_error) if spec is not None else 0.0
        self.counts: dict[str, int] = {}
        self.t = np.zeros(0)
        self.speed = np.zeros(0)

    def bind(self, data: StreamData | None) -> None:
        if data is None:
            return
        t, s = data.t, data.columns["speed_mps"]
        if len(t) > 1:
            # thin to rate_hz by averaging the samples of each bin (white noise falls by sqrt(k));
            # each sample averages the interval ending at its t, so a bin's mean belongs to the
            # middle of the bin, not to its end
            k, n, dt = _bins(t, self.p.rate_hz)
            if k > 1:
                t = _bin_mean(t, k, n) - 0.5 * dt
                s = _bin_mean(s, k, n)
                self.std = self.std / math.sqrt(k)
            else:
                t = t - 0.5 * dt
        self.t, self.speed = t, s

    def epochs(self) -> np.ndarray | None:
        return self.t

    def speed_at(self, t: float) -> float:
        """Odometer speed interpolated to ``t`` [s] (NaN outside the data or across a gap > 2 s)."""
        ts = self.t
        k = int(np.searchsorted(ts, t, side="right"))
        if k == 0 or k >= len(ts) or ts[k] - ts[k - 1] > 2.0:
            return math.nan
        a = (t - ts[k - 1]) / (ts[k] - ts[k - 1])
        return float((1.0 - a) * self.speed[k - 1] + a * self.speed[k])

    def velocity_error_n(self, t: float, nav: np.ndarray, dcm_nb: np.ndarray) -> np.ndarray | None:
        """``V_INS - C_nb [s(t), 0, 0]`` (NED, m/s) at the INS time ``t``: the damping signal of the paper.

        The speed is interpolated to ``t``; a stale sample would read as a velocity error of
        acceleration x age while the vehicle speeds up or brakes.
        """
        s = self.speed_at(t)
        if not math.isfinite(s):
            return None
        return nav[3:6] - dcm_nb[:, 0] * s

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: dict[str, Any]) -> Measurement | None:
        s = self.speed[k]
        if not math.isfinite(s):
            _count(self.counts, "missing")
            return None
        iv = _nav_index(model)
        dcm_nb = ctx["dcm_nb"]
        dcm_bn = dcm_nb.T
        vel_n = nav[3:6]
        vel_b = dcm_bn @ vel_n
        n = model.n_states
        m = 3 if self.p.nhc else 1
        H = np.zeros((m, n))
        hv = dcm_bn[:m]
        hphi = -(dcm_bn @ _skew(vel_n))[:m]
        H[:, iv[0] : iv[0] + 3] = hv
        H[:, iv[3] : iv[3] + 3] = hphi
        z = vel_b[:m].copy()
        z[0] -= s
        var = [self.std**2 + (self.scale_std * s) ** 2] + [self.p.nhc_std_mps**2] * (m - 1)
        return Measurement(z, H, np.diag(var), "odometer", float(self.t[k]))


# --- zero-velocity update and non-holonomic constraint -------------------------------------------
class ZuptParams(Params):
    vel_std_mps: float = Field(0.02, gt=0, description="1-sigma of the zero-velocity pseudo-measurement")
    in_navigation: bool = Field(True, description="also apply when a standstill is detected while navigating")
    gyro_threshold_radps: float = Field(
        0.01, gt=0, description="standstill: largest |gyro| (any axis, raw) over the epoch below this"
    )
    acc_threshold_mps2: float = Field(0.05, gt=0, description="standstill: |acc| std below this")
    max_speed_mps: float = Field(0.3, gt=0, description="standstill needs INS speed below this")


class Zupt(AidingSource):
    """Zero-velocity update at standstill (fine alignment, stops in traffic)."""

    stream: ClassVar[str] = ""

    def __init__(self, params: ZuptParams, ctx: BuildContext):
        self.p = params
        self.counts: dict[str, int] = {}

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: dict[str, Any]) -> Measurement | None:
        mode = ctx.get("mode")
        if mode != "FINE":
            if not self.p.in_navigation or not ctx.get("stationary", False):
                return None
            if math.hypot(nav[3], nav[4]) > self.p.max_speed_mps:
                return None
        iv = _nav_index(model)
        H = np.zeros((3, model.n_states))
        H[0, iv[0]] = H[1, iv[1]] = H[2, iv[2]] = 1.0
        _count(self.counts, "applied")
        return Measurement(nav[3:6].copy(), H, np.eye(3) * self.p.vel_std_mps**2, "zupt", float(ctx["t"]))


class NhcParams(Params):
    std_mps: float = Field(0.1, gt=0, description="1-sigma of the lateral and vertical body velocity")
    min_speed_mps: float = Field(1.0, ge=0, description="apply only above this speed")


class Nhc(AidingSource):
    """Non-holonomic constraint of a car: body-frame lateral and vertical velocity are zero."""

    stream: ClassVar[str] = ""

    def __init__(self, params: NhcParams, ctx: BuildContext):
        self.p = params
        self.counts: dict[str, int] = {}

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: dict[str, Any]) -> Measurement | None:
        if ctx.get("mode") not in ("NAV", "PRED"):
            return None
        vel_n = nav[3:6]
        if math.hypot(vel_n[0], vel_n[1]) < self.p.min_speed_mps:
            return None
        iv = _nav_index(model)
        dcm_bn = ctx["dcm_nb"].T
        H = np.zeros((2, model.n_states))
        H[:, iv[0] : iv[0] + 3] = dcm_bn[1:]
        H[:, iv[3] : iv[3] + 3] = -(dcm_bn @ _skew(vel_n))[1:]
        z = (dcm_bn @ vel_n)[1:]
        _count(self.counts, "applied")
        return Measurement(z, H, np.eye(2) * self.p.std_mps**2, "nhc", float(ctx["t"]))


# --- magnetometer heading ------------------------------------------------------------------------
def mag_heading(mag_b: np.ndarray, roll: float, pitch: float, declination_rad: float) -> float:
    """Tilt-compensated magnetic heading + declination = true yaw [rad].

    ``m_level = R_y(pitch) R_x(roll) m_b``; ``yaw = atan2(-m_level_y, m_level_x) + D``.
    """
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    mx, my, mz = mag_b
    xh = cp * mx + sp * sr * my + sp * cr * mz
    yh = cr * my - sr * mz
    yaw = math.atan2(-yh, xh) + declination_rad
    return (yaw + math.pi) % (2 * math.pi) - math.pi


class MagParams(Params):
    heading_std_deg: float = Field(3.0, gt=0, description="1-sigma of the magnetic heading")
    in_navigation: bool = Field(False, description="also aid while navigating (disturbed near cars, steel)")
    rate_hz: float = Field(1.0, gt=0)


class Magnetometer(AidingSource):
    """Heading from the tilt-compensated magnetometer (coarse alignment; optional aiding)."""

    stream: ClassVar[str] = "magnetometer"

    def __init__(self, params: MagParams, ctx: BuildContext):
        self.p = params
        self.decl = math.radians(float(ctx.options.get("declination_deg", 0.0)))
        self.active_modes = None if params.in_navigation else frozenset({"FINE"})
        self.counts: dict[str, int] = {}
        self.t = np.zeros(0)

    def bind(self, data: StreamData | None) -> None:
        if data is None:
            return
        t, m = data.t, data.columns["mag_uT"]
        if len(t) > 1:
            k, n, _ = _bins(t, self.p.rate_hz)
            if k > 1:
                t = t[k - 1 : n : k]
                m = _bin_mean(m, k, n)
        self.t, self.mag = t, m

    def epochs(self) -> np.ndarray | None:
        return self.t

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: dict[str, Any]) -> Measurement | None:
        mode = ctx.get("mode")
        if mode != "FINE" and not self.p.in_navigation:
            return None
        if not np.isfinite(self.mag[k]).all():
            return None
        c = ctx["dcm_nb"]
        roll = math.atan2(c[2, 1], c[2, 2])
        pitch = -math.asin(max(-1.0, min(1.0, c[2, 0])))
        yaw_ins = math.atan2(c[1, 0], c[0, 0])
        yaw_mag = mag_heading(self.mag[k], roll, pitch, self.decl)
        dz = (yaw_ins - yaw_mag + math.pi) % (2 * math.pi) - math.pi
        iv = _nav_index(model)
        d = c[0, 0] ** 2 + c[1, 0] ** 2
        H = np.zeros((1, model.n_states))
        H[0, iv[3]] = c[2, 0] * c[0, 0] / d
        H[0, iv[4]] = c[2, 0] * c[1, 0] / d
        H[0, iv[5]] = -1.0
        _count(self.counts, "applied")
        return Measurement(
            np.array([dz]),
            H,
            np.array([[math.radians(self.p.heading_std_deg) ** 2]]),
            "magnetometer",
            float(self.t[k]),
        )


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "aiding", "gps", GpsParams, Gps, "GPS position and velocity fix, lever arm, sats/PDOP/Q gating"
        ),
        ComponentSpec(
            "aiding",
            "odometer",
            OdometerParams,
            Odometer,
            "odometer speed: PREDICTION damping signal (paper) or body-velocity update",
        ),
        ComponentSpec("aiding", "zupt", ZuptParams, Zupt, "zero-velocity update at standstill"),
        ComponentSpec("aiding", "nhc", NhcParams, Nhc, "non-holonomic constraint of a car (v_y = v_z = 0)"),
        ComponentSpec("aiding", "magnetometer", MagParams, Magnetometer, "tilt-compensated magnetic heading"),
    ]
