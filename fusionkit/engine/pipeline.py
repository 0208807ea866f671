"""Config -> assembled pipeline -> readers -> alignment -> navigation loop -> outputs and metrics.

:func:`assemble` is a pure function of the validated config and the registry;
:func:`load_inputs` reads (or simulates) the streams; :class:`Navigator` runs the
paper's regimes (Fig. 2): INIT -> COARSE -> FINE -> NAV <-> PRED, streaming the
IMU in blocks; :func:`run_loaded` writes ``trajectory.csv``, ``report.json``,
``resolved.yaml`` and ``provenance.json`` (and ``states.csv``, ``events.csv``,
``gains.csv``) in a run directory.

The loop works per filter epoch (every aiding epoch and at least
``filter.propagation_hz``), never per IMU sample in Python: the mechanization
plugin propagates each block of samples in one call.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit import __version__
from fusionkit._jit import kalman as _kk
from fusionkit._jit import navigator as _nk
from fusionkit.errors import InputError
from fusionkit.io.csvio import TRAJECTORY_COLUMNS
from fusionkit.io.jsonio import jsonable
from fusionkit.io.textout import format_fixed
from fusionkit.nav.kalman import chi2_threshold
from fusionkit.plugin import (
    AidingSource,
    Alignment,
    BuildContext,
    DampingPolicy,
    EpochInfo,
    ErrorModel,
    ImuModel,
    Mechanization,
    StreamData,
)

__all__ = [
    "MODES",
    "Assembled",
    "assemble",
    "load_inputs",
    "Navigator",
    "run_config",
    "run_data",
    "run_loaded",
    "summary_lines",
]

#: Two times closer than this [s] are the same instant (IMU and GPS stamps carry rounding).
_T_TOL = 1e-6

#: Regimes, in order; trajectory.csv's ``mode`` column holds these names.
MODES = ("INIT", "COARSE", "FINE", "NAV", "PRED")
_INIT, _COARSE, _FINE, _NAV, _PRED = range(5)


# --- assembly ------------------------------------------------------------------------------------
@dataclass
class Assembled:
    """The components a config names, built and ready (no data read yet)."""

    config: Any
    registry: Any
    ctx: BuildContext
    imu_model: ImuModel
    mechanization: Mechanization
    error_model: ErrorModel
    damping: DampingPolicy
    alignment: Alignment
    aiding: dict[str, AidingSource]


def _options_for(config: Any, stream: str) -> dict[str, Any]:
    entry = getattr(config.inputs, stream, None) if stream else None
    opts: dict[str, Any] = {
        "min_sats": config.filter.min_sats,
        "max_pdop": config.filter.max_pdop,
        "outages": [tuple(w) for w in config.outages],
    }
    if entry is not None:
        opts["lever_arm_m"] = tuple(entry.lever_arm_m)
    if stream == "magnetometer":
        opts["declination_deg"] = declination_deg(config)
    return opts


def assemble(config: Any, registry: Any, base_dir: Path) -> Assembled:
    """Build every component of the pipeline from the validated config (pure, no I/O)."""
    pipe = config.pipeline

    def build(slot: str, entry: Any, stream: str = "") -> Any:
        ctx = BuildContext(config.sensors, base_dir, config.seed, _options_for(config, stream))
        return registry.build(slot, entry.name, entry.params, ctx)

    aiding = {}
    for key, entry in pipe.aiding.items():
        cls_stream = getattr(registry.get("aiding", entry.name).factory, "stream", "")
        aiding[key] = build("aiding", entry, cls_stream)
    ctx = BuildContext(config.sensors, base_dir, config.seed, _options_for(config, ""))
    return Assembled(
        config,
        registry,
        ctx,
        build("imu_model", pipe.imu_model, "imu"),
        build("mechanization", pipe.mechanization, "imu"),
        build("error_model", pipe.error_model),
        build("damping", pipe.damping),
        build("alignment", pipe.alignment),
        aiding,
    )


# --- inputs ----------------------------------------------------------------------------------------
@dataclass
class Inputs:
    """The streams of a run: the IMU as a block iterator, the rest whole."""

    imu_blocks: Iterable[StreamData]
    streams: dict[str, StreamData]
    files: dict[str, str] = field(default_factory=dict)
    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)


def _mounting_rotation(rpy_deg: Any) -> np.ndarray | None:
    if not rpy_deg:
        return None
    from fusionkit.nav.attitude import dcm_from_euler

    seq = rpy_deg if isinstance(rpy_deg[0], (list, tuple)) else [rpy_deg]
    R = np.eye(3)
    for rpy in seq:
        R = dcm_from_euler(np.radians(np.asarray(rpy, float))) @ R
    return R


def _adjust(data: StreamData, entry: Any) -> StreamData:
    """Apply the stream options every reader shares: time offset and mounting rotation."""
    if entry is None:
        return data
    if entry.time_offset_s:
        data.t = data.t + entry.time_offset_s
    R = _mounting_rotation(entry.mounting_rpy_deg)
    if R is not None:
        for key in ("gyro_radps", "acc_mps2", "mag_uT"):
            if key in data.columns:
                data.columns[key] = data.columns[key] @ R.T
    return data


def _reader(registry: Any, entry: Any, ctx: BuildContext) -> Any:
    common = {"path", "format", "mounting_rpy_deg", "lever_arm_m", "time_offset_s", "declination_deg"}
    spec = registry.get("reader", entry.format)
    params = spec.params(**{k: getattr(entry, k) for k in spec.params.model_fields if k not in common})
    return spec.factory(params, ctx)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_inputs(asm: Assembled, block_rows: int = 1 << 16) -> Inputs:
    """Read every configured stream (or simulate them in memory)."""
    cfg = asm.config
    if cfg.inputs.simulate is not None:
        from fusionkit.sim.simulate import simulate_from_config

        simcfg = cfg.inputs.simulate
        seed = simcfg.seed if simcfg.seed is not None else cfg.seed
        sim = simulate_from_config(
            Path(simcfg.scenario), cfg.sensors, seed, simcfg.duration_s, list(simcfg.set)
        )
        sim_streams = {k: v for k, v in sim.streams.items() if k != "imu"}
        imu = sim.streams["imu"]
        sim_files = {"scenario": _sha256(Path(cfg.inputs.simulate.scenario))}
        return Inputs(_blocks(imu, block_rows), sim_streams, sim_files, {}, list(sim.events))
    streams: dict[str, StreamData] = {}
    files: dict[str, str] = {}
    counts: dict[str, dict[str, int]] = {}
    imu_entry = cfg.inputs.imu
    for stream in ("gps", "odometer", "magnetometer", "reference"):
        entry = getattr(cfg.inputs, stream, None)
        if entry is None:
            continue
        reader = _reader(asm.registry, entry, asm.ctx)
        if stream == "reference":
            # a truth file can be as long as the IMU's: read in blocks, keep 10 Hz (metrics' rate)
            data = _adjust(_thinned(reader.iter_blocks(Path(entry.path), stream, block_rows), 10.0), entry)
        else:
            data = _adjust(reader.read(Path(entry.path), stream), entry)
        streams[stream] = data
        files[stream] = _sha256(Path(entry.path))
        if data.counts:
            counts[stream] = dict(data.counts)
    reader = _reader(asm.registry, imu_entry, asm.ctx)
    files["imu"] = _sha256(Path(imu_entry.path))

    def imu_iter() -> Iterator[StreamData]:
        for block in reader.iter_blocks(Path(imu_entry.path), "imu", block_rows):
            if block.counts:
                c = counts.setdefault("imu", {})
                for k, v in block.counts.items():
                    c[k] = c.get(k, 0) + v
            yield _adjust(block, imu_entry)

    return Inputs(imu_iter(), streams, files, counts)


def first_in_bin(t: np.ndarray, rate_hz: float, last_bin: float) -> tuple[np.ndarray, float]:
    """Keep the first sample of each 1/rate_hz bin of ``t`` (N,), continuing a stream whose previous
    block ended in bin ``last_bin``; returns the mask and the last bin of this block."""
    bins = np.floor(t * rate_hz + 1e-9)
    return bins != np.concatenate(([last_bin], bins[:-1])), float(bins[-1])


def _thinned(blocks: Iterable[StreamData], rate_hz: float) -> StreamData:
    """Concatenate blocks keeping at most one row per 1/rate_hz bin (the first of each)."""
    parts = []
    last = -math.inf
    for block in blocks:
        if len(block) == 0:
            continue
        keep, last = first_in_bin(block.t, rate_hz, last)
        parts.append(block.select(keep))
    if not parts:
        raise InputError("inputs.reference: no samples")
    return StreamData.concat(parts)


def _blocks(data: StreamData, rows: int) -> Iterator[StreamData]:
    for i in range(0, len(data), rows):
        sl = slice(i, i + rows)
        yield StreamData(data.stream, data.t[sl], {k: v[sl] for k, v in data.columns.items()}, data.source)


def declination_deg(cfg: Any) -> float:
    """Magnetic declination: the magnetometer file's option, or the simulated sensor's spec."""
    if cfg.inputs.magnetometer is not None:
        return float(cfg.inputs.magnetometer.declination_deg)
    if cfg.inputs.simulate is not None:
        return float(cfg.sensors.magnetometer.declination_deg)
    return 0.0


def withheld_mask(t: np.ndarray, windows: list[tuple[float, float]]) -> np.ndarray:
    """True where ``t0 <= t <= t1`` for some outage window."""
    mask = np.zeros(t.shape, bool)
    for t0, t1 in windows:
        mask |= (t >= t0) & (t <= t1)
    return mask


# --- the navigator ---------------------------------------------------------------------------------
class _Output:
    """Writes trajectory.csv (and friends) in blocks; keeps a thinned copy for metrics."""

    def __init__(
        self,
        out_dir: Path | None,
        cfg: Any,
        metrics_rate_hz: float | None = 10.0,
        windows: list[tuple[float, float]] | None = None,
    ):
        self.out_dir = out_dir
        self.rate = cfg.output.rate_hz
        self.metrics_rate = metrics_rate_hz
        self.keep: list[np.ndarray] = []
        self.keep_mode: list[np.ndarray] = []
        self.fh = None
        self.rows = 0
        self._last_bin = -math.inf
        self._last_mbin = -math.inf
        # the metrics copy: metrics_rate_hz inside the outage windows (+-5 s), 1 Hz elsewhere
        self.windows = [(a - 5.0, b + 5.0) for a, b in (windows or [])]
        self._last_slow = -math.inf
        if out_dir is not None:
            self.fh = open(out_dir / "trajectory.csv", "wb")
            self.fh.write((",".join(TRAJECTORY_COLUMNS) + "\n").encode("ascii"))

    def _thin(self, t: np.ndarray, rate: float | None, last: float) -> tuple[np.ndarray, float]:
        if rate is None or len(t) == 0:
            return np.ones(len(t), bool), last
        return first_in_bin(t, rate, last)

    def write(self, t: np.ndarray, nav: np.ndarray, mode: np.ndarray) -> None:
        from fusionkit.nav.attitude import euler_from_quat

        if len(t) == 0:
            return
        if self.metrics_rate is not None:
            mm, self._last_mbin = self._thin(t, self.metrics_rate, self._last_mbin)
            slow, self._last_slow = self._thin(t, min(1.0, self.metrics_rate), self._last_slow)
            if self.metrics_rate > 1.0:
                mm &= slow | withheld_mask(t, self.windows)
            self.keep.append(np.column_stack([t[mm], nav[mm]]))
            self.keep_mode.append(mode[mm])
        if self.fh is None:
            return
        m, self._last_bin = self._thin(t, self.rate, self._last_bin)
        if not m.any():
            return
        sel = nav[m]
        rpy = np.degrees(euler_from_quat(sel[:, 6:10]))
        yaw = (rpy[:, 2] + 180.0) % 360.0 - 180.0
        table = np.column_stack(
            [t[m], np.degrees(sel[:, 0]), np.degrees(sel[:, 1]), sel[:, 2], sel[:, 3:6], rpy[:, :2], yaw]
        )
        self.fh.write(format_fixed(table, _DECIMALS, mode[m], MODES))
        self.rows += int(m.sum())

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None

    def trajectory(self) -> dict[str, np.ndarray]:
        from fusionkit.nav.attitude import euler_from_quat

        rows = np.concatenate(self.keep) if self.keep else np.zeros((0, 11))
        modes = np.concatenate(self.keep_mode) if self.keep_mode else np.zeros(0, np.int8)
        return {
            "t": rows[:, 0],
            "lat_rad": rows[:, 1],
            "lon_rad": rows[:, 2],
            "h_m": rows[:, 3],
            "vel_n_mps": rows[:, 4:7],
            "rpy_rad": euler_from_quat(rows[:, 7:11]) if len(rows) else np.zeros((0, 3)),
            "mode": np.asarray(MODES, dtype=object)[modes.astype(int)] if len(modes) else np.zeros(0, object),
        }


#: Decimals of trajectory.csv's numeric columns (t 1 ms, lat/lon 1e-9 deg ~ 0.1 mm, h 1 mm, v 0.1 mm/s,
#: angles 1e-4 deg), written by the compiled fixed-point formatter (byte-identical to ``'%.*f'``).
_DECIMALS = (3, 9, 9, 3, 4, 4, 4, 4, 4, 4)


class Navigator:
    """The regimes of Fig. 2 over a streamed IMU.

    Parameters
    ----------
    asm : Assembled
    inputs : Inputs
    windows : list of (t0, t1)
        GPS outages (withheld fixes).
    out : _Output
    """

    def __init__(
        self,
        asm: Assembled,
        inputs: Inputs,
        windows: list[tuple[float, float]],
        out: _Output,
        out_dir: Path | None = None,
    ):
        self.asm = asm
        self.cfg = asm.config
        self.inputs = inputs
        self.windows = windows
        self.out = out
        self.out_dir = out_dir
        self.model = asm.error_model
        self.n = self.model.n_states
        self.noise = asm.imu_model.noise()
        self.counts: dict[str, Any] = {
            "gps_epochs": 0,
            "gps_used": 0,
            "gps_rejected": 0,
            "gps_withheld": 0,
            "imu_samples": 0,
            "imu_nonfinite": 0,
            "imu_gaps": 0,
            "epochs": 0,
        }
        self.rejections: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []
        self.regime_time = {m: 0.0 for m in MODES}
        self.nis: dict[str, list[float]] = {}  # per source: [n, sum, sum of squares] of Shock / dim
        self.gain_log: list[tuple[float, float, float, int]] = []
        self.states_rows: list[np.ndarray] = []
        self._states_started = False
        self.consecutive_rejects: dict[str, int] = {}
        self.gate_prob = self.cfg.filter.gate_probability
        self._thresholds: dict[int, float] = {}
        self.feedback = self.cfg.filter.feedback
        n = self.n
        self._I = np.eye(n)
        self._Z = np.zeros((n, n))
        self._G0 = np.zeros((n, 1))
        self._u0 = np.zeros(1)
        self._z0 = np.zeros(0)
        self._H0 = np.zeros((0, n))
        self._R0 = np.zeros((0, 0))
        self._pending: tuple[np.ndarray, np.ndarray] | None = None
        self._control_cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
        names = ("dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "dlat", "dlon", "dh")
        self._nav_idx = np.array([self.model.index(nm) for nm in names])
        self._iv_ne = [self.model.index("dVn"), self.model.index("dVe")]
        self._iphi = [self.model.index(n) for n in ("phiN", "phiE", "phiD")]
        self._bias: tuple[np.ndarray, np.ndarray] | None = None
        from fusionkit.nav.errormodel import Stancic15

        # the core's error models share one compiled correction; others go through their method
        self._fast_correct = (
            isinstance(self.model, Stancic15) and type(self.model).correct is Stancic15.correct
        )
        # the core models' fixed state order and body-frame sensor states allow a compiled reset
        self._body_sensor_slices: tuple[slice, slice] | None = None
        self._system = self.model.system
        if self._fast_correct and getattr(self.model, "body_frame", False):
            from fusionkit.nav.errormodel import IDX_ACC, IDX_GYRO

            if (
                type(self.model).sensor_errors is Stancic15.sensor_errors
                and type(self.model).reset_sensor_states is Stancic15.reset_sensor_states
            ):
                self._body_sensor_slices = (IDX_GYRO, IDX_ACC)
        if (
            isinstance(self.model, Stancic15)
            and type(self.model).system is Stancic15.system
            and getattr(self.model, "discretization", "") == "taylor"
        ):
            self._system = self._system_taylor
        self._buf_theta = np.empty((0, 3))
        self._buf_vel = np.empty((0, 3))
        self.stats = np.zeros(10)
        self.f_b = np.array([0.0, 0.0, -9.80665])
        self.omega_last = np.zeros(3)
        self._ctx: dict[str, Any] = {}
        self.keep_states = bool(out_dir is not None and self.cfg.output.states)
        self.keep_gains = bool(out_dir is not None and self.cfg.output.gains)
        self.gain_stats = _GainStats()
        # the standstill detector shares the ZUPT source's thresholds when there is one
        zupt: list[Any] = [getattr(s, "p", None) for s in asm.aiding.values()]
        zupt = [p for p in zupt if p is not None and hasattr(p, "gyro_threshold_radps")]
        self.zupt_gyro = float(zupt[0].gyro_threshold_radps) if zupt else 0.01
        self.zupt_acc = float(zupt[0].acc_threshold_mps2) if zupt else 0.05

    # -- helpers --
    def _threshold(self, dim: int) -> float:
        th = self._thresholds.get(dim)
        if th is None:
            th = self._thresholds[dim] = chi2_threshold(self.gate_prob, dim)
        return th

    def _event(self, t: float, kind: str, **info: Any) -> None:
        self.events.append({"t": round(float(t), 6), "event": kind, **info})

    # -- the run --
    def run(self) -> dict[str, Any]:
        cfg = self.cfg
        streams = self.inputs.streams
        gps = streams.get("gps")
        mag = streams.get("magnetometer")

        # withhold GPS in outage windows (counted), bind the aiding sources
        if gps is not None:
            self.counts["gps_epochs"] = int(len(gps))
        gps_used = gps
        self.damping_sources: list[AidingSource] = []
        self.update_sources: list[tuple[str, AidingSource]] = []
        self.pseudo_sources: list[tuple[str, AidingSource]] = []
        for key, src in self.asm.aiding.items():
            stream = type(src).stream
            data = gps_used if stream == "gps" else streams.get(stream) if stream else None
            if stream and data is None:
                raise InputError(
                    f"pipeline.aiding.{key}: needs the {stream} stream, but inputs.{stream} is not given"
                )
            src.bind(data)
            role = getattr(src, "role", "update")
            if role == "damping":
                self.damping_sources.append(src)
            elif src.epochs() is None:
                self.pseudo_sources.append((key, src))
            else:
                self.update_sources.append((key, src))
        # all aiding epochs, merged in time order
        ev_t, ev_s, ev_k = [np.zeros(0)], [np.zeros(0, int)], [np.zeros(0, int)]
        self.sources: list[tuple[str, AidingSource]] = list(self.update_sources)
        self.source_is_gps = [type(src).stream == "gps" for _, src in self.sources]
        self.source_modes = [getattr(src, "active_modes", None) for _, src in self.sources]
        for i, (_key, src) in enumerate(self.update_sources):
            t = np.asarray(src.epochs(), float)
            ev_t.append(t)
            ev_s.append(np.full(len(t), i))
            ev_k.append(np.arange(len(t)))
        self.t_gps_due = self.t_gps_applied = -math.inf
        self.gps_interval = float(np.median(np.diff(gps.t))) if gps is not None and len(gps) > 1 else 1.0
        order_t = np.concatenate(ev_t)
        order = np.argsort(order_t, kind="stable")
        self.ev_t = order_t[order]
        self.ev_s = np.concatenate(ev_s)[order]
        self.ev_k = np.concatenate(ev_k)[order]
        # GPS fixes inside an outage window are withheld: their epochs still count (PRED)
        is_gps = np.array([type(src).stream == "gps" for _, src in self.update_sources] or [False])
        self.ev_withheld = withheld_mask(self.ev_t, self.windows) & is_gps[self.ev_s]
        self.ev_ptr = 0

        blocks = iter(self.inputs.imu_blocks)
        first = next(blocks, None)
        if first is None or len(first) == 0:
            raise InputError("inputs.imu: no IMU samples")
        first = self._compensate(first)
        # one time scale across streams: an aiding stream that misses the IMU's span is a config or
        # file error (GPS time vs UTC vs a receiver counter), not something to navigate through
        from fusionkit.io.timescale import check_overlap

        spans = {"imu": (float(first.t[0]), math.inf)}
        names = {"imu": first.source or "inputs.imu"}
        for name, data in streams.items():
            if len(data):
                spans[name] = (float(data.t[0]), float(data.t[-1]))
                names[name] = data.source or f"inputs.{name}"
        check_overlap(spans, names)
        # gather the alignment window (may span several blocks)
        t_coarse, t_fine = self.asm.alignment.plan(first)
        head = [first]
        while head[-1].t[-1] < t_coarse:
            nxt = next(blocks, None)
            if nxt is None:
                break
            head.append(self._compensate(nxt))
        imu0 = StreamData.concat(head)
        in_coarse = imu0.t <= t_coarse
        if in_coarse.sum() < 2:
            raise InputError(f"{imu0.source or 'inputs.imu'}: alignment: COARSE window has no IMU samples")
        decl = math.radians(declination_deg(cfg))
        res = self.asm.alignment.coarse(imu0.select(in_coarse), gps, mag, decl)
        # the bound sources keep what they need (thinned); the raw 10 Hz streams can go (24 h drives)
        for name in ("odometer", "magnetometer"):
            self.inputs.streams.pop(name, None)
        del mag
        self.align_info = dict(res.info)
        self.heading_pending = bool(res.info.get("heading_pending", False))
        self.gyro_cal = np.asarray(res.gyro_bias_b, float).copy()
        self.acc_cal = np.asarray(res.acc_bias_b, float).copy()
        nav = np.asarray(res.nav, float).copy()
        self._event(
            res.t, "COARSE done", **{k: v for k, v in res.info.items() if isinstance(v, (int, float, str))}
        )
        # INIT / COARSE rows: the alignment result (no navigation yet)
        pre = imu0.select(in_coarse)
        modes = np.full(len(pre), _COARSE, np.int8)
        self.out.write(pre.t, np.repeat(nav[None, :], len(pre), axis=0), modes)
        self.regime_time["COARSE"] = float(pre.t[-1] - pre.t[0])
        self.counts["imu_samples"] += len(pre)
        # the filter
        spec_gps = getattr(cfg.sensors, "gps", None)
        pos_std = np.full(3, cfg.filter.init_pos_std_m)
        if spec_gps is not None and np.any(spec_gps.si().pos_std_m > 0):
            pos_std = np.maximum(spec_gps.si().pos_std_m, 0.01)
        self.x = np.zeros(self.n)
        self.P = self.model.initial_covariance(
            self.noise,
            pos_std,
            np.full(3, cfg.filter.init_vel_std_mps),
            np.asarray(res.att_std_rad, float),
            nav,
        )
        self.nav = nav
        self.t_fine = t_fine
        self.t_last = float(pre.t[-1])
        self.t_prev_sample = float(pre.t[-1])
        # aiding epochs before navigation starts (inside COARSE) measure no state of the filter:
        # skip them, else each is applied at the COARSE-end state (a moving car's fixes stacked)
        n_before = int(np.searchsorted(self.ev_t, self.t_last - _T_TOL, side="left"))
        self.counts["epochs_before_navigation"] = n_before
        self.ev_ptr = max(self.ev_ptr, n_before)
        self._pseudo_keys = {key for key, _ in self.pseudo_sources}
        self.course_min_speed = float(res.info.get("course_min_speed_mps", 3.0))
        self.mode = _FINE
        self.asm.damping.reset()
        self.asm.mechanization.reset()
        self.prop_dt = 1.0 / cfg.filter.propagation_hz
        rest = imu0.select(~in_coarse)
        for block in _chain([rest], (self._compensate(b) for b in blocks)):
            if len(block):
                self._process_block(block)
        self.out.close()
        return self._report()

    def _compensate(self, block: StreamData) -> StreamData:
        g = block.columns["gyro_radps"]
        a = block.columns["acc_mps2"]
        bad = ~(np.isfinite(g).all(axis=1) & np.isfinite(a).all(axis=1))
        if bad.any():
            self.counts["imu_nonfinite"] += int(bad.sum())
            block = block.select(~bad)
            g = block.columns["gyro_radps"]
            a = block.columns["acc_mps2"]
        g, a = self.asm.imu_model.compensate(g, a)
        block.columns["gyro_radps"], block.columns["acc_mps2"] = g, a
        return block

    def _next_epoch_time(self) -> float:
        """The next aiding epoch, or a grid epoch where aiding leaves a gap longer than 1.5 / propagation_hz.

        Events of a source that is not active in the current regime are skipped here, so
        they cost no epoch (a magnetometer used only in FINE, say)."""
        t_grid = self.t_last + self.prop_dt
        mode = MODES[self.mode]
        while self.ev_ptr < len(self.ev_t):
            active = self.source_modes[self.ev_s[self.ev_ptr]]
            if active is None or mode in active:
                break
            self.ev_ptr += 1
        if self.ev_ptr < len(self.ev_t):
            t_ev = float(self.ev_t[self.ev_ptr])
            return t_ev if t_ev <= self.t_last + 1.5 * self.prop_dt else t_grid
        return t_grid

    def _process_block(self, block: StreamData) -> None:
        t = block.t
        n = len(t)
        self.counts["imu_samples"] += n
        # increments: samples are averages over the interval ending at t
        dt = np.empty(n)
        dt[0] = t[0] - self.t_prev_sample
        dt[1:] = t[1:] - t[:-1]
        if (dt <= 0).any():
            k = int(np.argmin(dt))
            raise InputError(f"{block.source or 'inputs.imu'}: IMU time not increasing at t={t[k]:.6f}")
        nominal = float(np.median(dt))
        gaps = dt > 5 * nominal
        if gaps.any():
            self.counts["imu_gaps"] += int(gaps.sum())
            dt = np.where(gaps, nominal, dt)  # bridge a gap with one nominal step; counted
        self.t_prev_sample = float(t[-1])
        gyro = np.ascontiguousarray(block.columns["gyro_radps"], dtype=np.float64)
        acc = np.ascontiguousarray(block.columns["acc_mps2"], dtype=np.float64)
        if self._buf_theta.shape[0] < n:
            self._buf_theta = np.empty((n, 3))
            self._buf_vel = np.empty((n, 3))
        out = np.empty((n, 10))
        modes = np.empty(n, np.int8)
        i = 0
        while i < n:
            t_next = self._next_epoch_time()
            j = int(np.searchsorted(t, t_next + _T_TOL, side="right")) - 1
            if j < i:
                # the epoch falls before this sample: process it at the current state
                self._epoch(t_next, self.t_last)
                continue
            last = j >= n - 1 and t_next > t[-1] + _T_TOL
            if last:
                j = n - 1
            self._propagate(i, j + 1, dt, gyro, acc, out, modes)
            if last:
                break
            self._epoch(t_next, float(t[j]))
            i = j + 1  # rows after a correction show the corrected state from the next sample on
        self.out.write(t, out, modes)

    def _propagate(
        self,
        i0: int,
        i1: int,
        dt: np.ndarray,
        gyro: np.ndarray,
        acc: np.ndarray,
        out: np.ndarray,
        modes: np.ndarray,
    ) -> None:
        """Mechanize samples ``i0..i1-1`` in one call, with the current sensor-error estimates removed."""
        k = i1 - i0
        if self._bias is None:  # the sensor-error estimate changes only at an update
            gb, ab = self.model.sensor_errors(self.nav, self.x)
            self._bias = (self.gyro_cal + gb, self.acc_cal + ab)
        dtheta = self._buf_theta[:k]
        dvel = self._buf_vel[:k]
        _nk.compensate_increments(
            dt, gyro, acc, i0, i1, self._bias[0], self._bias[1], dtheta, dvel, self.stats
        )
        self.nav = self.asm.mechanization.propagate(self.nav, dt[i0:i1], dtheta, dvel, out[i0:i1])
        if self.feedback == "output":
            self._correct_rows(out[i0:i1])
        modes[i0:i1] = self.mode
        self.omega_last = gyro[i1 - 1]

    def _correct_rows(self, rows: np.ndarray) -> None:
        """Output feedback: the INS runs on, its output is corrected by the estimate."""
        if not np.any(self.x):
            return
        for r in range(len(rows)):
            rows[r] = self.model.correct(rows[r], self.x)

    # -- one filter epoch --
    def _epoch(self, t_epoch: float, t_state: float) -> None:
        model = self.model
        self.counts["epochs"] += 1
        dt_e = t_state - self.t_last if t_state > self.t_last else 0.0
        st = self.stats
        dcm_nb, f_n, stationary = _nk.epoch_prep(self.nav, st, self.f_b, self.zupt_gyro, self.zupt_acc)
        self.regime_time[MODES[self.mode]] += st[3]
        # 1. the prediction over the block, fused with the first update of the epoch
        if dt_e > 0:
            self._pending = self._system(self.nav, f_n, self.noise, dt_e)
        # regime: FINE until t_fine, then navigation
        if self.mode == _FINE and t_state >= self.t_fine:
            self._event(t_state, "FINE done")
            self.mode = _NAV
        ctx = self._ctx
        ctx["mode"] = MODES[self.mode]
        ctx["t"] = t_state
        ctx["dcm_nb"] = dcm_nb
        ctx["stationary"] = stationary
        ctx["omega_ib_b"] = self.omega_last
        ctx["f_b"] = self.f_b
        # 2. measurements of this epoch
        gps_applied = False
        gps_due = False
        while self.ev_ptr < len(self.ev_t) and self.ev_t[self.ev_ptr] <= t_epoch + _T_TOL:
            s = int(self.ev_s[self.ev_ptr])
            k = int(self.ev_k[self.ev_ptr])
            tm = float(self.ev_t[self.ev_ptr])
            withheld = self.ev_withheld[self.ev_ptr]
            self.ev_ptr += 1
            key, src = self.sources[s]
            is_gps = self.source_is_gps[s]
            if is_gps:
                gps_due = True
                self.t_gps_due = tm
                if withheld:
                    self.counts["gps_withheld"] += 1
                    continue
            ctx["dt_extrap"] = tm - t_state
            meas = src.measure(k, self.nav, model, ctx)
            if is_gps and self.heading_pending and meas is not None:
                self._predict()
                self._gnss_heading(src, k)
                ctx["dcm_nb"] = dcm_nb = _nk.dcm_from_quat1(self.nav[6:10])
                meas = src.measure(k, self.nav, model, ctx)
            if meas is None:
                continue
            if self._update(meas, key) and is_gps:
                gps_applied = True
                self.t_gps_applied = tm
                self.counts["gps_used"] += 1
        ctx["dt_extrap"] = 0.0
        for key, src in self.pseudo_sources:
            meas = src.measure(0, self.nav, model, ctx)
            if meas is not None:
                self._update(meas, key)
        self._predict()  # an epoch without measurements still propagates
        # 3. feedback of the estimate into the INS (reset), or of its sensor part only (output)
        if self.feedback == "reset":
            self._feedback()
        else:
            self._move_sensor_errors()
        # regime for the rows that follow
        if self.mode != _FINE:
            # NAV while the last GPS epoch was applied; PRED from a GPS epoch that was not (absent,
            # withheld, low quality, rejected) or when GPS epochs stop coming
            if gps_due:
                new_mode = _NAV if gps_applied else _PRED
            elif t_state - max(self.t_gps_due, self.t_gps_applied) > 1.5 * self.gps_interval:
                new_mode = _PRED
            else:
                new_mode = self.mode
            if new_mode != self.mode:
                self._event(t_state, f"{MODES[self.mode]}->{MODES[new_mode]}")
            self.mode = new_mode
        # 4. damping control for the next block
        self._damping(t_state, dt_e, dcm_nb, f_n, gps_applied)
        if self.keep_states:
            sig = np.sqrt(np.clip(np.diag(self.P), 0, None))
            self.states_rows.append(np.concatenate(([t_state], self.x, sig)))
            if len(self.states_rows) >= 4096:
                self._flush_states()
        if dt_e > 0:
            self.t_last = t_state
        st[:] = 0.0

    def _system_taylor(
        self, nav: np.ndarray, f_n: np.ndarray, noise: Any, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stancic15.system without its argument checks (the navigator's arrays are float64, contiguous)."""
        m: Any = self.model
        _kk.fill_system(m._F, m._Qc, nav, f_n, m._pack(noise), m.vertical_gain, m.body_frame, m._full)
        Phi, Qd, _ = _kk.discretize_taylor(m._F, m._Qc, dt, m.order)
        return Phi, Qd

    def _flush_states(self) -> None:
        """Append the buffered rows of states.csv (written in blocks, never held whole)."""
        if not self.states_rows or self.out_dir is None:
            return
        path = self.out_dir / "states.csv"
        new = not self._states_started
        with open(path, "w" if new else "a") as fh:
            if new:
                names = self.model.state_names
                fh.write(",".join(["t", *names, *(f"sigma_{n}" for n in names)]) + "\n")
            rows = np.array(self.states_rows)
            np.savetxt(fh, rows, delimiter=",", fmt=["%.6f"] + ["%.9g"] * (rows.shape[1] - 1))
        self._states_started = True
        self.states_rows = []

    def _predict(self) -> None:
        """Apply the pending prediction of this epoch (no measurement)."""
        if self._pending is None:
            return
        Phi, Qd = self._pending
        self._pending = None
        self._bias = None
        self.x, self.P, _, _ = _kk.epoch_step(
            self.x, self.P, Phi, Qd, self._G0, self._u0, self._z0, self._H0, self._R0, math.inf
        )

    def _update(self, meas: Any, key: str) -> bool:
        """Gate (eq. 12 with the inverse the printed equation lacks) and Joseph-form update."""
        z, H, R = meas.z, meas.H, meas.R
        dim = z.shape[0]
        th = self._threshold(dim)
        Phi, Qd = self._pending if self._pending is not None else (self._I, self._Z)
        self._pending = None
        x, P, shock, ok = _kk.epoch_step(
            self.x,
            self.P,
            Phi,
            Qd,
            self._G0,
            self._u0,
            np.ascontiguousarray(z, dtype=np.float64),
            np.ascontiguousarray(H, dtype=np.float64),
            np.ascontiguousarray(R, dtype=np.float64),
            th,
        )
        self.x, self.P = x, P  # the update, or the prediction alone when rejected
        self._bias = None
        if math.isfinite(shock):
            acc = self.nis.get(key)
            if acc is None:
                acc = self.nis[key] = [0.0, 0.0, 0.0]
            v = shock / dim
            acc[0] += 1.0
            acc[1] += v
            acc[2] += v * v
        if ok:
            self.consecutive_rejects[key] = 0
            return True
        n_rej = self.consecutive_rejects.get(key, 0) + 1
        self.consecutive_rejects[key] = n_rej
        self.rejections.append({"t": round(meas.t, 6), "source": key, "shock": shock, "threshold": th})
        if meas.source == "gps":
            self.counts["gps_rejected"] += 1
        if n_rej < self.cfg.filter.recovery_rejections or not math.isfinite(shock):
            return False
        if key in self._pseudo_keys:
            # a rejected constraint (ZUPT while creeping off, NHC in a skid) is wrong, not a jump
            # of the truth: never force it through
            self.consecutive_rejects[key] = 0
            return False
        # recovery: a real jump would lock the filter out forever. Widen the navigation-state
        # covariance (correlations kept) until the innovation is typical, then accept it.
        from fusionkit.nav.kalman import inflate_to_fit

        nu = z - H @ self.x
        self.P, alpha = inflate_to_fit(self.P, H, R, nu, float(dim), states=self._nav_idx)
        self._event(meas.t, "gate recovery", source=key, rejections=n_rej, inflation=alpha)
        self.x, self.P, shock, ok = _kk.epoch_step(
            self.x,
            self.P,
            self._I,
            self._Z,
            self._G0,
            self._u0,
            np.ascontiguousarray(z, dtype=np.float64),
            np.ascontiguousarray(H, dtype=np.float64),
            np.ascontiguousarray(R, dtype=np.float64),
            math.inf,
        )
        self.consecutive_rejects[key] = 0
        return True

    def _feedback(self) -> None:
        x = self.x
        if self._body_sensor_slices is not None:
            # the core models (fixed state order, body-frame sensor states): two compiled calls
            self.nav = _kk.correct_nav(self.nav, x)
            _nk.reset_core_states(x, self.gyro_cal, self.acc_cal)
            self._bias = (self.gyro_cal, self.acc_cal)  # the sensor states are zero now
            return
        if self._fast_correct:
            self.nav = _kk.correct_nav(self.nav, x)  # the core models' compiled eqs. 14-15
        else:
            self.nav = self.model.correct(self.nav, x)
        x[self._nav_idx] = 0.0
        self._move_sensor_errors()

    def _move_sensor_errors(self) -> None:
        """The sensor-error estimate compensates the IMU (_propagate): move it into the calibration
        and zero its states, else the error model keeps propagating an error already removed (the
        estimate then settles at half the true bias). Both feedback modes need it."""
        gb, ab = self.model.sensor_errors(self.nav, self.x)
        if gb.any() or ab.any():
            self.gyro_cal = self.gyro_cal + gb
            self.acc_cal = self.acc_cal + ab
            self.x, self.P = self.model.reset_sensor_states(self.x, self.P)
        self._bias = None

    def _gnss_heading(self, src: Any, k: int) -> None:
        vel = getattr(src, "vel", None)
        if vel is None or not np.isfinite(vel[k]).all():
            return
        speed = math.hypot(vel[k][0], vel[k][1])
        if speed < self.course_min_speed:
            if self.mode != _FINE:
                # no heading yet, so no inertial navigation: follow the fix (INIT of Fig. 2)
                self._reset_to_fix(src, k)
                self.nav[3:6] = vel[k]
            return
        from fusionkit.nav.attitude import euler_from_quat, quat_from_euler

        rpy = euler_from_quat(self.nav[6:10])
        rpy[2] = math.atan2(vel[k][1], vel[k][0])
        self.nav[6:10] = quat_from_euler(rpy)
        self.nav[3:6] = vel[k]
        self.x[self._nav_idx] = 0.0
        i_d = self.model.index("phiD")
        self.P[i_d, :] = 0.0
        self.P[:, i_d] = 0.0
        self.P[i_d, i_d] = math.radians(5.0) ** 2
        for name in ("dVn", "dVe", "dVd"):
            i = self.model.index(name)
            self.P[i, :] = 0.0
            self.P[:, i] = 0.0
            self.P[i, i] = 0.3**2
        self._reset_to_fix(src, k)  # the position coasted without a heading until now
        self.heading_pending = False
        self._bias = None
        self._event(
            float(src.t[k]), "heading from GNSS course", yaw_deg=math.degrees(rpy[2]), speed_mps=speed
        )

    def _reset_to_fix(self, src: Any, k: int) -> None:
        """INS position := fix ``k`` moved from the antenna to the IMU; its P block := the fix's R."""
        from fusionkit.nav import earth

        lat, lon, h = float(src.lat[k]), float(src.lon[k]), float(src.h[k])
        lever_n = _nk.dcm_from_quat1(self.nav[6:10]) @ src.lever_b
        r_m, r_p = (float(r) for r in earth.radii(lat))
        scale = (r_m + h, (r_p + h) * math.cos(lat), -1.0)
        self.nav[0] = lat - lever_n[0] / scale[0]
        self.nav[1] = lon - lever_n[1] / scale[1]
        self.nav[2] = h + lever_n[2]
        for j, name in enumerate(("dlat", "dlon", "dh")):
            i = self.model.index(name)
            self.x[i] = 0.0
            self.P[i, :] = 0.0
            self.P[:, i] = 0.0
            self.P[i, i] = float(src.pos_var[k][j]) / scale[j] ** 2
        self._bias = None

    def _damping(self, t: float, dt_e: float, dcm_nb: np.ndarray, f_n: np.ndarray, gps_applied: bool) -> None:
        st_turn = float(self.stats[5])  # largest |yaw rate| over the block
        f_h = math.hypot(f_n[0], f_n[1])
        info = EpochInfo(
            t,
            MODES[self.mode],
            gps_applied,
            f_h,
            max(f_h, float(self.stats[9])),
            st_turn,
            math.hypot(self.nav[3], self.nav[4]),
            dt_e,
        )
        k1, k2 = self.asm.damping.gains(info)
        source_code = 0
        if (k1 or k2) and dt_e > 0 and self.mode != _FINE:
            K_u, L = self._control_matrices(k1, k2)
            dv_meas = None
            if self.mode == _PRED and self.damping_sources:
                dv_meas = self._damping_measurement(t, dcm_nb)
            if dv_meas is not None:
                # PREDICTION: control from the odometer, u = -K_d (H x + n); the estimate follows the
                # closed loop and P gains the measurement noise (docs/error-model.md)
                source_code = 2
                dv, var = dv_meas
                iv = self._iv_ne
                Kd = K_u[:, iv]
                u = -Kd @ dv
                LKd = L @ Kd
                # the measured dv = dV - [v_n x] phi + C_nb [n, 0, 0]': the closed loop couples tilt
                # and heading, and the odometer noise (white + scale factor) lies along body x
                v = self.nav[3:6]
                H = np.zeros((2, self.n))
                H[0, iv[0]] = H[1, iv[1]] = 1.0
                H[:, self._iphi] = -np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]]])
                c = dcm_nb[:2, 0]
                Rd = var * np.outer(c, c) + 1e-8 * np.eye(2)
                G = LKd * dt_e
                A = self._I - G @ H
                self.x = A @ self.x
                self._bias = None
                P = A @ self.P @ A.T + G @ Rd @ G.T
                self.P = 0.5 * (P + P.T)
                self._apply_control(u, dt_e)
            elif self.feedback == "output":
                # with reset feedback the navigation errors are zero after every epoch, so u = 0
                u = -K_u @ self.x
                if u.any():
                    source_code = 1
                    self.x = self.x + (L @ u) * dt_e  # a known input: the estimate follows the INS
                    self._bias = None
                    self._apply_control(u, dt_e)
        if self.keep_gains:
            self.gain_log.append((t, k1, k2, source_code))
        self.gain_stats.add(k1, k2, source_code)

    def _control_matrices(self, k1: float, k2: float) -> tuple[np.ndarray, np.ndarray]:
        key = (k1, k2)
        hit = self._control_cache.get(key)
        if hit is None:
            hit = self._control_cache[key] = (
                self.model.control_gain(k1, k2),
                self.model.control_matrix(self.nav),
            )
        return hit

    def _damping_measurement(self, t: float, dcm_nb: np.ndarray) -> tuple[np.ndarray, float] | None:
        """The first damping source with a measurement at ``t``: horizontal ``dV_n`` and its variance."""
        for src in self.damping_sources:
            dv = src.velocity_error_n(t, self.nav, dcm_nb)  # type: ignore[attr-defined]
            if dv is None:
                continue
            speed = math.hypot(self.nav[3], self.nav[4])
            var = float(getattr(src, "std", 0.1)) ** 2 + (float(getattr(src, "scale_std", 0.0)) * speed) ** 2
            return dv[:2], var
        return None

    def _apply_control(self, u: np.ndarray, dt: float) -> None:
        """Apply ``L u dt`` to the INS: velocity rates u^v and platform tilt rates u^phi (eq. 10)."""
        from fusionkit.nav.attitude import quat_from_rotvec, quat_multiply

        self.nav[3] += u[0] * dt
        self.nav[4] += u[1] * dt
        # phi grows by u^phi dt: C_nb <- (I - [dphi x]) C_nb, i.e. rotate the nav frame by -dphi
        dphi = np.array([u[2] * dt, u[3] * dt, 0.0])
        if dphi.any():
            q = quat_multiply(quat_from_rotvec(-dphi), self.nav[6:10])
            self.nav[6:10] = q / np.linalg.norm(q)

    # -- the report --
    def _report(self) -> dict[str, Any]:
        nis = {
            k: {"n": int(n), "mean": total / n, "rms": math.sqrt(squares / n)}
            for k, (n, total, squares) in self.nis.items()
            if n
        }
        damping = self.gain_stats.summary()
        source_counts = {k: dict(getattr(s, "counts", {})) for k, s in self.asm.aiding.items()}
        return {
            "counts": dict(self.counts),
            "regime_time_s": {k: round(v, 3) for k, v in self.regime_time.items()},
            "nis": nis,
            "rejections": self.rejections,
            "n_rejections": len(self.rejections),
            "damping": damping,
            "aiding": source_counts,
            "alignment": self.align_info,
            "final_P_symmetric_pd": bool(
                np.allclose(self.P, self.P.T) and np.all(np.linalg.eigvalsh(self.P) > 0)
            ),
        }


