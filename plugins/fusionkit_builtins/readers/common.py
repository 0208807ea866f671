"""What the readers share: option groups, the time mapping, IMU checks, the reader base.

Internal to :mod:`fusionkit_builtins.readers` (the format modules import it); plugin
authors use :mod:`fusionkit.plugin` and :mod:`fusionkit.io.csvio` instead.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from fusionkit.constants import G0
from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.io.csvio import BadLines
from fusionkit.plugin import BuildContext, Params, Reader, StreamData

__all__ = [
    "BadLineOptions",
    "ImuOptions",
    "GpsTimeOptions",
    "TimeScale",
    "TimeMapper",
    "unsupported_stream",
    "ACC_RATE_UNITS",
    "ImuTracker",
    "NewCounts",
    "interval_averages",
    "reference_columns",
    "join_blocks",
    "range_mask",
    "resolve_path",
    "BaseReader",
    "imu_data",
    "increments_to_rates",
    "ENU_TO_NED",
]


class BadLineOptions(Params):
    on_bad_line: Literal["error", "skip"] = Field(
        "error",
        description="a line that cannot be used: 'error' stops (exit 2), 'skip' drops and counts it",
    )
    max_bad_lines: int = Field(
        1000, ge=0, description="with on_bad_line: skip, more bad lines than this is an error"
    )


class ImuOptions(Params):
    check_units: bool = Field(
        True,
        description="reject an accelerometer norm in the first second far from 1 g (unit hint)",
    )
    gap_factor: float = Field(
        2.5,
        gt=1.0,
        description="an IMU interval longer than this times the nominal counts as a gap",
    )


TimeScale = Literal["gpst_unix", "gps_week_seconds", "relative"]


class GpsTimeOptions(Params):
    time: TimeScale = Field(
        "gpst_unix",
        description="output time scale: gpst_unix (s since 1970 on GPST, no leap seconds), "
        "gps_week_seconds (of the first epoch's week), relative (s since time_origin)",
    )
    time_origin: float | str | None = Field(
        None,
        description="origin of time: relative, as gpst_unix seconds or a GPST 'YYYY/MM/DD "
        "HH:MM:SS' (default: the file's first epoch; give every stream the same one)",
    )


class TimeMapper:
    """GPST (``gpst_unix``) -> the configured output scale, fixed at the first epoch."""

    def __init__(self, mode: str, origin: float | str | None, source: str):
        self.mode = mode
        self.source = source
        self.offset: float | None = None
        if origin is not None and mode != "relative":
            raise InputError(f"{source}: time_origin: only used with time: relative, got time: {mode}")
        if isinstance(origin, str):
            try:
                self.offset = float(ts.parse_calendar(origin))
            except ValueError:
                raise InputError(
                    f"{source}: time_origin: {origin!r} is not a GPST date and time, expected "
                    "'YYYY/MM/DD HH:MM:SS' or gpst_unix seconds"
                ) from None
        elif origin is not None:
            self.offset = float(origin)

    def __call__(self, t_gpst: np.ndarray) -> np.ndarray:
        if self.mode == "gpst_unix":
            return t_gpst
        if self.offset is None and t_gpst.size:
            if self.mode == "gps_week_seconds":
                week, _ = ts.gpst_to_week_seconds(float(t_gpst[0]))
                self.offset = float(ts.week_seconds_to_gpst(int(week), 0.0))
            else:
                self.offset = float(t_gpst[0])
        return t_gpst - (self.offset or 0.0)

    def meta(self) -> dict[str, Any]:
        m: dict[str, Any] = {"time_system": "GPST", "time_scale": self.mode}
        if self.offset is not None:
            m["time_origin_gpst_unix"] = self.offset
            if self.mode == "gps_week_seconds":
                m["gps_week"] = int(ts.gpst_to_week_seconds(self.offset + 1.0)[0])
        return m


def unsupported_stream(path: Path, stream: str, fmt: str, streams: Sequence[str]) -> InputError:
    return InputError(
        f"{path}: inputs.{stream}.format: {fmt} cannot read a {stream} stream, expected one of "
        f"{', '.join(streams)}"
    )


ACC_RATE_UNITS = {"m/s^2": 1.0, "g": G0, "mg": G0 * 1e-3}


class ImuTracker:
    """Streaming checks of an IMU stream: unit plausibility (first second) and gaps."""

    def __init__(self, source: str, check_units: bool, acc_factor: float, acc_unit: str, gap_factor: float):
        self.source = source
        self.check_units = check_units
        self.acc_factor = acc_factor
        self.acc_unit = acc_unit
        self.gap_factor = gap_factor
        self.t_prev: float | None = None
        self.dt_nom: float | None = None
        self.checked = False
        self.largest_gap = 0.0

    def update(self, t: np.ndarray, gyro: np.ndarray, acc: np.ndarray, lines: np.ndarray) -> int:
        """Check a block; returns the number of new gaps."""
        if t.size == 0:
            return 0
        if not self.checked:
            self.checked = True
            if self.check_units:
                self._check_units(t, gyro, acc, int(lines[0]) if lines.size else 1)
        tt = t if self.t_prev is None else np.concatenate([[self.t_prev], t])
        dt = np.diff(tt)
        self.t_prev = float(t[-1])
        if self.dt_nom is None:
            if dt.size == 0:
                return 0
            self.dt_nom = float(np.median(dt))
        big = dt > self.gap_factor * self.dt_nom
        if big.any():
            self.largest_gap = max(self.largest_gap, float(dt[big].max()))
        return int(big.sum())

    def _check_units(self, t: np.ndarray, gyro: np.ndarray, acc: np.ndarray, line: int) -> None:
        sel = t <= t[0] + 1.0
        with np.errstate(over="ignore", invalid="ignore"):  # a huge value: not finite, left out
            norms = np.linalg.norm(acc[sel], axis=1)
            wnorms = np.linalg.norm(gyro[sel], axis=1)
        norms, wnorms = norms[np.isfinite(norms)], wnorms[np.isfinite(wnorms)]
        if norms.size == 0:
            return  # no finite sample in the first second: nothing to judge the units by
        norm = float(np.mean(norms))
        if 0.5 * G0 <= norm <= 2.0 * G0:
            wnorm = float(np.mean(wnorms)) if wnorms.size else 0.0
            if wnorm > 20.0:
                raise InputError(
                    f"{self.source}:{line}: gyro rate norm {wnorm:.3g} rad/s in the first second, "
                    "expected below 20 rad/s for a vehicle: is the unit deg/s? "
                    "(check_units: false skips this check)"
                )
            return
        raw = norm / self.acc_factor
        best = min(ACC_RATE_UNITS, key=lambda u: abs(math.log(max(raw * ACC_RATE_UNITS[u], 1e-300) / G0)))
        fits = 0.5 * G0 <= raw * ACC_RATE_UNITS[best] <= 2.0 * G0
        hint = f"is the unit {best}?" if fits else "are the accelerometer columns and unit right?"
        read_as = "" if self.acc_unit == "m/s^2" else f" (read as {self.acc_unit})"
        raise InputError(
            f"{self.source}:{line}: accelerometer norm {norm:.2f} m/s^2{read_as} in the first "
            f"second, expected ~9.81 m/s^2 at rest: {hint} (check_units: false skips this check)"
        )

    def meta(self) -> dict[str, Any]:
        m: dict[str, Any] = {}
        if self.dt_nom:
            m["rate_hz"] = 1.0 / self.dt_nom
        if self.largest_gap:
            m["largest_gap_s"] = self.largest_gap
        return m


class NewCounts:
    """The bad-line counts added since the previous call: what one block of a stream adds."""

    def __init__(self, bad: BadLines):
        self.bad = bad
        self._before: dict[str, int] = {}

    def __call__(self) -> dict[str, int]:
        out = {}
        for k, v in self.bad.counts.items():
            d = v - self._before.get(k, 0)
            if d:
                out[k] = d
        self._before = dict(self.bad.counts)
        return out


def interval_averages(
    gyro: np.ndarray, acc: np.ndarray, last: tuple[np.ndarray, np.ndarray] | None
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Instantaneous rates -> averages over the interval ending at each sample (trapezoid).

    ``last`` is the previous block's last ``(gyro, acc)`` row (None for the first block,
    whose first sample has no interval and is kept as it is). Returns the averages and
    this block's last row for the next call.
    """
    pg = np.vstack([last[0] if last else gyro[:1], gyro[:-1]])
    pa = np.vstack([last[1] if last else acc[:1], acc[:-1]])
    return 0.5 * (gyro + pg), 0.5 * (acc + pa), (gyro[-1].copy(), acc[-1].copy())


