"""Scenarios and the exact reference trajectory of a simulated land-vehicle drive.

A scenario is a list of segments (duration, longitudinal acceleration, yaw rate,
pitch rate) flown from a start point on WGS-84. Between segments each control
value moves along a raised-cosine ramp of ``ramp_s`` seconds (zero slope at both
ends), so speed, heading and pitch are smooth. The vehicle has no sideslip and no
angle of attack: its velocity lies along body x,
``vel_n = s [cos(pitch) cos(yaw), cos(pitch) sin(yaw), -sin(pitch)]``. Roll follows
the lateral acceleration, ``roll = roll0 + roll_from_lateral * atan(v_h yaw_rate / g0)``
(1 = a coordinated turn, small negative values = a car's body roll, 0 = none).

Everything but position is analytic in time. The IMU increments are integrals
over each sample interval,

* ``dtheta_b = int omega_ib_b dt``, ``omega_ib_b = omega_nb_b + C_bn (omega_ie_n + omega_en_n)``,
* ``dvel_b = int f_b dt``, ``f_b = C_bn (dv_n/dt + (2 omega_ie_n + omega_en_n) x v_n - g_n)``,

evaluated by 3-point Gauss-Legendre quadrature on every interval, split at every
ramp end (where the integrands are not smooth), so they are exact to rounding.
Position comes from the same quadrature of ``dlat = vn / (R_M + h)``, ``dlon = ve /
((R_P + h) cos lat)``, ``dh = -vd`` (fixed-point iteration for the curvature). The
trajectory does not depend on any seed: generate it once and corrupt it per seed.

Time starts at 0; IMU sample ``k`` is stamped ``t_k = k / rate_hz`` (k >= 1) and
covers ``(t_{k-1}, t_k]``. Truth rows are at ``t_0 = 0, t_1, ..., t_N``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from fusionkit.errors import InputError
from fusionkit.nav import earth
from fusionkit.nav.attitude import dcm_from_euler, wrap_angle
from fusionkit.nav.sensors import G0, SensorsSpec, Vec3, vec3

__all__ = [
    "Start",
    "Segment",
    "GpsEvents",
    "OdometerEvents",
    "ScenarioEvents",
    "Scenario",
    "TrajBlock",
    "Trajectory",
    "load_scenario",
    "check_scenario",
    "validate_scenario",
    "trajectory_for",
]

_DEG = math.pi / 180.0
_FROZEN = ConfigDict(extra="forbid", frozen=True)

# 3-point Gauss-Legendre rule on [0, 1].
_GL_C = np.array([0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0])
_GL_W = np.array([5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0])


# ---- scenario model -------------------------------------------------------------------------
class Start(BaseModel):
    """Where and how the drive starts."""

    model_config = _FROZEN

    lat_deg: float = Field(ge=-85.0, le=85.0, description="geodetic latitude [deg]")
    lon_deg: float = Field(ge=-180.0, le=360.0, description="longitude [deg]")
    h_m: float = Field(default=0.0, ge=-1000.0, le=10000.0, description="ellipsoidal height [m]")
    heading_deg: float = Field(default=0.0, description="initial yaw, clockwise from north [deg]")
    speed_mps: float = Field(default=0.0, ge=0.0, description="initial speed [m/s]")
    pitch_deg: float = Field(
        default=0.0, ge=-45.0, le=45.0, description="initial pitch (road slope) [deg]"
    )
    roll_deg: float = Field(
        default=0.0, ge=-45.0, le=45.0, description="constant roll offset [deg]"
    )


class Segment(BaseModel):
    """One piece of the drive: control values reached after the ramp and held."""

    model_config = _FROZEN

    duration_s: float = Field(gt=0.0, description="length [s]")
    accel_mps2: float = Field(
        default=0.0, ge=-10.0, le=10.0, description="longitudinal acceleration [m/s^2]"
    )
    yaw_rate_dps: float = Field(
        default=0.0, ge=-90.0, le=90.0, description="yaw (heading) rate [deg/s]"
    )
    pitch_rate_dps: float = Field(default=0.0, ge=-10.0, le=10.0, description="pitch rate [deg/s]")
    ramp_s: float | None = Field(
        default=None,
        gt=0.0,
        description="transition length (default: the scenario's ramp_s; at most duration_s)",
    )
    label: str = Field(default="", description="free text (logs, plots)")


def _check_window(v: tuple[float, float]) -> tuple[float, float]:
    if not v[1] >= v[0]:
        raise ValueError(f"window [{v[0]}, {v[1]}] ends before it starts")
    return v


class _Window(BaseModel):
    model_config = _FROZEN

    t0_s: float = Field(ge=0.0, description="start [s]")
    t1_s: float = Field(ge=0.0, description="end [s] (inclusive)")

    @model_validator(mode="after")
    def _order(self) -> Any:
        if not self.t1_s >= self.t0_s:
            raise ValueError(f"t1_s = {self.t1_s} is before t0_s = {self.t0_s}")
        return self


class SatsWindow(_Window):
    """A reduced-satellite window (the paper: 2 satellites over 320-340 s)."""

    sats: int = Field(ge=0, le=64, description="satellites in view")


class JumpWindow(_Window):
    """A position jump: ``offset_m`` (NED) added to every fix in the window."""

    offset_m: Vec3 = Field(description="NED offset [m]")


class MultipathWindow(_Window):
    """A multipath burst: noise times ``scale`` in the window."""

    scale: float = Field(default=5.0, ge=1.0, description="noise factor")


class Outlier(BaseModel):
    """One outlier: the fix nearest ``t_s`` is offset by ``offset_m`` (NED)."""

    model_config = _FROZEN

    t_s: float = Field(ge=0.0)
    offset_m: Vec3 = Field(description="NED offset [m]")


class SlipWindow(_Window):
    """A wheel-slip event: the odometer reports ``true * (1 + slip)``."""

    slip: float = Field(gt=-1.0, le=10.0, description="relative speed error (+ spin, - skid)")


class GpsEvents(BaseModel):
    """Scripted GPS receiver events (the run config's ``outages`` are separate: they
    withhold fixes in the navigator; these change what the receiver writes)."""

    model_config = _FROZEN

    outages: list[tuple[float, float]] = Field(
        default_factory=list, description="receiver outages [t0, t1]: no rows"
    )
    reduced_sats: list[SatsWindow] = Field(default_factory=list)
    jumps: list[JumpWindow] = Field(default_factory=list)
    outliers: list[Outlier] = Field(default_factory=list)
    multipath: list[MultipathWindow] = Field(default_factory=list)

    @field_validator("outages")
    @classmethod
    def _outages(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for w in v:
            _check_window(w)
        return v


class OdometerEvents(BaseModel):
    """Scripted odometer events."""

    model_config = _FROZEN

    slips: list[SlipWindow] = Field(default_factory=list)


class ScenarioEvents(BaseModel):
    """Scripted sensor events."""

    model_config = _FROZEN

    gps: GpsEvents = Field(default_factory=GpsEvents)
    odometer: OdometerEvents = Field(default_factory=OdometerEvents)


class Scenario(BaseModel):
    """A simulated drive: start, segments (optionally repeated), events, sensors, seed."""

    model_config = _FROZEN

    name: str = Field(default="", description="short name")
    description: str = Field(default="", description="free text")
    seed: int | None = Field(default=None, ge=0, description="default sensor-noise seed")
    start: Start
    ramp_s: float = Field(default=2.0, gt=0.0, description="default transition length [s]")
    roll_from_lateral: float = Field(
        default=0.0,
        ge=-1.0,
        le=1.0,
        description="roll = gain * atan(lateral acceleration / g0); 1 = coordinated turn",
    )
    prologue: list[Segment] = Field(
        default_factory=list,
        description="segments flown once before the repeated ones (e.g. a stationary alignment)",
    )
    repeat: int = Field(
        default=1, ge=1, le=100000, description="fly the segment list this many times"
    )
    segments: list[Segment] = Field(min_length=1)
    stop_s: float | None = Field(
        default=None,
        gt=0.0,
        description="end the drive at this time [s]; "
        "beyond the last segment the segment list is repeated further",
    )
    gps_lever_arm_m: Vec3 = Field(
        default=0.0, description="GPS antenna position from the IMU, body FRD [m]"
    )
    events: ScenarioEvents = Field(default_factory=ScenarioEvents)
    sensors: SensorsSpec = Field(default_factory=lambda: SensorsSpec())

    @property
    def duration_s(self) -> float:
        """Total length of the drive [s] (``stop_s`` if given)."""
        if self.stop_s is not None:
            return float(self.stop_s)
        return float(
            sum(s.duration_s for s in self.prologue)
            + sum(s.duration_s for s in self.segments) * self.repeat
        )

    def repeats_needed(self) -> int:
        """Repetitions of the segment list flown (``repeat``, more if ``stop_s`` needs them)."""
        if self.stop_s is None:
            return self.repeat
        pro = sum(s.duration_s for s in self.prologue)
        loop = sum(s.duration_s for s in self.segments)
        return max(self.repeat, int(math.ceil((self.stop_s - pro) / loop - 1e-9)), 1)

    def geometry_key(self, imu_rate_hz: float) -> str:
        """Hash of everything the trajectory depends on (not sensors, events or seed)."""
        data = self.model_dump(
            mode="json",
            include={
                "start",
                "ramp_s",
                "roll_from_lateral",
                "prologue",
                "repeat",
                "segments",
                "stop_s",
            },
        )
        data["imu_rate_hz"] = imu_rate_hz
        text = json.dumps(data, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


# ---- control profiles ------------------------------------------------------------------------
class _Channel:
    """One control channel: piecewise-constant values joined by raised-cosine ramps.

    ``value(t)``, its integral from 0 plus ``i_init``, and its time derivative.
    """

    def __init__(
        self, t0: np.ndarray, dur: np.ndarray, ramp: np.ndarray, vals: np.ndarray, i_init: float
    ) -> None:
        prev = np.concatenate([[0.0], vals[:-1]])
        delta = vals - prev
        full = prev * dur + delta * (dur - 0.5 * ramp)
        self.t0 = t0
        self.ramp = ramp
        self.prev = prev
        self.delta = delta
        self.i0 = i_init + np.concatenate([[0.0], np.cumsum(full)[:-1]])
        self.vals = vals

    def eval(self, j: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r = self.ramp[j]
        x = np.minimum(tau / r, 1.0)
        d = self.delta[j]
        p = self.prev[j]
        shape = 0.5 * (1.0 - np.cos(math.pi * x))
        value = p + d * shape
        integ = (
            self.i0[j]
            + p * tau
            + d * (r * (0.5 * x - np.sin(math.pi * x) / (2.0 * math.pi)) + np.maximum(tau - r, 0.0))
        )
        deriv = np.where(x < 1.0, d * (0.5 * math.pi / r) * np.sin(math.pi * x), 0.0)
        return value, integ, deriv

    def extremes(self, dur: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per segment: the integral at the start, at the end and at an interior extremum
        (where the value crosses zero inside the ramp; else the start value)."""
        j = np.arange(self.t0.shape[0])
        _, i_start, _ = self.eval(j, np.zeros_like(dur))
        _, i_end, _ = self.eval(j, dur)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(self.delta != 0.0, -self.prev / self.delta, -1.0)
        inside = (ratio > 0.0) & (ratio < 1.0)
        xs = np.arccos(np.clip(1.0 - 2.0 * ratio, -1.0, 1.0)) / math.pi
        _, i_mid, _ = self.eval(j, np.where(inside, xs * self.ramp, 0.0))
        return i_start, i_end, np.where(inside, i_mid, i_start)