class _GainStats:
    """Running summary of the damping gains (report.json), without keeping every epoch."""

    def __init__(self) -> None:
        self.n = 0
        self.k1 = [math.inf, -math.inf, 0.0]
        self.k2 = [math.inf, -math.inf, 0.0]
        self.by_control = [0, 0, 0]

    def add(self, k1: float, k2: float, code: int) -> None:
        self.n += 1
        a, b = self.k1, self.k2
        if k1 < a[0]:
            a[0] = k1
        if k1 > a[1]:
            a[1] = k1
        a[2] += k1
        if k2 < b[0]:
            b[0] = k2
        if k2 > b[1]:
            b[1] = k2
        b[2] += k2
        self.by_control[code] += 1

    def summary(self) -> dict[str, Any]:
        if not self.n:
            return {}
        return {
            "k1_per_s": {"min": self.k1[0], "max": self.k1[1], "mean": self.k1[2] / self.n},
            "k2_per_m": {"min": self.k2[0], "max": self.k2[1], "mean": self.k2[2] / self.n},
            "epochs_undamped": self.by_control[0],
            "epochs_estimate_damped": self.by_control[1],
            "epochs_odometer_damped": self.by_control[2],
        }


def _chain(first: list[StreamData], rest: Iterator[StreamData]) -> Iterator[StreamData]:
    yield from first
    yield from rest