def reference_columns(d: np.ndarray) -> dict[str, np.ndarray]:
    """Canonical reference columns from ``(N, 9)`` lat, lon [deg], h [m], vn, ve, vd [m/s],
    roll, pitch, yaw [deg]."""
    return {
        "lat_rad": np.deg2rad(d[:, 0]),
        "lon_rad": np.deg2rad(d[:, 1]),
        "h_m": d[:, 2].copy(),
        "vel_n_mps": d[:, 3:6].copy(),
        "rpy_rad": np.deg2rad(d[:, 6:9]),
    }


def join_blocks(blocks: list[StreamData], stream: str, source: str) -> StreamData:
    """One StreamData from a reader's consecutive blocks (:meth:`StreamData.concat`).

    No blocks at all is an input error (``StreamData.concat`` would raise ValueError);
    ``stream`` and ``source`` name it. The blocks carry the same stream and source.
    """
    if not blocks:
        raise InputError(f"{source}:1: no data, expected samples of the {stream} stream")
    return StreamData.concat(blocks)


def range_mask(
    values: np.ndarray,
    lines: np.ndarray,
    lo: float,
    hi: float,
    label: str,
    bad: BadLines,
    alive: np.ndarray | None = None,
) -> np.ndarray:
    """Rows with ``lo <= value <= hi`` (NaN passes: missing); others are faults.

    Rows already dropped (``alive`` false) are neither checked nor counted again.
    """
    ok = ~((values < lo) | (values > hi))
    if alive is not None:
        ok |= ~alive
    for i in np.flatnonzero(~ok):
        bad.fault(
            int(lines[i]),
            f"{label} {values[i]:.9g} out of range, expected {lo:g}..{hi:g}",
            "bad_values",
        )
    return ok


