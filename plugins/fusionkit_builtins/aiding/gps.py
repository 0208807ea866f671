"""The builtin ``gps`` aiding source: a loosely coupled GNSS position and velocity fix.

``z = INS antenna - fix`` (NED metres, m/s), with the lever arm, extrapolation to the fix
time, and sats/PDOP/RTKLIB-Q gating. Linearisation (docs/aiding.md): the attitude error
moves the lever arm in the nav frame, ``(I - [phi x]) C_nb l = l_n + [l_n x] phi``.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from fusionkit.constants import A_WGS84, E2_WGS84
from fusionkit.plugin import (
    AidingSource,
    BuildContext,
    EpochContext,
    ErrorModel,
    Fix,
    Measurement,
    Params,
    StreamData,
    njit,
)
from fusionkit_builtins.aiding.common import NavIndex, count

__all__ = ["GpsParams", "Gps", "gps_measurement"]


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
    unknown_quality: Literal["reject", "accept"] = Field(
        "reject",
        description="a fix whose sats or PDOP is NaN while the stream gives them elsewhere: "
        "reject (counted as unknown_quality) or accept; a column the format never carries "
        "(all NaN) is not gated",
    )


class Gps(AidingSource):
    """GPS position and velocity fix (loosely coupled), with lever arm and quality gating."""

    stream: ClassVar[str] = "gps"
    gnss: ClassVar[bool] = True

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
        self.lever_b = np.asarray(ctx.lever_arm_m, float)
        self.min_sats = int(ctx.min_sats)
        self.max_pdop = float(ctx.max_pdop)
        self.counts: dict[str, int] = {}
        self._nav_index = NavIndex()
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
        ok = np.isfinite(self.lat) & np.isfinite(self.lon) & np.isfinite(self.h)
        self.low_quality = np.zeros(n, bool)
        self.unknown_quality = np.zeros(n, bool)
        for name, good in (("sats", lambda v: v >= self.min_sats), ("pdop", lambda v: v <= self.max_pdop)):
            v = c.get(name)
            if v is None:
                continue
            known = np.isfinite(v)
            if not known.any():
                continue  # the format does not carry it (RTKLIB's PDOP): not gated
            with np.errstate(invalid="ignore"):
                self.low_quality |= known & ~good(v)
            if self.p.unknown_quality == "reject":
                self.unknown_quality |= ~known
        self.unknown_quality &= ok & ~self.low_quality
        if self.p.max_quality is not None and "quality" in c:
            q = c["quality"]
            self.low_quality |= q > self.p.max_quality  # 0 = unknown quality (native files): kept
        self.low_quality &= ok
        self.low_quality |= self.unknown_quality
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
        self.rows = np.ascontiguousarray(
            np.column_stack([self.lat, self.lon, self.h, self.vel, self.pos_var, self.vel_var])
        )

    def epochs(self) -> np.ndarray | None:
        return self.t

    def usable(self, k: int) -> bool:
        """A fix the filter may use (present, enough satellites, finite)."""
        return not (self.missing[k] or self.low_quality[k])

    def fix(self, k: int) -> Fix | None:
        if self.missing[k]:
            return None
        return Fix(
            float(self.t[k]),
            float(self.lat[k]),
            float(self.lon[k]),
            float(self.h[k]),
            self.vel[k],
            self.pos_var[k],
            self.lever_b,
        )

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        if self.missing[k]:
            count(self.counts, "missing")
            return None
        if self.low_quality[k]:
            count(self.counts, "unknown_quality" if self.unknown_quality[k] else "low_quality")
            return None
        iv = self._nav_index(model)
        z, H, R = gps_measurement(
            nav,
            ctx.dcm_nb,
            self.rows[k],
            self.lever_b,
            ctx.omega_ib_b,
            float(ctx.dt_extrap),
            self.p.use_position,
            self.p.use_velocity,
            iv,
            model.n_states,
        )
        if z.shape[0] == 0:
            return None
        return Measurement(z, H, R, "gps", float(self.t[k]))