# --- running ---------------------------------------------------------------------------------------
def _outage_windows(cfg: Any, inputs: Inputs) -> list[tuple[float, float]]:
    windows = [(float(a), float(b)) for a, b in cfg.outages]
    if cfg.outage_protocol:
        from fusionkit.eval.protocols import resolve_outages

        gps = inputs.streams.get("gps")
        ref = inputs.streams.get("reference")
        t_gps = gps.t if gps is not None else np.zeros(0)
        ref_d = None
        if ref is not None:
            ref_d = {"t": ref.t, **ref.columns}
        protocols = cfg.outage_protocol if isinstance(cfg.outage_protocol, list) else [cfg.outage_protocol]
        if ref_d is None and gps is not None:
            ref_d = {"t": gps.t, **gps.columns}  # real data: the GNSS track tells manoeuvres apart
        windows += [
            (float(a), float(b)) for a, b in resolve_outages(protocols, t_gps, ref_d, where="outage_protocol")
        ]
    return sorted(windows)


def _reference_dict(
    ref: StreamData | None, gps: StreamData | None, windows: list[tuple[float, float]]
) -> Any:
    if ref is not None:
        return {"t": ref.t, **ref.columns}
    if gps is not None and windows:
        # real data: the withheld GNSS fixes are the reference (fixed solutions where known)
        mask = withheld_mask(gps.t, windows)
        if "quality" in gps.columns:
            q = gps.columns["quality"]
            if np.any(q == 1):
                mask &= q == 1
        if mask.any():
            return {"t": gps.t[mask], **{k: v[mask] for k, v in gps.columns.items()}}
    return None