def resolve_path(path: str | os.PathLike[str], ctx: BuildContext | None) -> Path:
    p = Path(path)
    if not p.is_absolute() and ctx is not None:
        p = Path(ctx.base_dir) / p
    return p


class BaseReader(Reader):
    """Common plumbing: params/ctx, stream check, read = concatenated blocks."""

    format_name: ClassVar[str] = ""
    streaming: ClassVar[tuple[str, ...]] = ()

    def __init__(self, params: Any = None, ctx: BuildContext | None = None):
        self.params: Any = params if params is not None else self.params_model()()
        self.ctx = ctx

    @classmethod
    def params_model(cls) -> type[Params]:
        raise NotImplementedError

    def _check(self, path: Path, stream: str) -> None:
        if stream not in self.streams:
            raise unsupported_stream(path, stream, self.format_name, self.streams)
        if not Path(path).is_file():
            raise InputError(f"{path}:1: no such file, expected the {stream} input")

    def read(self, path: Path, stream: str) -> StreamData:
        self._check(path, stream)
        if stream in self.streaming:
            return join_blocks(list(self._iter(Path(path), stream, 1 << 16)), stream, str(path))
        return self._read(Path(path), stream)

    def iter_blocks(self, path: Path, stream: str, block_rows: int = 1 << 16) -> Iterator[StreamData]:
        self._check(path, stream)
        if stream in self.streaming:
            yield from self._iter(Path(path), stream, block_rows)
        else:
            data = self._read(Path(path), stream)
            for i in range(0, max(len(data), 1), block_rows):
                sl = slice(i, i + block_rows)
                yield StreamData(
                    stream,
                    data.t[sl],
                    {k: v[sl] for k, v in data.columns.items()},
                    data.source,
                    dict(data.counts) if i == 0 else {},
                    dict(data.meta),
                )

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        raise NotImplementedError

    def _read(self, path: Path, stream: str) -> StreamData:
        return join_blocks(list(self._iter(path, stream, 1 << 16)), stream, str(path))


def imu_data(
    t: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    source: str,
    counts: dict[str, int],
    meta: dict[str, Any],
) -> StreamData:
    return StreamData("imu", t, {"gyro_radps": gyro, "acc_mps2": acc}, source, counts, meta)


def increments_to_rates(
    t: np.ndarray, dtheta: np.ndarray, dvel: np.ndarray, t_prev: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Rates = increment / (t_k - t_{k-1}); the first sample of a file (no t_prev) is dropped.

    Returns ``(keep_mask, gyro, acc, n_dropped)``; ``sum(rate * dt) == sum(increments)``.
    """
    n = t.shape[0]
    keep = np.ones(n, dtype=bool)
    dropped = 0
    if t_prev is None:
        keep[0] = False
        dropped = 1
        prev = np.concatenate([[np.nan], t[:-1]])
    else:
        prev = np.concatenate([[t_prev], t[:-1]])
    dt = t - prev
    with np.errstate(invalid="ignore", divide="ignore"):
        gyro = dtheta / dt[:, None]
        acc = dvel / dt[:, None]
    return keep, gyro[keep], acc[keep], dropped


#: ENU -> NED (swap the horizontal axes, flip the vertical).
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
