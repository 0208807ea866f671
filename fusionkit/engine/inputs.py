"""Reading (or simulating) the streams of a run: :func:`load_inputs`.

The IMU comes as a block iterator (constant memory); the aiding streams whole. Every
reader's output gets the stream options all readers share (time offset, mounting
rotation) here, in one place.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.engine.assembly import Assembled
from fusionkit.errors import InputError
from fusionkit.plugin import BuildContext, StreamData

__all__ = ["Inputs", "load_inputs", "aiding_streams", "first_in_bin", "withheld_mask", "blocks_of"]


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


def release_freed_memory() -> None:
    """Hand the C heap's freed pages back to the system (glibc ``malloc_trim``; elsewhere a no-op).

    Parsing a stream whole leaves its text, the parser's buffers and the intermediate tables
    freed but resident: glibc keeps freed heap pages mapped, so a 24 h drive's peak RSS would
    count them once per stream and IMU block. Changes no number, only the process's footprint.
    """
    trim = _STATE.get("malloc_trim", False)
    if trim is False:
        trim = None
        if sys.platform.startswith("linux"):
            try:
                trim = ctypes.CDLL(None).malloc_trim
                trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
            except (OSError, AttributeError):  # not glibc (musl): nothing to release
                trim = None
        _STATE["malloc_trim"] = trim
    if trim is not None:
        trim(0)


_STATE: dict[str, Any] = {}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    # a directory input (a ROS 2 bag): its files in name order
    for f in sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]:
        with open(f, "rb") as fh:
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
        return Inputs(blocks_of(imu, block_rows), sim_streams, sim_files, {}, list(sim.events))
    streams: dict[str, StreamData] = {}
    files: dict[str, str] = {}
    counts: dict[str, dict[str, int]] = {}
    imu_entry = cfg.inputs.imu
    for stream in aiding_streams(cfg):
        entry = getattr(cfg.inputs, stream)
        reader = _reader(asm.registry, entry, asm.ctx)
        if stream == "reference":
            # a truth file can be as long as the IMU's: read in blocks, keep 10 Hz (metrics' rate)
            data = _adjust(_thinned(reader.iter_blocks(Path(entry.path), stream, block_rows), 10.0), entry)
        else:
            data = _adjust(reader.read(Path(entry.path), stream), entry)
        streams[stream] = data
        release_freed_memory()  # the file's text and the parser's tables, freed but resident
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
            release_freed_memory()  # the block's text and parse buffers
            yield _adjust(block, imu_entry)

    return Inputs(imu_iter(), streams, files, counts)


def aiding_streams(cfg: Any) -> list[str]:
    """The configured input streams other than the IMU, in config-model order (builtin streams
    first, then those that plugins' readers declare)."""
    fields = type(cfg.inputs).model_fields
    return [n for n in fields if n not in ("imu", "simulate") and getattr(cfg.inputs, n, None) is not None]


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


def blocks_of(data: StreamData, rows: int) -> Iterator[StreamData]:
    for i in range(0, len(data), rows):
        sl = slice(i, i + rows)
        yield StreamData(data.stream, data.t[sl], {k: v[sl] for k, v in data.columns.items()}, data.source)


def withheld_mask(t: np.ndarray, windows: list[tuple[float, float]]) -> np.ndarray:
    """True where ``t0 <= t <= t1`` for some outage window."""
    mask = np.zeros(t.shape, bool)
    for t0, t1 in windows:
        mask |= (t >= t0) & (t <= t1)
    return mask
