"""The drive simulator: exact truth corrupted by the sensor models, in memory or to files.

``simulate_drive(scenario, sensors, seed)`` returns a :class:`SimResult` whose
streams are what the ``fusionkit_csv`` reader would make of the files that
``write_drive`` writes (same columns, SI units, NaN = missing). ``fusionkit
simulate`` (:func:`cmd_simulate`) streams long drives to files block by block.

Randomness
----------
Every error term of every sensor draws from its own generator,
``Generator(PCG64(SeedSequence(seed, spawn_key=(sensor, term))))``, so changing one
sensor's (or one term's) figures never changes another's noise, and the numbers do
not depend on how the drive is split into blocks. The trajectory does not depend
on the seed at all (:func:`fusionkit.sim.trajectory.trajectory_for` caches it).

Sensor models (see docs/sensors.md)
-----------------------------------
IMU        ``w_m = (I + S + M) w + b + b_gm + b_rw + n`` (+ the same for f), saturation,
           quantisation with the remainder carried.
GPS        fixes at ``j / rate_hz``: truth (at the antenna, ``latency_s`` earlier) plus
           white or Gauss-Markov noise; satellites and PDOP per epoch; scripted
           outages (rows absent), reduced-satellite windows, jumps, outliers and
           multipath bursts; random outliers and bursts.
Odometer   average speed along body x over each interval, scale factor, noise while
           moving, slips, quantisation.
Magnetometer  ``soft_iron C_bn m_n + hard_iron + noise``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from fusionkit import __version__
from fusionkit.errors import InputError
from fusionkit.io.csvio import NATIVE_COLUMNS
from fusionkit.nav import earth
from fusionkit.nav.attitude import dcm_from_euler
from fusionkit.nav.sensors import (
    _DEG,
    _MG,
    GpsSpec,
    ImuSpec,
    MagnetometerSpec,
    OdometerSpec,
    SensorsSpec,
    vec3,
)
from fusionkit.plugin import StreamData
from fusionkit.sim.trajectory import (
    Scenario,
    TrajBlock,
    load_scenario,
    trajectory_for,
    validate_scenario,
)

__all__ = [
    "SENSOR_KEYS",
    "SimResult",
    "SimBlock",
    "DriveSimulator",
    "ImuCorruptor",
    "GpsSimulator",
    "OdometerSimulator",
    "MagnetometerSimulator",
    "streams_for",
    "simulate_drive",
    "simulate_from_config",
    "write_drive",
    "write_streaming",
    "cmd_simulate",
    "FILE_NAMES",
    "HEADERS",
]

#: ``spawn_key`` of each sensor's generators (the first element).
SENSOR_KEYS = {"imu": 0, "gps": 1, "odometer": 2, "magnetometer": 3}
_IMU_TERMS = (
    "bias_g",
    "bias_a",
    "scale_g",
    "scale_a",
    "mis_g",
    "mis_a",
    "white_g",
    "white_a",
    "rw_g",
    "rw_a",
    "gm_g",
    "mount",
    "vib_g",
    "vib_a",
    "dropout",
)
_GPS_TERMS = ("pos", "vel", "sats", "outlier", "multipath", "pos_white")
_ODO_TERMS = ("scale", "noise", "slip")
_MAG_TERMS = ("noise", "iron")

#: Native file names per stream.
FILE_NAMES = {
    "imu": "imu.csv",
    "gps": "gps.csv",
    "odometer": "odo.csv",
    "magnetometer": "mag.csv",
    "reference": "truth.csv",
}
#: Header lines of the native files (docs/readers.md; the columns are defined in fusionkit.io.csvio).
HEADERS = {stream: ",".join(required) for stream, (required, _) in NATIVE_COLUMNS.items()}
HEADERS["gps_std"] = ",".join(NATIVE_COLUMNS["gps"][0] + NATIVE_COLUMNS["gps"][1])
_FMT = {
    "imu": "%.9f," + ",".join(["%.10e"] * 6),
    "gps": "%.9f,%.10f,%.10f,%.4f,%.5f,%.5f,%.5f,%d,%.2f",
    "gps_std": "%.9f,%.10f,%.10f,%.4f,%.5f,%.5f,%.5f,%d,%.2f,%.4f,%.4f,%.4f,%.4f",
    "odometer": "%.9f,%.6f",
    "magnetometer": "%.9f,%.5f,%.5f,%.5f",
    "reference": "%.9f,%.10f,%.10f,%.6f,%.6f,%.6f,%.6f,%.8f,%.8f,%.8f",
}


def streams_for(seed: int, sensor: str, terms: tuple[str, ...]) -> dict[str, np.random.Generator]:
    """Independent generators, one per error term of ``sensor``."""
    s = SENSOR_KEYS[sensor]
    return {
        name: np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(s, i))))
        for i, name in enumerate(terms)
    }


def _ar1_block(
    w: np.ndarray, phi: float, std: np.ndarray, state: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """First-order Gauss-Markov samples ``x_k = phi x_{k-1} + std sqrt(1 - phi^2) w_k``
    (stationary start ``x_0 = std w_0`` when ``state`` is None). ``w`` (n, m)."""
    n = w.shape[0]
    if n == 0:
        return w.copy(), (np.zeros(w.shape[1]) if state is None else state)
    from scipy.signal import lfilter  # lazily: scipy.signal costs ~2 s to import

    c = std * math.sqrt(max(1.0 - phi * phi, 0.0))
    out = np.empty_like(w)
    if state is None:
        out[0] = std * w[0]
        if n > 1:
            zi = (phi * out[0])[None, :]
            out[1:], _ = lfilter([1.0], [1.0, -phi], w[1:] * c, axis=0, zi=zi)
    else:
        zi = (phi * state)[None, :]
        out[:], _ = lfilter([1.0], [1.0, -phi], w * c, axis=0, zi=zi)
    return out, out[-1].copy()


def _quantise(x: np.ndarray, q: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quantise rows of ``x`` (n, m) to multiples of ``q`` (m,), carrying the remainder.

    ``state`` (2, m) holds the running sum of the input and its count of quanta so far;
    the output's running sum stays within half a quantum of the input's, and splitting
    the input into blocks gives the same numbers as one call.
    """
    active = q > 0
    if not np.any(active) or x.shape[0] == 0:
        return x, state
    out = x.copy()
    qa = q[active]
    u = np.cumsum(np.vstack([state[0:1, active], x[:, active]]), axis=0)[1:]
    counts = np.round(u / qa)
    prev = np.vstack([state[1:2, active], counts[:-1]])
    out[:, active] = (counts - prev) * qa
    new = state.copy()
    new[0, active] = u[-1]
    new[1, active] = counts[-1]
    return out, new