def run_loaded(loaded: Any, out_dir: Path | None, argv: list[str] | None = None) -> dict[str, Any]:
    """Run a validated config; write the run directory when ``out_dir`` is given."""
    t0 = time.perf_counter()
    cfg = loaded.model
    if cfg.inputs.simulate is not None and not cfg.sensors.model_fields_set:
        # one home of sensor figures: a config without its own takes the scenario's, for truth and filter
        from fusionkit.sim.trajectory import load_scenario

        scenario = load_scenario(cfg.inputs.simulate.scenario, list(cfg.inputs.simulate.set))
        cfg = cfg.model_copy(update={"sensors": scenario.sensors})
    asm = assemble(cfg, loaded.registry, loaded.doc.base_dir)
    pm = loaded.registry.pm
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    inputs = load_inputs(asm)
    windows = _outage_windows(cfg, inputs)
    pm.hook.fusionkit_run_started(config=loaded.data, out_dir=out_dir)
    scored = inputs.streams.get("reference") is not None or bool(windows)
    out = _Output(out_dir, cfg, metrics_rate_hz=10.0 if scored else None, windows=windows)
    nav = Navigator(asm, inputs, windows, out, out_dir)
    try:
        report = nav.run()
    finally:
        out.close()
    report["outages"] = [list(w) for w in windows]
    for stream, c in inputs.counts.items():
        report["counts"][f"{stream}_reader"] = c
    report["simulation_events"] = len(inputs.events)
    ref = _reference_dict(inputs.streams.get("reference"), inputs.streams.get("gps"), windows)
    if ref is not None:
        from fusionkit.eval.metrics import evaluate

        report["metrics"] = evaluate(out.trajectory(), ref, windows)
    report["runtime_s"] = round(time.perf_counter() - t0, 3)
    report["imu_samples_per_s"] = round(report["counts"]["imu_samples"] / max(report["runtime_s"], 1e-9))
    for extra in pm.hook.fusionkit_report_extra(report=report):
        if extra:
            report.setdefault("extra", {}).update(extra)
    if out_dir is not None:
        _write_outputs(out_dir, loaded, nav, inputs, report, argv)
    pm.hook.fusionkit_run_finished(report=report, out_dir=out_dir)
    return report