class _Profile:
    """The scenario's segments expanded (repeats) into arrays of the three channels."""

    def __init__(self, sc: Scenario) -> None:
        segs = list(sc.prologue) + list(sc.segments) * sc.repeats_needed()
        self.n_pro = len(sc.prologue)
        dur = np.array([s.duration_s for s in segs])
        ramp = np.array(
            [min(s.ramp_s if s.ramp_s is not None else sc.ramp_s, s.duration_s) for s in segs]
        )
        t0 = np.concatenate([[0.0], np.cumsum(dur)[:-1]])
        self.n_base = len(sc.segments)
        self.dur = dur
        self.t0 = t0
        self.t_end = float(t0[-1] + dur[-1])
        if sc.stop_s is not None:
            self.t_end = min(self.t_end, float(sc.stop_s))
        st = sc.start
        self.speed = _Channel(t0, dur, ramp, np.array([s.accel_mps2 for s in segs]), st.speed_mps)
        self.yaw = _Channel(
            t0, dur, ramp, np.array([s.yaw_rate_dps for s in segs]) * _DEG, st.heading_deg * _DEG
        )
        self.pitch = _Channel(
            t0, dur, ramp, np.array([s.pitch_rate_dps for s in segs]) * _DEG, st.pitch_deg * _DEG
        )
        self.roll_gain = sc.roll_from_lateral
        self.roll0 = st.roll_deg * _DEG
        self.breaks = np.unique(np.concatenate([t0[1:], t0 + ramp]))

    def loc(self, j: int) -> tuple[str, int]:
        """Where expanded segment ``j`` is written in the scenario."""
        if j < self.n_pro:
            return ("prologue", j)
        return ("segments", (j - self.n_pro) % self.n_base)

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        j = np.searchsorted(self.t0, t, side="right") - 1
        return np.clip(j, 0, self.t0.shape[0] - 1)

    def kinematics(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Analytic motion at times ``t`` (N,): speed, attitude, velocity and its rate,
        ``omega_nb_b`` and ``dcm_nb``."""
        j = self.segment_index(t)
        tau = t - self.t0[j]
        a, s, _ = self.speed.eval(j, tau)
        r, psi, rdot = self.yaw.eval(j, tau)
        q, theta, _ = self.pitch.eval(j, tau)
        ct, st_ = np.cos(theta), np.sin(theta)
        cy, sy = np.cos(psi), np.sin(psi)
        n = t.shape[0]
        u = np.empty((n, 3))
        u[:, 0] = ct * cy
        u[:, 1] = ct * sy
        u[:, 2] = -st_
        vel_n = s[:, None] * u
        acc_n = a[:, None] * u
        acc_n[:, 0] += s * (-q * st_ * cy - r * ct * sy)
        acc_n[:, 1] += s * (-q * st_ * sy + r * ct * cy)
        acc_n[:, 2] += s * (-q * ct)
        if self.roll_gain != 0.0:
            x = s * ct * r / G0
            xdot = (a * ct * r - s * st_ * q * r + s * ct * rdot) / G0
            phi = self.roll0 + self.roll_gain * np.arctan(x)
            phidot = self.roll_gain * xdot / (1.0 + x * x)
        else:
            phi = np.full(n, self.roll0)
            phidot = np.zeros(n)
        cf, sf = np.cos(phi), np.sin(phi)
        w = np.empty((n, 3))
        w[:, 0] = phidot - r * st_
        w[:, 1] = q * cf + r * sf * ct
        w[:, 2] = -q * sf + r * cf * ct
        rpy = np.stack([phi, theta, psi], axis=-1)
        return {
            "speed": s,
            "accel": a,
            "vel_n": vel_n,
            "acc_n": acc_n,
            "omega_nb_b": w,
            "rpy": rpy,
            "dcm_nb": dcm_from_euler(rpy),
        }


# ---- semantic checks -------------------------------------------------------------------------
def check_scenario(sc: Scenario) -> list[tuple[tuple[Any, ...], str]]:
    """Problems pydantic cannot see: ``[(loc, message), ...]`` (empty = fine).

    Speed must stay >= 0 and |pitch| < 45 deg everywhere (checked exactly at every
    segment's start, end and interior extremum).
    """
    prof = _Profile(sc)
    out: list[tuple[tuple[Any, ...], str]] = []
    s0, s1, sm = prof.speed.extremes(prof.dur)
    smin = np.minimum(np.minimum(s0, s1), sm)
    bad = np.flatnonzero(smin < -1e-6)
    if bad.size:
        j = int(bad[0])
        out.append(
            (
                (*prof.loc(j), "accel_mps2"),
                f"speed goes negative ({smin[j]:.3f} m/s by t = {prof.t0[j] + prof.dur[j]:.2f} s), "
                "expected accelerations that keep speed >= 0",
            )
        )
    p0, p1, pm = prof.pitch.extremes(prof.dur)
    pmax = np.maximum(np.maximum(np.abs(p0), np.abs(p1)), np.abs(pm))
    bad = np.flatnonzero(pmax > 45.0 * _DEG)
    if bad.size:
        j = int(bad[0])
        out.append(
            (
                (*prof.loc(j), "pitch_rate_dps"),
                f"pitch reaches {pmax[j] / _DEG:.1f} deg by t = {prof.t0[j] + prof.dur[j]:.2f} s, "
                "expected |pitch| <= 45 deg",
            )
        )
    return out


def _raise_problems(problems: list[tuple[tuple[Any, ...], str]], where: Any, source: str) -> None:
    if not problems:
        return
    from fusionkit.config.yamlio import format_path

    lines = []
    for loc, msg in problems:
        place = where(loc) if where is not None else source
        lines.append(f"{place}: {format_path(loc)}: {msg}")
    raise InputError("\n".join(lines))


def load_scenario(path: Path | str, overrides: list[str] | None = None) -> Scenario:
    """Read and validate a scenario YAML (with ``--set`` overrides).

    Raises
    ------
    InputError
        ``FILE:LINE: dotted.path: what was expected, what was found`` for any problem.
    """
    from fusionkit.config.yamlio import apply_overrides, load_document, validate

    doc = apply_overrides(load_document(path), overrides or [])
    sc = validate(Scenario, doc)
    _raise_problems(check_scenario(sc), doc.where, doc.source)
    return sc


def validate_scenario(sc: Scenario, source: str = "<scenario>") -> Scenario:
    """Run :func:`check_scenario` on a programmatic scenario; raise :class:`InputError`."""
    _raise_problems(check_scenario(sc), None, source)
    return sc


# ---- trajectory --------------------------------------------------------------------------------
@dataclass
class TrajBlock:
    """A stretch of the exact trajectory.

    Truth rows ``0..n`` are at ``t[0] .. t[n]`` (row 0 = the state at the block's start);
    increments ``0..n-1`` cover ``(t[i], t[i+1]]``.

    Attributes
    ----------
    k0 : int                 global index of row 0 (``t[0] = k0 / rate``)
    t : (n+1,)               times [s]
    lat, lon, h : (n+1,)     geodetic position [rad, rad, m]
    vel_n : (n+1, 3)         NED velocity [m/s]
    rpy : (n+1, 3)           roll, pitch, yaw [rad] (yaw wrapped to [-pi, pi))
    speed : (n+1,)           speed along body x [m/s]
    dt : (n,)                sample intervals [s]
    dtheta_b, dvel_b : (n, 3)   exact IMU increments [rad], [m/s]
    dist_m : (n,)            distance travelled in each interval [m]
    """

    k0: int
    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    vel_n: np.ndarray
    rpy: np.ndarray
    speed: np.ndarray
    dt: np.ndarray
    dtheta_b: np.ndarray
    dvel_b: np.ndarray
    dist_m: np.ndarray

    @property
    def n(self) -> int:
        """Number of IMU samples (increments) in the block."""
        return int(self.dt.shape[0])

    def nav(self, i: int = 0) -> np.ndarray:
        """The navigation state (10,) of truth row ``i`` (for initialising a strapdown)."""
        from fusionkit.nav.attitude import quat_from_dcm

        q = quat_from_dcm(dcm_from_euler(self.rpy[i]))
        return np.concatenate([[self.lat[i], self.lon[i], self.h[i]], self.vel_n[i], q])


class Trajectory:
    """The exact trajectory of a scenario at the IMU rate (deterministic, seed-free).

    Parameters
    ----------
    scenario : Scenario
    imu_rate_hz : float
        IMU sample rate; default ``scenario.sensors.imu.rate_hz``.
    """

    def __init__(self, scenario: Scenario, imu_rate_hz: float | None = None) -> None:
        self.scenario = scenario
        self.rate_hz = float(imu_rate_hz or scenario.sensors.imu.rate_hz)
        self.profile = _Profile(scenario)
        self.duration_s = self.profile.t_end
        self.n_samples = int(math.floor(self.duration_s * self.rate_hz + 1e-6))
        st = scenario.start
        self.lat0 = st.lat_deg * _DEG
        self.lon0 = st.lon_deg * _DEG
        self.h0 = st.h_m
        lever = vec3(scenario.gps_lever_arm_m)
        self.lever_arm_b = lever

    def time(self, k: np.ndarray | int) -> np.ndarray:
        """``t_k = k / rate`` [s]."""
        return np.asarray(k, dtype=np.float64) / self.rate_hz

    # -- block generation --
    def block(self, k0: int, k1: int, lat0: float, lon0: float, h0: float) -> TrajBlock:
        """Rows ``k0..k1`` and increments ``(k0, k1]`` starting from the position at ``t_k0``."""
        prof = self.profile
        n = k1 - k0
        ks = np.arange(k0, k1 + 1)
        tg = ks / self.rate_hz
        # sub-intervals: the grid plus every ramp end strictly inside, off the grid
        br = prof.breaks[(prof.breaks > tg[0]) & (prof.breaks < tg[-1])]
        if br.size:
            near = np.abs(br * self.rate_hz - np.round(br * self.rate_hz)) < 1e-7 * self.rate_hz
            br = br[~near]
        edges = np.union1d(tg, br) if br.size else tg
        owner = np.searchsorted(tg, edges[:-1], side="right") - 1
        lens = np.diff(edges)
        tn = (edges[:-1, None] + lens[:, None] * _GL_C[None, :]).ravel()
        wn = (lens[:, None] * _GL_W[None, :]).ravel()
        own = np.repeat(owner, 3)
        kin = prof.kinematics(tn)
        vel = kin["vel_n"]

        def isum(x: np.ndarray) -> np.ndarray:
            return np.bincount(own, weights=wn * x, minlength=n)

        # height first (it does not depend on latitude)
        h = h0 + np.concatenate([[0.0], np.cumsum(isum(-vel[:, 2]))])
        frac = (tn - tg[own]) / (tg[own + 1] - tg[own])
        h_n = h[own] + (h[own + 1] - h[own]) * frac
        # latitude by fixed-point iteration on the meridian radius
        lat = np.full(n + 1, lat0)
        for _ in range(3):
            lat_n = lat[own] + (lat[own + 1] - lat[own]) * frac
            r_m, _ = earth.radii(lat_n)
            lat = lat0 + np.concatenate([[0.0], np.cumsum(isum(vel[:, 0] / (r_m + h_n)))])
        lat_n = lat[own] + (lat[own + 1] - lat[own]) * frac
        r_m, r_p = earth.radii(lat_n)
        lon = lon0 + np.concatenate(
            [[0.0], np.cumsum(isum(vel[:, 1] / ((r_p + h_n) * np.cos(lat_n))))]
        )
        # rates and specific force at the nodes
        w_ie = earth.omega_ie_n(lat_n)
        w_en = earth.omega_en_n(lat_n, h_n, vel)
        g = earth.gravity(lat_n, h_n)
        dcm = kin["dcm_nb"]
        f_n = kin["acc_n"] + np.cross(2.0 * w_ie + w_en, vel)
        f_n[:, 2] -= g
        f_b = np.einsum("nji,nj->ni", dcm, f_n)
        w_ib = kin["omega_nb_b"] + np.einsum("nji,nj->ni", dcm, w_ie + w_en)
        dth = np.stack([isum(w_ib[:, i]) for i in range(3)], axis=-1)
        dvb = np.stack([isum(f_b[:, i]) for i in range(3)], axis=-1)
        dist = isum(kin["speed"])
        kg = prof.kinematics(tg)
        rpy = kg["rpy"].copy()
        rpy[:, 2] = wrap_angle(rpy[:, 2])
        rpy[:, 0] = wrap_angle(rpy[:, 0])
        return TrajBlock(
            k0, tg, lat, lon, h, kg["vel_n"], rpy, kg["speed"], np.diff(tg), dth, dvb, dist
        )

    def blocks(self, block_samples: int = 60000) -> Iterator[TrajBlock]:
        """Consecutive blocks covering the drive, in constant memory.

        ``block_samples`` is rounded up to a multiple of every sensor's rate ratio by the
        caller if needed; blocks give the same numbers as one block up to rounding of
        the position sums (< 1e-12 rad).
        """
        k0 = 0
        lat, lon, h = self.lat0, self.lon0, self.h0
        while k0 < self.n_samples:
            k1 = min(k0 + block_samples, self.n_samples)
            b = self.block(k0, k1, lat, lon, h)
            yield b
            lat, lon, h = float(b.lat[-1]), float(b.lon[-1]), float(b.h[-1])
            k0 = k1

    def whole(self) -> TrajBlock:
        """The whole drive in one block (use :meth:`blocks` for long drives)."""
        return self.block(0, self.n_samples, self.lat0, self.lon0, self.h0)

    # -- off-grid truth --
    def truth_at(self, tq: np.ndarray, blk: TrajBlock) -> dict[str, np.ndarray]:
        """Truth at arbitrary times near ``blk`` (position integrated from the nearest
        earlier row of the block, or backwards from row 0), with the GPS antenna's
        lever arm applied (``pos_*``/``vel_ant_n``) as well as at the IMU (``lat`` ...)."""
        tq = np.asarray(tq, dtype=np.float64)
        i = np.clip(np.searchsorted(blk.t, tq, side="right") - 1, 0, blk.t.shape[0] - 1)
        ta = blk.t[i]
        lens = tq - ta
        nodes = ta[:, None] + lens[:, None] * _GL_C[None, :]
        kin_n = self.profile.kinematics(nodes.ravel())
        v = kin_n["vel_n"].reshape(-1, 3, 3)
        lat_a, h_a = blk.lat[i], blk.h[i]
        r_m, r_p = earth.radii(lat_a)
        dn = np.einsum("k,nkc->nc", _GL_W, v) * lens[:, None]
        lat = lat_a + dn[:, 0] / (r_m + h_a)
        lon = blk.lon[i] + dn[:, 1] / ((r_p + h_a) * np.cos(lat_a))
        h = h_a - dn[:, 2]
        kin = self.profile.kinematics(tq)
        out = {
            "lat": lat,
            "lon": lon,
            "h": h,
            "vel_n": kin["vel_n"],
            "rpy": kin["rpy"],
            "dcm_nb": kin["dcm_nb"],
        }
        lever = self.lever_arm_b
        if np.any(lever != 0.0):
            w_en = earth.omega_en_n(lat, h, kin["vel_n"])
            w_eb_b = kin["omega_nb_b"] + np.einsum("nji,nj->ni", kin["dcm_nb"], w_en)
            off_n = kin["dcm_nb"] @ lever
            dlat, dlon, dh = earth.ned_to_dlla(off_n, lat, h)
            out["lat_ant"], out["lon_ant"], out["h_ant"] = lat + dlat, lon + dlon, h + dh
            out["vel_ant_n"] = kin["vel_n"] + np.einsum(
                "nij,nj->ni", kin["dcm_nb"], np.cross(w_eb_b, lever)
            )
        else:
            out["lat_ant"], out["lon_ant"], out["h_ant"] = lat, lon, h
            out["vel_ant_n"] = kin["vel_n"]
        return out


_CACHE: OrderedDict[str, TrajBlock] = OrderedDict()
_CACHE_SIZE = 4
#: Drives up to this many IMU samples are generated whole and cached.
CACHE_MAX_SAMPLES = 2_000_000


def trajectory_for(
    scenario: Scenario, imu_rate_hz: float | None = None
) -> tuple[Trajectory, TrajBlock | None]:
    """The :class:`Trajectory` of a scenario and, for drives up to
    :data:`CACHE_MAX_SAMPLES` samples, its whole block (cached across calls: the
    trajectory does not depend on the seed)."""
    traj = Trajectory(scenario, imu_rate_hz)
    if traj.n_samples > CACHE_MAX_SAMPLES:
        return traj, None
    key = scenario.geometry_key(traj.rate_hz)
    blk = _CACHE.get(key)
    if blk is None:
        blk = traj.whole()
        _CACHE[key] = blk
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return traj, blk