def _cumsum_from(start: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``start + cumsum(x)`` summed in the same order whatever the block split."""
    return np.cumsum(np.vstack([start[None, :], x]), axis=0)[1:]


def _mis_matrix(
    rng: np.random.Generator, std: np.ndarray, explicit: list[list[float]] | None
) -> np.ndarray:
    z = rng.standard_normal((3, 3))  # always drawn: the stream stays aligned
    if explicit is not None:
        m = np.asarray(explicit, dtype=np.float64) * 1e-3
    else:
        m = z * std[:, None]
    m = m.copy()
    np.fill_diagonal(m, 0.0)
    return m


class ImuCorruptor:
    """IMU error model with state carried across blocks.

    Parameters
    ----------
    spec : ImuSpec
    rngs : dict of str to Generator
        One generator per term (:func:`streams_for` with the IMU's terms).
    dt_nominal : float, optional
        Sample interval for the Gauss-Markov recursion; default: each block's mean interval.
    """

    terms = _IMU_TERMS

    def __init__(
        self, spec: ImuSpec, rngs: dict[str, np.random.Generator], dt_nominal: float | None = None
    ) -> None:
        self.spec = spec
        self.dt_nominal = dt_nominal
        self.rngs = rngs
        fixed = spec.error_draw == "fixed"

        def draw(name: str, v: np.ndarray) -> np.ndarray:
            z = rngs[name].standard_normal(3)
            return v.copy() if fixed else v * z

        self.bias_g = draw("bias_g", vec3(spec.gyro_bias_deg_per_h, _DEG / 3600.0))
        self.bias_a = draw("bias_a", vec3(spec.acc_bias_mg, _MG))
        self.scale_g = draw("scale_g", vec3(spec.gyro_scale_ppm, 1e-6))
        self.scale_a = draw("scale_a", vec3(spec.acc_scale_ppm, 1e-6))
        mg_std, ma_std = spec.misalign_std()
        self.mis_g = _mis_matrix(rngs["mis_g"], mg_std, spec.gyro_misalign_matrix_mrad)
        self.mis_a = _mis_matrix(rngs["mis_a"], ma_std, spec.acc_misalign_matrix_mrad)
        self.m_g = np.eye(3) + np.diag(self.scale_g) + self.mis_g
        self.m_a = np.eye(3) + np.diag(self.scale_a) + self.mis_a
        noise = spec.noise()
        self.n_g = np.sqrt(noise.gyro_psd)
        self.n_a = np.sqrt(noise.acc_psd)
        self.k_g = np.sqrt(noise.gyro_rw_psd)
        self.k_a = np.sqrt(noise.acc_rw_psd)
        self.gm_std = noise.gyro_gm_std
        self.gm_beta = noise.gyro_gm_beta
        self.rw_g = np.zeros(3)
        self.rw_a = np.zeros(3)
        self.gm_state: np.ndarray | None = None
        self.q_g = vec3(spec.gyro_lsb_deg_per_s, _DEG)
        self.q_a = vec3(spec.acc_lsb_mps2)
        self.res_g = np.zeros((2, 3))
        self.res_a = np.zeros((2, 3))
        self.range_g = (
            None if spec.gyro_range_deg_per_s is None else spec.gyro_range_deg_per_s * _DEG
        )
        self.range_a = spec.acc_range_mps2
        self.saturated = 0
        # installation and environment (docs/simulator.md, "realistic world")
        self.mount_rpy = draw("mount", vec3(spec.mounting_misalign_deg, _DEG))
        self.c_vi: np.ndarray | None = None  # IMU frame -> vehicle frame
        if np.any(self.mount_rpy != 0.0):
            self.c_vi = dcm_from_euler(self.mount_rpy)
        self.vib_g = vec3(spec.vib_gyro_deg_per_s, _DEG)
        self.vib_a = vec3(spec.vib_acc_mps2)
        self.vib_on = bool(np.any(self.vib_g > 0) or np.any(self.vib_a > 0))
        self.dropout_until = -1.0
        self.dropped = 0
        self.events: list[dict[str, Any]] = []

    def realised(self) -> dict[str, Any]:
        """The drawn constant errors (SI), for scenario.json and tests."""
        return {
            "type": "imu_errors",
            "gyro_bias_radps": self.bias_g.tolist(),
            "acc_bias_mps2": self.bias_a.tolist(),
            "gyro_scale": self.scale_g.tolist(),
            "acc_scale": self.scale_a.tolist(),
            "gyro_misalign_rad": self.mis_g.tolist(),
            "acc_misalign_rad": self.mis_a.tolist(),
            "mounting_rpy_rad": self.mount_rpy.tolist(),
        }

    def to_imu_frame(self, x_v: np.ndarray) -> np.ndarray:
        """Vehicle-frame vectors (n, 3) in the IMU's (mounting misalignment applied)."""
        return x_v if self.c_vi is None else x_v @ self.c_vi

    def imu_attitude(self, rpy_v: np.ndarray) -> np.ndarray:
        """Roll, pitch, yaw (n, 3) of the IMU frame from the vehicle's."""
        if self.c_vi is None:
            return rpy_v
        from fusionkit.nav.attitude import euler_from_dcm

        return np.asarray(euler_from_dcm(dcm_from_euler(rpy_v) @ self.c_vi))

    def dropouts(self, t: np.ndarray) -> np.ndarray:
        """Keep-mask (n,) of the samples at ``t``: False inside random dropouts."""
        spec = self.spec
        n = t.shape[0]
        keep = np.ones(n, dtype=bool)
        if spec.dropout_rate_per_h <= 0.0:
            return keep
        u = np.asarray(self.rngs["dropout"].random(n))
        p = spec.dropout_rate_per_h / 3600.0 / spec.rate_hz
        keep[t <= self.dropout_until] = False  # a dropout running on from the last block
        for i in np.flatnonzero(u < p).tolist():
            if t[i] <= self.dropout_until:
                continue
            self.dropout_until = float(t[i]) + spec.dropout_duration_s - 0.5 / spec.rate_hz
            keep[(t >= t[i]) & (t <= self.dropout_until)] = False
            self.events.append(
                {"type": "imu_dropout", "t0_s": float(t[i]), "t1_s": self.dropout_until}
            )
        self.dropped += int(n - np.count_nonzero(keep))
        return keep

    def _gm(self, n: int, dt: float) -> np.ndarray:
        w = self.rngs["gm_g"].standard_normal((n, 3))
        out = np.zeros((n, 3))
        new_state = np.zeros(3) if self.gm_state is None else self.gm_state.copy()
        for i in range(3):
            if self.gm_beta[i] <= 0.0:
                continue
            phi = math.exp(-self.gm_beta[i] * dt)
            st = None if self.gm_state is None else self.gm_state[i : i + 1]
            x, last = _ar1_block(w[:, i : i + 1], phi, self.gm_std[i : i + 1], st)
            out[:, i] = x[:, 0]
            new_state[i] = last[0]
        self.gm_state = new_state
        return out

    def apply(
        self,
        dt: np.ndarray,
        gyro: np.ndarray,
        acc: np.ndarray,
        speed: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """True rates (n, 3) averaged over intervals ``dt`` (n,) -> measured rates (n, 3).

        The rates are in the vehicle frame; the mounting misalignment turns them into the
        IMU's. ``speed`` (n,) [m/s] scales the vibration (none without it)."""
        n = dt.shape[0]
        if self.c_vi is not None:
            gyro = self.to_imu_frame(gyro)
            acc = self.to_imu_frame(acc)
        r = self.rngs
        sdt = np.sqrt(dt)[:, None]
        wg = r["white_g"].standard_normal((n, 3))
        wa = r["white_a"].standard_normal((n, 3))
        zg = r["rw_g"].standard_normal((n, 3))
        za = r["rw_a"].standard_normal((n, 3))
        rw_g = _cumsum_from(self.rw_g, zg * sdt * self.k_g)
        rw_a = _cumsum_from(self.rw_a, za * sdt * self.k_a)
        if n:
            self.rw_g, self.rw_a = rw_g[-1].copy(), rw_a[-1].copy()
        dtm = self.dt_nominal if self.dt_nominal else (float(np.mean(dt)) if n else 0.0)
        gm = self._gm(n, dtm)
        g = gyro @ self.m_g.T + self.bias_g + gm + rw_g + wg * self.n_g / sdt
        a = acc @ self.m_a.T + self.bias_a + rw_a + wa * self.n_a / sdt
        if self.vib_on:
            vg = r["vib_g"].standard_normal((n, 3))
            va = r["vib_a"].standard_normal((n, 3))
            if speed is not None:
                k = (np.abs(speed) / self.spec.vib_ref_speed_mps)[:, None]
                g = g + vg * self.vib_g * k
                a = a + va * self.vib_a * k
        if self.range_g is not None:
            self.saturated += int(np.count_nonzero(np.abs(g) > self.range_g))
            g = np.clip(g, -self.range_g, self.range_g)
        if self.range_a is not None:
            self.saturated += int(np.count_nonzero(np.abs(a) > self.range_a))
            a = np.clip(a, -self.range_a, self.range_a)
        g, self.res_g = _quantise(g, self.q_g, self.res_g)
        a, self.res_a = _quantise(a, self.q_a, self.res_a)
        return g, a


class GpsSimulator:
    """GPS receiver fixes with noise, satellites/PDOP and scripted/random faults.

    State (Gauss-Markov noise, satellite count, running bursts) is carried across blocks.
    """

    terms = _GPS_TERMS

    def __init__(
        self, spec: GpsSpec, scenario: Scenario, rngs: dict[str, np.random.Generator]
    ) -> None:
        self.spec = spec
        self.ev = scenario.events.gps
        self.rngs = rngs
        self.si = spec.si()
        self.pos_state: np.ndarray | None = None
        self.vel_state: np.ndarray | None = None
        self.sats = spec.sats_nominal
        self.burst_until = -1.0
        self.events: list[dict[str, Any]] = []

    def _noise(self, name: str, n: int, std: np.ndarray, tau: float, which: str) -> np.ndarray:
        w = self.rngs[name].standard_normal((n, 3))
        if tau <= 0.0:
            return w * std
        phi = math.exp(-1.0 / (self.si.rate_hz * tau))
        st = getattr(self, which)
        x, last = _ar1_block(w, phi, std, st)
        setattr(self, which, last)
        return x

    def apply(self, t: np.ndarray, truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Fixes stamped ``t`` (n,) from the truth at ``t - latency`` (``truth`` from
        :meth:`Trajectory.truth_at`). Returns StreamData columns plus ``t`` and ``keep``."""
        spec, ev = self.spec, self.ev
        n = t.shape[0]
        r = self.rngs
        u_sats = r["sats"].random((n, 2))
        u_out = np.asarray(r["outlier"].random(n))
        z_out = r["outlier"].standard_normal((n, 3))
        u_mp = np.asarray(r["multipath"].random(n))
        pos_gm_std = vec3(spec.pos_std_m)
        pos_w = self._noise("pos", n, pos_gm_std, spec.pos_corr_time_s, "pos_state")
        vel_w = self._noise("vel", n, self.si.vel_std_mps, spec.vel_corr_time_s, "vel_state")
        # satellites: a bounded random walk around the nominal count, one step per minute on average
        sats = np.empty(n, dtype=np.int64)
        p_step = min(1.0, 1.0 / (60.0 * self.si.rate_hz))
        lo = max(spec.sats_nominal - spec.sats_spread, 0)
        hi = spec.sats_nominal + spec.sats_spread
        s: int = self.sats
        for i in range(n):
            if spec.sats_spread and u_sats[i, 0] < p_step:
                s = int(min(max(s + (1 if u_sats[i, 1] < 0.5 else -1), lo), hi))
            sats[i] = s
        self.sats = int(s)
        for w in ev.reduced_sats:
            sats[(t >= w.t0_s) & (t <= w.t1_s)] = w.sats
        good = sats >= spec.min_sats_for_fix
        pdop = np.where(
            good, spec.pdop_nominal * np.sqrt(spec.sats_nominal / np.maximum(sats, 1)), 99.99
        )
        pdop = np.round(pdop, 2)
        scale = np.ones(n)
        if spec.scale_noise_with_pdop:
            scale = np.where(good, pdop / spec.pdop_nominal, scale)
        # multipath: scripted windows and random bursts
        for mw in ev.multipath:
            scale[(t >= mw.t0_s) & (t <= mw.t1_s)] *= mw.scale
        p_mp = spec.multipath_rate_per_h / 3600.0 / self.si.rate_hz
        in_burst = np.zeros(n, dtype=bool)
        for i in range(n):
            if t[i] <= self.burst_until:
                in_burst[i] = True
            elif p_mp > 0.0 and u_mp[i] < p_mp:
                self.burst_until = float(t[i]) + spec.multipath_duration_s
                in_burst[i] = True
                self.events.append(
                    {
                        "type": "gps_multipath",
                        "t0_s": float(t[i]),
                        "t1_s": float(self.burst_until),
                        "scale": spec.multipath_scale,
                        "random": True,
                    }
                )
        scale[in_burst] *= spec.multipath_scale
        degraded = ~good & (spec.few_sats == "degraded")
        scale[degraded] *= spec.degraded_noise_scale
        off = pos_w * scale[:, None]
        white = vec3(spec.pos_white_std_m)
        if np.any(white > 0):
            off = off + self.rngs["pos_white"].standard_normal((n, 3)) * white * scale[:, None]
        vel_err = vel_w * scale[:, None]
        for jw in ev.jumps:
            m = (t >= jw.t0_s) & (t <= jw.t1_s)
            off[m] += vec3(jw.offset_m)
        if n:
            for o in ev.outliers:
                i = int(np.argmin(np.abs(t - o.t_s)))
                if abs(t[i] - o.t_s) <= 0.5 / self.si.rate_hz:
                    off[i] += vec3(o.offset_m)
            rnd = np.flatnonzero(u_out < spec.outlier_prob)
            for i in rnd.tolist():
                o_m = z_out[i] * spec.outlier_std_m
                off[i] += o_m
                self.events.append(
                    {
                        "type": "gps_outlier",
                        "t_s": float(t[i]),
                        "offset_m": o_m.tolist(),
                        "random": True,
                    }
                )
        lat_t, h_t = truth["lat_ant"], truth["h_ant"]
        dlat, dlon, dh = earth.ned_to_dlla(off, lat_t, h_t)
        lat = lat_t + dlat
        lon = truth["lon_ant"] + dlon
        h = h_t + dh
        vel = truth["vel_ant_n"] + vel_err
        if spec.few_sats == "nan":
            bad = ~good
            lat[bad] = np.nan
            lon[bad] = np.nan
            h[bad] = np.nan
            vel[bad] = np.nan
        keep = t >= self.si.latency_s - 1e-12
        for t0, t1 in ev.outages:
            keep &= ~((t >= t0) & (t <= t1))
        std_scale = scale / np.where(in_burst, spec.multipath_scale, 1.0)
        pos_std = self.si.pos_std_m[None, :] * std_scale[:, None]
        vel_std = self.si.vel_std_mps[None, :] * std_scale[:, None]  # per axis (the file keeps one column)
        if spec.few_sats == "nan":
            pos_std[~good] = np.nan
            vel_std[~good] = np.nan
        return {
            "t": t,
            "keep": keep,
            "lat_rad": lat,
            "lon_rad": lon,
            "h_m": h,
            "vel_n_mps": vel,
            "sats": sats.astype(np.float64),
            "pdop": pdop,
            "pos_std_m": pos_std,
            "vel_std_mps": vel_std,
        }


class OdometerSimulator:
    """Wheel odometer: average speed over each output interval, corrupted."""

    terms = _ODO_TERMS

    def __init__(
        self, spec: OdometerSpec, scenario: Scenario, rngs: dict[str, np.random.Generator]
    ) -> None:
        self.spec = spec
        self.rngs = rngs
        z = rngs["scale"].standard_normal()
        base = spec.scale_error_pct / 100.0
        self.scale_error = base if spec.error_draw == "fixed" else base * z
        self.slips = scenario.events.odometer.slips
        self.slip_until = -1.0
        self.slip_value = 0.0
        self.resid = np.zeros((2, 1))
        self.events: list[dict[str, Any]] = []
        self.lever = vec3(spec.lever_arm_m)
        self.last_speed: float | None = None

    def lever_speed(self, omega_nb_v: np.ndarray) -> np.ndarray:
        """Along-track speed (n,) the lever arm adds: ``x . (omega x lever)`` [m/s]."""
        if not np.any(self.lever != 0.0):
            return np.zeros(omega_nb_v.shape[0])
        return np.cross(omega_nb_v, self.lever)[:, 0]

    def apply(self, t: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Measured speed (n,) at ``t`` from the true mean speed over each interval."""
        spec = self.spec
        if spec.slip_per_mps2 != 0.0 and t.shape[0]:
            prev = speed[0] if self.last_speed is None else self.last_speed
            acc = np.diff(np.concatenate([[prev], speed])) * spec.rate_hz
            self.last_speed = float(speed[-1])
            speed = speed * (1.0 + spec.slip_per_mps2 * acc)
        n = t.shape[0]
        w = self.rngs["noise"].standard_normal(n)
        u = np.asarray(self.rngs["slip"].random(n))
        zs = np.asarray(self.rngs["slip"].standard_normal(n))
        slip = np.zeros(n)
        for sw in self.slips:
            slip[(t >= sw.t0_s) & (t <= sw.t1_s)] += sw.slip
        p = spec.slip_rate_per_h / 3600.0 / spec.rate_hz
        for i in range(n):
            if t[i] <= self.slip_until:
                slip[i] += self.slip_value
            elif p > 0.0 and u[i] < p:
                self.slip_until = float(t[i]) + spec.slip_duration_s
                self.slip_value = float(zs[i] * spec.slip_std)
                slip[i] += self.slip_value
                self.events.append(
                    {
                        "type": "odometer_slip",
                        "t0_s": float(t[i]),
                        "t1_s": float(self.slip_until),
                        "slip": self.slip_value,
                        "random": True,
                    }
                )
        moving = np.abs(speed) > 1e-3
        meas = speed * (1.0 + self.scale_error) * (1.0 + slip) + np.where(
            moving, w * spec.speed_std_mps, 0.0
        )
        out, self.resid = _quantise(meas[:, None], np.array([spec.quant_mps]), self.resid)
        return out[:, 0]


class MagnetometerSimulator:
    """Body-frame magnetic field from the Earth field model, iron and noise."""

    terms = _MAG_TERMS

    def __init__(self, spec: MagnetometerSpec, rngs: dict[str, np.random.Generator]) -> None:
        self.spec = spec
        self.si = spec.si()
        self.rngs = rngs
        self.field_n = self.si.field_n_uT
        self.hard = self.si.hard_iron_uT
        self.soft = self.si.soft_iron
        self.declination_error_deg = spec.declination_error_deg
        drawn = (
            np.any(vec3(spec.hard_iron_std_uT) > 0)
            or spec.soft_iron_std > 0
            or spec.declination_error_std_deg > 0
        )
        if drawn:  # residual errors the user does not know, one draw per seed
            z = rngs["iron"].standard_normal(13)
            self.hard = self.hard + z[:3] * vec3(spec.hard_iron_std_uT)
            self.soft = self.soft + z[3:12].reshape(3, 3) * spec.soft_iron_std
            self.declination_error_deg += float(z[12]) * spec.declination_error_std_deg
        if self.declination_error_deg != 0.0:
            true = spec.model_copy(
                update={"declination_deg": spec.declination_deg + self.declination_error_deg}
            )
            self.field_n = true.field_n()

    def apply(self, rpy: np.ndarray) -> np.ndarray:
        """Measured field (n, 3) [uT] for attitudes ``rpy`` (n, 3)."""
        n = rpy.shape[0]
        w = self.rngs["noise"].standard_normal((n, 3))
        m_b = np.einsum("nji,j->ni", dcm_from_euler(rpy), self.field_n)
        return m_b @ self.soft.T + self.hard + w * self.si.noise_uT


# ---- the drive ---------------------------------------------------------------------------------
@dataclass
class SimBlock:
    """One block of every stream (StreamData each; ``reference`` includes t = 0 in the first)."""

    imu: StreamData
    gps: StreamData
    odometer: StreamData
    magnetometer: StreamData
    reference: StreamData


@dataclass
class SimResult:
    """A simulated drive in memory.

    Attributes
    ----------
    imu, gps, odometer, magnetometer, reference : StreamData
        Canonical columns (:class:`fusionkit.plugin.StreamData`); ``reference`` has a row at
        ``t = 0`` (the initial state) and one per IMU sample.
    events : list of dict
        Every injected event and the realised constant sensor errors (JSON-able).
    scenario : Scenario
    sensors : SensorsSpec
        The resolved specs used.
    seed : int
    truth_increments : dict
        ``dt`` (N,), ``dtheta_b``, ``dvel_b`` (N, 3): the error-free IMU increments.
    """

    imu: StreamData
    gps: StreamData
    odometer: StreamData
    magnetometer: StreamData
    reference: StreamData
    events: list[dict[str, Any]]
    scenario: Scenario
    sensors: SensorsSpec
    seed: int
    truth_increments: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def streams(self) -> dict[str, StreamData]:
        """``{stream name: StreamData}`` as the pipeline's inputs."""
        return {
            "imu": self.imu,
            "gps": self.gps,
            "odometer": self.odometer,
            "magnetometer": self.magnetometer,
            "reference": self.reference,
        }

    def initial_nav(self) -> np.ndarray:
        """True navigation state (10,) at t = 0."""
        from fusionkit.nav.attitude import quat_from_euler

        ref = self.reference.columns
        return np.concatenate(
            [
                [ref["lat_rad"][0], ref["lon_rad"][0], ref["h_m"][0]],
                ref["vel_n_mps"][0],
                quat_from_euler(ref["rpy_rad"][0]),
            ]
        )


def _ratio(imu_rate: float, rate: float, where: str) -> int:
    m = imu_rate / rate
    mi = int(round(m))
    if mi < 1 or abs(m - mi) > 1e-9 * m:
        raise InputError(
            f"{where}: {rate:g} Hz, expected a rate that divides the IMU rate "
            f"({imu_rate:g} Hz) a whole number of times"
        )
    return mi


class DriveSimulator:
    """Generates a drive block by block (constant memory).

    Parameters
    ----------
    scenario : Scenario
    sensors : SensorsSpec
    seed : int
    source : str
        Name for messages (the scenario file).
    """

    def __init__(
        self, scenario: Scenario, sensors: SensorsSpec, seed: int, source: str = "<scenario>"
    ) -> None:
        self.scenario = scenario
        self.sensors = sensors
        self.seed = int(seed)
        self.source = source
        imu_rate = sensors.imu.rate_hz
        self.m_gps = _ratio(imu_rate, sensors.gps.rate_hz, f"{source}: sensors.gps.rate_hz")
        self.m_odo = _ratio(
            imu_rate, sensors.odometer.rate_hz, f"{source}: sensors.odometer.rate_hz"
        )
        self.m_mag = _ratio(
            imu_rate, sensors.magnetometer.rate_hz, f"{source}: sensors.magnetometer.rate_hz"
        )
        self.lcm = math.lcm(self.m_gps, self.m_odo, self.m_mag)
        self.traj, self._whole = trajectory_for(scenario, imu_rate)
        self.imu = ImuCorruptor(
            sensors.imu, streams_for(self.seed, "imu", _IMU_TERMS), 1.0 / imu_rate
        )
        self.gps = GpsSimulator(sensors.gps, scenario, streams_for(self.seed, "gps", _GPS_TERMS))
        self.odo = OdometerSimulator(
            sensors.odometer, scenario, streams_for(self.seed, "odometer", _ODO_TERMS)
        )
        self.mag = MagnetometerSimulator(
            sensors.magnetometer, streams_for(self.seed, "magnetometer", _MAG_TERMS)
        )
        self.counts: dict[str, int] = {k: 0 for k in FILE_NAMES}

    # -- events --
    def scripted_events(self) -> list[dict[str, Any]]:
        """Events written in the scenario (JSON-able), in a fixed order."""
        ev = self.scenario.events
        out: list[dict[str, Any]] = []
        for t0, t1 in ev.gps.outages:
            out.append({"type": "gps_outage", "t0_s": t0, "t1_s": t1})
        for w in ev.gps.reduced_sats:
            out.append({"type": "gps_reduced_sats", "t0_s": w.t0_s, "t1_s": w.t1_s, "sats": w.sats})
        for j in ev.gps.jumps:
            out.append(
                {
                    "type": "gps_jump",
                    "t0_s": j.t0_s,
                    "t1_s": j.t1_s,
                    "offset_m": vec3(j.offset_m).tolist(),
                }
            )
        for o in ev.gps.outliers:
            out.append({"type": "gps_outlier", "t_s": o.t_s, "offset_m": vec3(o.offset_m).tolist()})
        for m in ev.gps.multipath:
            out.append({"type": "gps_multipath", "t0_s": m.t0_s, "t1_s": m.t1_s, "scale": m.scale})
        for s in ev.odometer.slips:
            out.append({"type": "odometer_slip", "t0_s": s.t0_s, "t1_s": s.t1_s, "slip": s.slip})
        if self.sensors.gps.latency_s:
            out.append({"type": "gps_latency", "latency_s": self.sensors.gps.latency_s})
        return out

    def events(self) -> list[dict[str, Any]]:
        """Scripted events, realised constant errors, then random events as they occurred."""
        return [
            *self.scripted_events(),
            self.imu.realised(),
            {"type": "odometer_errors", "scale_error": self.odo.scale_error},
            {
                "type": "magnetometer_model",
                "field_n_uT": self.mag.field_n.tolist(),
                "hard_iron_uT": self.mag.hard.tolist(),
                "soft_iron": self.mag.soft.tolist(),
                **(
                    {"declination_error_deg": self.mag.declination_error_deg}
                    if self.mag.declination_error_deg != 0.0
                    else {}
                ),
            },
            *self.gps.events,
            *self.odo.events,
            *self.imu.events,
            *(
                [{"type": "imu_saturation", "samples": self.imu.saturated}]
                if self.imu.saturated
                else []
            ),
        ]

    # -- blocks --
    def _traj_blocks(self, block_samples: int) -> Iterator[TrajBlock]:
        if self._whole is not None and block_samples >= self.traj.n_samples:
            yield self._whole
            return
        if self._whole is not None:
            w = self._whole
            for k0 in range(0, w.n, block_samples):
                k1 = min(k0 + block_samples, w.n)
                yield TrajBlock(
                    k0,
                    w.t[k0 : k1 + 1],
                    w.lat[k0 : k1 + 1],
                    w.lon[k0 : k1 + 1],
                    w.h[k0 : k1 + 1],
                    w.vel_n[k0 : k1 + 1],
                    w.rpy[k0 : k1 + 1],
                    w.speed[k0 : k1 + 1],
                    w.dt[k0:k1],
                    w.dtheta_b[k0:k1],
                    w.dvel_b[k0:k1],
                    w.dist_m[k0:k1],
                )
            return
        yield from self.traj.blocks(block_samples)

    def blocks(self, block_s: float = 600.0) -> Iterator[SimBlock]:
        """The drive as consecutive :class:`SimBlock` of about ``block_s`` seconds."""
        rate = self.traj.rate_hz
        bs = max(self.lcm, int(round(block_s * rate / self.lcm)) * self.lcm)
        for blk in self._traj_blocks(bs):
            yield self._sim_block(blk)

    def _sim_block(self, blk: TrajBlock) -> SimBlock:
        rate = self.traj.rate_hz
        first = blk.k0 == 0
        t = blk.t[1:]
        w_true = blk.dtheta_b / blk.dt[:, None]
        f_true = blk.dvel_b / blk.dt[:, None]
        g, a = self.imu.apply(
            blk.dt, w_true, f_true, blk.speed[1:] if self.imu.vib_on else None
        )
        t_imu = t
        if self.sensors.imu.dropout_rate_per_h > 0.0:
            keep_imu = self.imu.dropouts(t)
            t_imu, g, a = t[keep_imu], g[keep_imu], a[keep_imu]
        imu = StreamData(
            "imu", t_imu, {"gyro_radps": g, "acc_mps2": a}, source="simulated", meta={"rate_hz": rate}
        )
        # the reference attitude is the IMU's (what the filter estimates)
        rpy_imu = self.imu.imu_attitude(blk.rpy)
        # reference rows: t0 only in the first block
        sl = slice(0 if first else 1, None)
        ref = StreamData(
            "reference",
            blk.t[sl].copy(),
            {
                "lat_rad": blk.lat[sl],
                "lon_rad": blk.lon[sl],
                "h_m": blk.h[sl],
                "vel_n_mps": blk.vel_n[sl],
                "rpy_rad": rpy_imu[sl],
            },
            source="simulated",
        )
        # GPS epochs: k multiple of m_gps in [k0 (first block only), k1]
        k_lo = blk.k0 if first else blk.k0 + 1
        k1 = blk.k0 + blk.n
        kg = np.arange(-(-k_lo // self.m_gps) * self.m_gps, k1 + 1, self.m_gps)
        tg = kg / rate
        truth = self.traj.truth_at(tg - self.sensors.gps.latency_s, blk)
        cols = self.gps.apply(tg, truth)
        keep = cols.pop("keep")
        tg_keep = cols.pop("t")[keep]
        gps_cols = {k: v[keep] for k, v in cols.items()}
        gps_cols["quality"] = np.zeros(tg_keep.shape[0])
        gps = StreamData(
            "gps",
            tg_keep,
            gps_cols,
            source="simulated",
            meta={"report_std": self.sensors.gps.report_std},
        )
        # odometer: mean speed over each group of m_odo samples ending at multiples of m_odo
        m = self.m_odo
        ko = np.arange(-(-(blk.k0 + 1) // m) * m, k1 + 1, m)
        idx_end = ko - blk.k0  # row index in the block
        csum = np.concatenate([[0.0], np.cumsum(blk.dist_m)])
        tsum = blk.t
        dist = csum[idx_end] - csum[idx_end - m]
        span = tsum[idx_end] - tsum[idx_end - m]
        to = ko / rate
        speed_odo = dist / span
        if np.any(self.odo.lever != 0.0):
            # the wheel's speed differs from the IMU's by x . (omega_nb x lever), omega_nb from
            # the attitude change over each odometer interval (vehicle frame)
            speed_odo = speed_odo + self.odo.lever_speed(
                _omega_over(blk.rpy[idx_end - m], blk.rpy[idx_end], span)
            )
        odo = StreamData(
            "odometer", to, {"speed_mps": self.odo.apply(to, speed_odo)}, source="simulated"
        )
        # magnetometer: instantaneous at multiples of m_mag
        km = np.arange(-(-k_lo // self.m_mag) * self.m_mag, k1 + 1, self.m_mag)
        tm = km / rate
        mag = StreamData(
            "magnetometer", tm, {"mag_uT": self.mag.apply(rpy_imu[km - blk.k0])}, source="simulated"
        )
        for name, sd in (
            ("imu", imu),
            ("gps", gps),
            ("odometer", odo),
            ("magnetometer", mag),
            ("reference", ref),
        ):
            self.counts[name] += len(sd)
        return SimBlock(imu, gps, odo, mag, ref)


def _omega_over(rpy0: np.ndarray, rpy1: np.ndarray, span: np.ndarray) -> np.ndarray:
    """Mean body rate (n, 3) [rad/s] that turns attitude ``rpy0`` into ``rpy1`` over ``span``."""
    from fusionkit.nav.attitude import rotvec_from_dcm

    d = np.einsum("nji,njk->nik", dcm_from_euler(rpy0), dcm_from_euler(rpy1))
    return np.asarray(rotvec_from_dcm(d)) / span[:, None]


def _resolve(
    scenario: Scenario | Path | str,
    sensors: SensorsSpec | None,
    seed: int | None,
) -> tuple[Scenario, SensorsSpec, int, str]:
    if isinstance(scenario, (str, Path)):
        source = str(scenario)
        scenario = load_scenario(scenario)
    else:
        source = scenario.name or "<scenario>"
        validate_scenario(scenario, source)
    sens = scenario.sensors if sensors is None else sensors
    s = seed if seed is not None else (scenario.seed if scenario.seed is not None else 0)
    return scenario, sens, int(s), source


def simulate_drive(
    scenario: Scenario | Path | str, sensors: SensorsSpec | None = None, seed: int | None = None
) -> SimResult:
    """Simulate a whole drive in memory.

    Parameters
    ----------
    scenario : Scenario, or the path of a scenario YAML
    sensors : SensorsSpec, optional
        Default: the scenario's own ``sensors`` section.
    seed : int, optional
        Default: the scenario's ``seed``, else 0. Only sensor errors depend on it.

    Returns
    -------
    SimResult
    """
    sc, sens, s, source = _resolve(scenario, sensors, seed)
    sim = DriveSimulator(sc, sens, s, source)
    blocks = list(sim.blocks(block_s=max(600.0, sim.traj.duration_s + 1.0)))
    parts = {k: StreamData.concat([getattr(b, k) for b in blocks]) for k in FILE_NAMES}
    tw = sim._whole
    incr = {}
    if tw is not None:
        incr = {"dt": tw.dt, "dtheta_b": tw.dtheta_b, "dvel_b": tw.dvel_b}
    return SimResult(
        parts["imu"],
        parts["gps"],
        parts["odometer"],
        parts["magnetometer"],
        parts["reference"],
        sim.events(),
        sc,
        sens,
        s,
        incr,
    )


def simulate_from_config(
    scenario_path: Path | str,
    sensors: SensorsSpec | None,
    seed: int | None,
    duration_s: float | None = None,
    overrides: list[str] | None = None,
) -> SimResult:
    """The run config's ``inputs.simulate``: simulate a scenario file in memory.

    Parameters
    ----------
    scenario_path : path of the scenario YAML
    sensors : SensorsSpec or None
        The run config's ``sensors`` section: the truth the simulator corrupts with (so
        the filter and the simulator share one spec). ``None``, or a section the config
        left out entirely (no field set), means the scenario's own ``sensors``.
    seed : int or None
        Default: the scenario's ``seed``, else 0.
    duration_s : float, optional
        Stop the drive there (``stop_s``); longer than the scenario repeats its segments.
    overrides : list of str, optional
        ``--set`` pairs applied to the scenario file.
    """
    sc = load_scenario(scenario_path, overrides)
    if duration_s is not None:
        sc = sc.model_copy(update={"stop_s": float(duration_s)})
        validate_scenario(sc, str(scenario_path))
    sens = sensors if (sensors is not None and sensors.model_fields_set) else None
    return simulate_drive(sc, sens, seed)


# ---- files --------------------------------------------------------------------------------------
def _rows(stream: str, sd: StreamData, report_std: bool = False) -> tuple[str, np.ndarray]:
    c = sd.columns
    if stream == "imu":
        arr = np.column_stack([sd.t, c["gyro_radps"], c["acc_mps2"]])
        return _FMT["imu"], arr
    if stream == "gps":
        cols = [
            sd.t,
            np.degrees(c["lat_rad"]),
            np.degrees(c["lon_rad"]),
            c["h_m"],
            c["vel_n_mps"],
            c["sats"],
            c["pdop"],
        ]
        if report_std:
            cols += [c["pos_std_m"], c["vel_std_mps"][:, 0]]
            return _FMT["gps_std"], np.column_stack(cols)
        return _FMT["gps"], np.column_stack(cols)
    if stream == "odometer":
        return _FMT["odometer"], np.column_stack([sd.t, c["speed_mps"]])
    if stream == "magnetometer":
        return _FMT["magnetometer"], np.column_stack([sd.t, c["mag_uT"]])
    yaw = (np.degrees(c["rpy_rad"]) + 180.0) % 360.0 - 180.0
    rpy = np.column_stack([np.degrees(c["rpy_rad"][:, :2]), yaw[:, 2]])
    return _FMT["reference"], np.column_stack(
        [sd.t, np.degrees(c["lat_rad"]), np.degrees(c["lon_rad"]), c["h_m"], c["vel_n_mps"], rpy]
    )


def _write_rows(fh: TextIO, fmt: str, arr: np.ndarray) -> None:
    if arr.shape[0] == 0:
        return
    arr = arr + 0.0  # no "-0.000000"
    chunk = 20000
    for i in range(0, arr.shape[0], chunk):
        fh.write("\n".join(fmt % tuple(row) for row in arr[i : i + chunk].tolist()))
        fh.write("\n")


class _Writer:
    def __init__(self, out_dir: Path, report_std: bool) -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        self.report_std = report_std
        self.fh: dict[str, TextIO] = {}
        for stream, name in FILE_NAMES.items():
            fh = open(out_dir / name, "w", encoding="ascii", newline="\n")  # noqa: SIM115
            key = "gps_std" if (stream == "gps" and report_std) else stream
            fh.write(HEADERS[key] + "\n")
            self.fh[stream] = fh

    def write(self, stream: str, sd: StreamData) -> None:
        fmt, arr = _rows(stream, sd, self.report_std)
        _write_rows(self.fh[stream], fmt, arr)

    def close(self) -> None:
        for fh in self.fh.values():
            fh.close()


def _scenario_json(
    sc: Scenario,
    sens: SensorsSpec,
    seed: int,
    events: list[dict[str, Any]],
    counts: dict[str, int],
    source: str,
) -> str:
    doc = {
        "fusionkit_version": __version__,
        "scenario_file": Path(source).name,
        "seed": seed,
        "duration_s": sc.duration_s,
        "scenario": sc.model_dump(mode="json", exclude={"sensors"}),
        "sensors": sens.model_dump(mode="json"),
        "files": {FILE_NAMES[k]: counts[k] for k in FILE_NAMES},
        "events": events,
    }
    return json.dumps(doc, indent=2, sort_keys=True, allow_nan=True) + "\n"


def write_drive(result: SimResult, out_dir: Path | str) -> dict[str, Path]:
    """Write a :class:`SimResult` as native CSV files plus ``scenario.json``.

    Returns ``{stream: path}`` (and ``"scenario": path``).
    """
    out = Path(out_dir)
    w = _Writer(out, result.sensors.gps.report_std)
    try:
        for stream, sd in result.streams.items():
            w.write(stream, sd)
    finally:
        w.close()
    counts = {k: len(v) for k, v in result.streams.items()}
    (out / "scenario.json").write_text(
        _scenario_json(
            result.scenario,
            result.sensors,
            result.seed,
            result.events,
            counts,
            result.scenario.name or "scenario",
        ),
        encoding="ascii",
    )
    paths = {k: out / v for k, v in FILE_NAMES.items()}
    paths["scenario"] = out / "scenario.json"
    return paths


def write_streaming(
    scenario: Scenario | Path | str,
    out_dir: Path | str,
    sensors: SensorsSpec | None = None,
    seed: int | None = None,
    block_s: float = 600.0,
    source: str | None = None,
) -> dict[str, int]:
    """Simulate and write block by block in constant memory (the 24-hour soak drive).

    Byte-identical to :func:`write_drive` of :func:`simulate_drive` for the same inputs.
    Returns the row count per stream.
    """
    sc, sens, s, src = _resolve(scenario, sensors, seed)
    sim = DriveSimulator(sc, sens, s, source or src)
    out = Path(out_dir)
    w = _Writer(out, sens.gps.report_std)
    try:
        for b in sim.blocks(block_s):
            for stream in FILE_NAMES:
                w.write(stream, getattr(b, stream))
    finally:
        w.close()
    name = source or (
        str(scenario) if isinstance(scenario, (str, Path)) else (sc.name or "scenario")
    )
    (out / "scenario.json").write_text(
        _scenario_json(sc, sens, s, sim.events(), sim.counts, name), encoding="ascii"
    )
    return dict(sim.counts)


def cmd_simulate(scenario_path: Path, out_dir: Path, seed: int | None, overrides: list[str]) -> int:
    """``fusionkit simulate SCENARIO --out DIR [--seed N] [--set ...]``; returns the exit code.

    ``--set`` paths are scenario paths (``--set sensors.imu.arw_deg_per_sqrt_h=0.5``,
    ``--set seed=3``); ``--seed`` wins over the scenario's ``seed``.
    """
    t0 = time.perf_counter()
    sc = load_scenario(scenario_path, list(overrides or []))
    s = seed if seed is not None else (sc.seed if sc.seed is not None else 0)
    counts = write_streaming(sc, out_dir, seed=int(s), source=str(scenario_path))
    dt = time.perf_counter() - t0
    print(
        f"simulated {sc.duration_s:g} s of '{sc.name or Path(scenario_path).stem}' (seed {s}): "
        f"{counts['imu']} IMU, {counts['gps']} GPS, {counts['odometer']} odometer, "
        f"{counts['magnetometer']} magnetometer rows -> {out_dir} ({dt:.1f} s)"
    )
    return 0