def _write_outputs(
    out_dir: Path, loaded: Any, nav: Navigator, inputs: Inputs, report: dict[str, Any], argv: list[str] | None
) -> None:
    import yaml

    resolved = yaml.safe_dump(loaded.data, sort_keys=False)
    (out_dir / "resolved.yaml").write_text(resolved)
    (out_dir / "report.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    nav._flush_states()
    if nav.cfg.output.events:
        with open(out_dir / "events.csv", "w") as fh:
            fh.write("t,event,detail\n")
            rows = sorted(
                [
                    (e["t"], e["event"], json.dumps({k: v for k, v in e.items() if k not in ("t", "event")}))
                    for e in nav.events
                ]
                + [
                    (r["t"], "rejected", json.dumps({"source": r["source"], "shock": r["shock"]}))
                    for r in nav.rejections
                ]
            )
            for t, ev, detail in rows:
                fh.write(f'{t},{ev},"{detail.replace(chr(34), chr(39))}"\n')
    if nav.cfg.output.gains and nav.gain_log:
        np.savetxt(
            out_dir / "gains.csv",
            np.array(nav.gain_log),
            delimiter=",",
            header="t,k1_per_s,k2_per_m,control",
            comments="",
            fmt=["%.6f", "%.9g", "%.9g", "%d"],
        )
    providers = sorted({(p.plugin, p.dist, p.version) for p in loaded.registry.providers.values()})
    prov = {
        "fusionkit": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "plugins": [{"plugin": a, "distribution": b, "version": c} for a, b, c in providers],
        "config_sha256": hashlib.sha256(resolved.encode()).hexdigest(),
        "config_source": loaded.doc.source,
        "inputs_sha256": inputs.files,
        "seed": loaded.model.seed,
        "command": argv or [],
    }
    (out_dir / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")


def run_config(
    path: Path,
    overrides: Iterable[str] = (),
    out_dir: Path | None = None,
    disable: Iterable[str] = (),
    argv: list[str] | None = None,
) -> dict[str, Any]:
    """Load, validate and run a config file (the ``fusionkit run`` command)."""
    from fusionkit.config.loader import load_config

    loaded = load_config(path, overrides, disable)
    return run_loaded(loaded, out_dir, argv)


def run_data(
    data: dict[str, Any], base_dir: Path, out_dir: Path | None = None, disable: Iterable[str] = ()
) -> dict[str, Any]:
    """Run already-resolved config data (ablation workers); metrics-only when ``out_dir`` is None."""
    from fusionkit.config.loader import load_config_data

    return run_loaded(load_config_data(data, base_dir, disable), out_dir)


def summary_lines(report: dict[str, Any]) -> list[str]:
    """A few lines for the terminal: counts and the outage errors."""
    c = report["counts"]
    lines = [
        f"IMU samples {c['imu_samples']}, GPS epochs {c['gps_epochs']} (used {c['gps_used']}, "
        f"rejected {c['gps_rejected']}, withheld {c['gps_withheld']}); "
        f"{report['runtime_s']:.2f} s, {report['imu_samples_per_s']:.0f} IMU samples/s",
    ]
    metrics = report.get("metrics") or {}

    def f(value: Any, digits: int) -> str:
        return "n/a" if value is None else f"{value:.{digits}f}"

    for i, w in enumerate(metrics.get("windows", [])):
        lines.append(
            f"outage {i + 1} [{w['t0']:.0f}, {w['t1']:.0f}] s: RMS N {f(w.get('rms_n_m'), 2)} m, "
            f"E {f(w.get('rms_e_m'), 2)} m, VN {f(w.get('rms_vn_mps'), 3)} m/s, "
            f"VE {f(w.get('rms_ve_mps'), 3)} m/s, "
            f"max horizontal {f(w.get('max_h_m'), 2)} m, at the end {f(w.get('end_h_m'), 2)} m"
        )
    whole = metrics.get("whole") or {}
    if whole.get("rms_h_m") is not None:
        lines.append(
            f"whole run: horizontal RMS {f(whole.get('rms_h_m'), 2)} m, "
            f"vertical RMS {f(whole.get('rms_v_m'), 2)} m"
        )
    return lines
