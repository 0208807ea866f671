"""Builtin readers (the ``reader`` slot): fusionkit's native CSV and the formats users have.

=================  =======================================================  =====================
name               files                                                    streams
=================  =======================================================  =====================
``fusionkit_csv``  native CSV (``imu.csv``, ``gps.csv``, ``odo.csv``, ...)  all five
``rtklib_pos``     RTKLIB solution ``.pos`` (calendar or week/TOW, LLH/ECEF) gps
``rtklib_imu``     CSV of an IMU logged by RTKLIB + its ``.tag`` time tags    imu
``nmea``           NMEA 0183 GGA/RMC/VTG (+GST, GSA, ZDA)                     gps
``kfgins``         KF-GINS IMU (increments) and GNSS / reference text         imu, gps, reference
``generic_csv``    any delimited text, columns/units/axes declared in config  all five
=================  =======================================================  =====================

Every reader returns :class:`fusionkit.plugin.StreamData` in SI units with the canonical
columns, raises :class:`fusionkit.errors.InputError` (``FILE:LINE: what is wrong, what was
expected``) on input it cannot use, and, with ``on_bad_line: skip``, drops isolated bad
lines and counts them in ``StreamData.counts``. IMU readers stream (``iter_blocks``) in
constant memory; the counts of each block are the increments of that block.
See ``docs/readers.md``.
"""

from __future__ import annotations

import math
import os
import re
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.io.csvio import (
    NATIVE_COLUMNS,
    BadLines,
    check_increasing,
    header_columns,
    iter_numeric_csv,
    read_header,
)
from fusionkit.plugin import (
    STREAMS,
    BuildContext,
    ComponentSpec,
    Params,
    Reader,
    StreamData,
    hookimpl,
)

__all__ = [
    "CsvParams",
    "FusionkitCsvReader",
    "RtklibPosParams",
    "RtklibPosReader",
    "RtklibImuParams",
    "RtklibImuReader",
    "NmeaParams",
    "NmeaReader",
    "KfGinsParams",
    "KfGinsReader",
    "GenericCsvParams",
    "GenericCsvReader",
    "read_time_tags",
    "fusionkit_register_components",
]

#: Standard gravity [m/s^2] (the unit ``g``).
G0 = 9.80665

_KNOT_MPS = 1852.0 / 3600.0

#: WGS-84
_A = 6378137.0
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)


# =========================================================================================
# shared options and helpers


class _BadLineOptions(Params):
    on_bad_line: Literal["error", "skip"] = Field(
        "error",
        description="a line that cannot be used: 'error' stops (exit 2), "
        "'skip' drops and counts it",
    )
    max_bad_lines: int = Field(
        1000, ge=0, description="with on_bad_line: skip, more bad lines than this is an error"
    )


class _ImuOptions(Params):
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


class _GpsTimeOptions(Params):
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


class _TimeMapper:
    """GPST (``gpst_unix``) -> the configured output scale, fixed at the first epoch."""

    def __init__(self, mode: str, origin: float | str | None, source: str):
        self.mode = mode
        self.source = source
        self.offset: float | None = None
        if origin is not None and mode != "relative":
            raise InputError(
                f"{source}: time_origin: only used with time: relative, got time: {mode}"
            )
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


def _unsupported(path: Path, stream: str, fmt: str, streams: Sequence[str]) -> InputError:
    return InputError(
        f"{path}: inputs.{stream}.format: {fmt} cannot read a {stream} stream, expected one of "
        f"{', '.join(streams)}"
    )


_ACC_UNITS = {"m/s^2": 1.0, "g": G0, "mg": G0 * 1e-3}


class _ImuTracker:
    """Streaming checks of an IMU stream: unit plausibility (first second) and gaps."""

    def __init__(
        self, source: str, check_units: bool, acc_factor: float, acc_unit: str, gap_factor: float
    ):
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
        norm = float(np.mean(np.linalg.norm(acc[sel], axis=1)))
        if 0.5 * G0 <= norm <= 2.0 * G0:
            wnorm = float(np.mean(np.linalg.norm(gyro[sel], axis=1)))
            if wnorm > 20.0:
                raise InputError(
                    f"{self.source}:{line}: gyro rate norm {wnorm:.3g} rad/s in the first second, "
                    "expected below 20 rad/s for a vehicle: is the unit deg/s? "
                    "(check_units: false skips this check)"
                )
            return
        raw = norm / self.acc_factor
        best = min(_ACC_UNITS, key=lambda u: abs(math.log(max(raw * _ACC_UNITS[u], 1e-300) / G0)))
        fits = 0.5 * G0 <= raw * _ACC_UNITS[best] <= 2.0 * G0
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


def _counts_delta(bad: BadLines, before: dict[str, int]) -> dict[str, int]:
    out = {}
    for k, v in bad.counts.items():
        d = v - before.get(k, 0)
        if d:
            out[k] = d
    return out


def _concat(blocks: list[StreamData], stream: str, source: str) -> StreamData:
    """One StreamData from consecutive blocks (counts summed, meta merged)."""
    if not blocks:
        raise InputError(f"{source}:1: no data, expected samples of the {stream} stream")
    counts: dict[str, int] = {}
    meta: dict[str, Any] = {}
    for b in blocks:
        for k, v in b.counts.items():
            counts[k] = counts.get(k, 0) + v
        meta.update(b.meta)
    if len(blocks) == 1:
        b = blocks[0]
        return StreamData(stream, b.t, b.columns, source, counts, meta)
    cols = {k: np.concatenate([b.columns[k] for b in blocks]) for k in blocks[0].columns}
    return StreamData(stream, np.concatenate([b.t for b in blocks]), cols, source, counts, meta)


def _range_mask(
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


def _resolve(path: str | os.PathLike[str], ctx: BuildContext | None) -> Path:
    p = Path(path)
    if not p.is_absolute() and ctx is not None:
        p = Path(ctx.base_dir) / p
    return p


class _BaseReader(Reader):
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
            raise _unsupported(path, stream, self.format_name, self.streams)
        if not Path(path).is_file():
            raise InputError(f"{path}:1: no such file, expected the {stream} input")

    def read(self, path: Path, stream: str) -> StreamData:
        self._check(path, stream)
        if stream in self.streaming:
            return _concat(list(self._iter(Path(path), stream, 1 << 16)), stream, str(path))
        return self._read(Path(path), stream)

    def iter_blocks(
        self, path: Path, stream: str, block_rows: int = 1 << 16
    ) -> Iterator[StreamData]:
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
        return _concat(list(self._iter(path, stream, 1 << 16)), stream, str(path))


def _imu_data(
    t: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    source: str,
    counts: dict[str, int],
    meta: dict[str, Any],
) -> StreamData:
    return StreamData("imu", t, {"gyro_radps": gyro, "acc_mps2": acc}, source, counts, meta)


def _increments_to_rates(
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


# =========================================================================================
# fusionkit_csv: the native formats


# the native headers live in the core (fusionkit.io.csvio.NATIVE_COLUMNS): one definition for
# the simulator that writes them, this reader and the pipeline


class CsvParams(_BadLineOptions, _ImuOptions):
    """Options of the native reader (``format: fusionkit_csv``)."""

    instantaneous: bool = Field(
        False,
        description="imu: samples are instantaneous rates, not averages over the interval ending "
        "at t; they are converted to interval averages (trapezoid of consecutive samples)",
    )


class FusionkitCsvReader(_BaseReader):
    """Native CSV files (CONTRACTS.md): a header line naming the columns, then numbers.

    Columns may come in any order; the header must hold every required column of the
    stream and no unknown one. ``gps.csv`` may add ``pos_std_n_m, pos_std_e_m,
    pos_std_d_m, vel_std_mps`` and may hold NaN (component missing); other streams must
    be finite. Degrees become radians in the canonical columns.
    """

    streams: ClassVar[tuple[str, ...]] = STREAMS
    format_name = "fusionkit_csv"
    streaming = STREAMS

    @classmethod
    def params_model(cls) -> type[Params]:
        return CsvParams

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: CsvParams = self.params
        src = str(path)
        if p.instantaneous and stream != "imu":
            raise InputError(
                f"{src}: inputs.{stream}.instantaneous: applies to the imu stream only"
            )
        required, optional = NATIVE_COLUMNS[stream]
        expect = "a header line " + ",".join(required)
        header = read_header(path, expected=expect)
        index = header_columns(header, required, optional, source=src)
        present_opt = [c for c in optional if c in index]
        order = list(required) + present_opt
        usecols = [index[c] for c in order]
        pos = {c: i for i, c in enumerate(order)}
        finite: list[int] | bool = [0] if stream == "gps" else True
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tracker = _ImuTracker(src, p.check_units, 1.0, "m/s^2", p.gap_factor)
        last: tuple[float, np.ndarray, np.ndarray] | None = None
        before: dict[str, int] = {}
        meta = {"format": "fusionkit_csv", "header": header}
        if stream == "imu":
            meta["imu_samples"] = (
                "instantaneous -> interval averages (trapezoid)"
                if p.instantaneous
                else "interval averages"
            )
        for blk in iter_numeric_csv(
            path,
            len(header),
            skip_header=1,
            names=header,
            usecols=usecols,
            finite=finite,
            time_col=0,
            bad=bad,
            block_rows=block_rows,
            source=src,
        ):
            d, lines = blk.data, blk.lines
            t = d[:, 0].copy()
            keep = np.ones(t.shape[0], dtype=bool)
            if stream == "imu":
                gyro, acc = d[:, 1:4].copy(), d[:, 4:7].copy()
                if p.instantaneous:
                    pg = np.vstack([last[1] if last else gyro[:1], gyro[:-1]])
                    pa = np.vstack([last[2] if last else acc[:1], acc[:-1]])
                    last = (float(t[-1]), gyro[-1].copy(), acc[-1].copy())
                    gyro, acc = 0.5 * (gyro + pg), 0.5 * (acc + pa)
                gaps = tracker.update(t, gyro, acc, lines)
                counts = _counts_delta(bad, before)
                if gaps:
                    counts["gaps"] = gaps
                before = dict(bad.counts)
                yield _imu_data(t, gyro, acc, src, counts, {**meta, **tracker.meta()})
                continue
            if stream in ("gps", "reference"):
                keep &= _range_mask(d[:, pos["lat_deg"]], lines, -90, 90, "lat_deg", bad, keep)
                keep &= _range_mask(d[:, pos["lon_deg"]], lines, -180, 360, "lon_deg", bad, keep)
            cols: dict[str, np.ndarray]
            if stream == "gps":
                n = t.shape[0]
                nan3 = np.full((n, 3), np.nan)
                pos_std = nan3.copy()
                for j, c in enumerate(("pos_std_n_m", "pos_std_e_m", "pos_std_d_m")):
                    if c in pos:
                        pos_std[:, j] = d[:, pos[c]]
                vel_std = nan3.copy()
                if "vel_std_mps" in pos:
                    vel_std[:] = d[:, pos["vel_std_mps"]][:, None]
                for j, c in enumerate(("pos_std_n_m", "pos_std_e_m", "pos_std_d_m")):
                    if c in pos:
                        keep &= _range_mask(pos_std[:, j], lines, 0, np.inf, c, bad, keep)
                if "vel_std_mps" in pos:
                    keep &= _range_mask(vel_std[:, 0], lines, 0, np.inf, "vel_std_mps", bad, keep)
                cols = {
                    "lat_rad": np.deg2rad(d[:, pos["lat_deg"]]),
                    "lon_rad": np.deg2rad(d[:, pos["lon_deg"]]),
                    "h_m": d[:, pos["h_m"]].copy(),
                    "vel_n_mps": d[:, [pos["vn_mps"], pos["ve_mps"], pos["vd_mps"]]],
                    "sats": d[:, pos["sats"]].copy(),
                    "pdop": d[:, pos["pdop"]].copy(),
                    "pos_std_m": pos_std,
                    "vel_std_mps": vel_std,
                    "quality": np.zeros(n),
                }
            elif stream == "odometer":
                cols = {"speed_mps": d[:, 1].copy()}
            elif stream == "magnetometer":
                cols = {"mag_uT": d[:, 1:4].copy()}
            else:
                cols = {
                    "lat_rad": np.deg2rad(d[:, 1]),
                    "lon_rad": np.deg2rad(d[:, 2]),
                    "h_m": d[:, 3].copy(),
                    "vel_n_mps": d[:, 4:7].copy(),
                    "rpy_rad": np.deg2rad(d[:, 7:10]),
                }
            if not keep.all():
                t = t[keep]
                cols = {k: v[keep] for k, v in cols.items()}
            counts = _counts_delta(bad, before)
            before = dict(bad.counts)
            yield StreamData(stream, t, cols, src, counts, dict(meta))


# =========================================================================================
# RTKLIB .pos


class RtklibPosParams(_BadLineOptions, _GpsTimeOptions):
    """Options of ``format: rtklib_pos``."""

    min_quality: int | None = Field(
        None,
        ge=1,
        le=7,
        description="keep epochs with 1 <= Q <= this (1 fix, 2 float, 3 sbas, 4 dgps, 5 single, "
        "6 ppp); dropped epochs are counted as quality_rejected",
    )


#: RTKLIB column names -> how many data tokens they take (dms angles take 3).
_POS_DEFAULT_LLH = [
    "latitude(deg)",
    "longitude(deg)",
    "height(m)",
    "Q",
    "ns",
    "sdn(m)",
    "sde(m)",
    "sdu(m)",
    "sdne(m)",
    "sdeu(m)",
    "sdun(m)",
    "age(s)",
    "ratio",
]
_POS_DEFAULT_VEL = [
    "vn(m/s)",
    "ve(m/s)",
    "vu(m/s)",
    "sdvn",
    "sdve",
    "sdvu",
    "sdvne",
    "sdveu",
    "sdvun",
]


def _sq(x: np.ndarray) -> np.ndarray:
    """RTKLIB's signed square-root covariances back to covariances."""
    return np.sign(x) * x * x


def _ecef_to_llh(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF (N, 3) [m] -> geodetic lat, lon [rad], h [m] (WGS-84, iterative)."""
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    r2 = x * x + y * y
    lon = np.arctan2(y, x)
    zk = z.copy()
    for _ in range(10):
        s = zk / np.sqrt(r2 + zk * zk)
        v = _A / np.sqrt(1.0 - _E2 * s * s)
        zk = z + v * _E2 * s
    lat = np.arctan2(zk, np.sqrt(r2))
    s = np.sin(lat)
    v = _A / np.sqrt(1.0 - _E2 * s * s)
    h = np.sqrt(r2 + zk * zk) - v
    return lat, lon, h


def _dcm_ne(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation ECEF -> NED: ``v_n = C @ v_e``."""
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    c = np.empty(lat.shape + (3, 3))
    c[..., 0, :] = np.stack([-sl * co, -sl * so, cl], axis=-1)
    c[..., 1, :] = np.stack([-so, co, np.zeros_like(lat)], axis=-1)
    c[..., 2, :] = np.stack([-cl * co, -cl * so, -sl], axis=-1)
    return c


def _cov_from_sd(sd: np.ndarray) -> np.ndarray:
    """(N, 6) [s11, s22, s33, s12, s23, s31] (RTKLIB signed roots) -> (N, 3, 3) covariance."""
    c = np.empty((sd.shape[0], 3, 3))
    d = _sq(sd)
    c[:, 0, 0], c[:, 1, 1], c[:, 2, 2] = d[:, 0], d[:, 1], d[:, 2]
    c[:, 0, 1] = c[:, 1, 0] = d[:, 3]
    c[:, 1, 2] = c[:, 2, 1] = d[:, 4]
    c[:, 2, 0] = c[:, 0, 2] = d[:, 5]
    return c


_ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# RTKLIB llh covariances are (n, e, u); (n, e, u) -> (n, e, d) flips the third axis
_NEU_TO_NED = np.diag([1.0, 1.0, -1.0])


def _scan_comment_header(path: Path, comment: bytes, max_lines: int = 200) -> tuple[list[str], str]:
    """The leading comment lines and the first data line."""
    heads: list[str] = []
    first = ""
    with open(path, "rb") as f:
        for _ in range(max_lines):
            raw = f.readline()
            if not raw:
                break
            s = raw.decode("latin-1").strip()
            if not s:
                continue
            if s.startswith(comment.decode()):
                heads.append(s)
                continue
            first = s
            break
    return heads, first


class RtklibPosReader(_BaseReader):
    """RTKLIB solution files (``.pos``): the ``%`` header names the columns.

    Time: GPST/UTC/JST calendar (``2025/07/08 19:34:18.499``) or GPS week and TOW.
    Position: latitude/longitude in degrees or d m s, or x/y/z-ecef. ``sdn, sde, sdu`` and
    the cross terms become ``pos_std_m`` (N, 3) NED and ``pos_cov_m2`` (N, 3, 3);
    ``vn, ve, vu`` (up) become ``vel_n_mps`` NED (down = -up), their std ``vel_std_mps``.
    ``Q`` -> ``quality``, ``ns`` -> ``sats``; ``pdop`` is not in the file (NaN).
    Extra columns: ``pos_cov_m2``, ``vel_cov_m2ps2``, ``age_s``, ``ratio``.
    """

    streams: ClassVar[tuple[str, ...]] = ("gps",)
    format_name = "rtklib_pos"

    @classmethod
    def params_model(cls) -> type[Params]:
        return RtklibPosParams

    def _read(self, path: Path, stream: str) -> StreamData:
        p: RtklibPosParams = self.params
        src = str(path)
        if path.stat().st_size == 0:
            raise InputError(f"{src}:1: empty file, expected an RTKLIB solution (.pos)")
        heads, first = _scan_comment_header(path, b"%")
        if not first:
            raise InputError(f"{src}:{len(heads) + 1}: no solution lines, expected RTKLIB epochs")
        col_line = ""
        for hl in heads:
            if re.search(r"latitude|x-ecef|e-baseline", hl):
                col_line = hl
        time_sys = "GPST"
        if col_line:
            toks = col_line.lstrip("%").split()
            k0 = next(i for i, tk in enumerate(toks) if re.match(r"latitude|x-ecef|e-baseline", tk))
            tsys = " ".join(toks[:k0]).upper()
            if "UTC" in tsys:
                time_sys = "UTC"
            elif "JST" in tsys:
                time_sys = "JST"
            cols = toks[k0:]
        else:
            cols = list(_POS_DEFAULT_LLH)
        if cols and cols[0].startswith("e-baseline"):
            raise InputError(
                f"{src}:{len(heads)}: ENU baseline solutions are not supported, expected "
                "latitude/longitude/height or x/y/z-ecef (RTKLIB option out-solformat)"
            )
        calendar = "/" in first.split()[0]
        tnames = (
            ["year", "month", "day", "hour", "minute", "second"] if calendar else ["week", "tow"]
        )
        names: list[str] = list(tnames)
        where: dict[str, int] = {}
        for c in cols:
            key = c.split("(")[0]
            where[key] = len(names)
            if key in ("latitude", "longitude") and ("'" in c or '"' in c):
                names += [f"{key}_d", f"{key}_m", f"{key}_s"]
            else:
                names.append(c)
        n_first = len(first.replace("/", " ").replace(":", " ").split())
        if not col_line and n_first == len(names) + len(_POS_DEFAULT_VEL):
            for c in _POS_DEFAULT_VEL:
                where[c.split("(")[0]] = len(names)
                names.append(c)
        dms = "latitude_d" in names
        ecef = "x-ecef" in where
        if not ecef and "latitude" not in where:
            raise InputError(
                f"{src}:{len(heads)}: no latitude/longitude/height or x/y/z-ecef columns in the "
                "header, expected an RTKLIB .pos header"
            )
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)

        def transform(b: bytes) -> bytes:
            return b.replace(b"/", b" ").replace(b":", b" ") if calendar else b

        blocks = list(
            iter_numeric_csv(
                path,
                len(names),
                delimiter=None,
                comment="%",
                names=names,
                finite=False,
                bad=bad,
                transform=transform,
                source=src,
            )
        )
        d = np.concatenate([b.data for b in blocks])
        lines = np.concatenate([b.lines for b in blocks])
        if calendar:
            t = ts.calendar_to_gpst(
                d[:, 0].astype(np.int64),
                d[:, 1].astype(np.int64),
                d[:, 2].astype(np.int64),
                d[:, 3],
                d[:, 4],
                d[:, 5],
            )
            if time_sys == "JST":
                t = t - 9 * 3600.0
            if time_sys in ("UTC", "JST"):
                t = ts.utc_to_gpst(t)
        else:
            t = ts.week_seconds_to_gpst(d[:, 0].astype(np.int64), d[:, 1])
        keep = np.isfinite(t)
        for i in np.flatnonzero(~keep):
            bad.fault(
                int(lines[i]), "time is not a number, expected a date and time", "bad_numbers"
            )

        def col(key: str) -> np.ndarray:
            return d[:, where[key]] if key in where else np.full(d.shape[0], np.nan)

        if ecef:
            xyz = np.column_stack([col("x-ecef"), col("y-ecef"), col("z-ecef")])
            lat, lon, h = _ecef_to_llh(xyz)
        elif dms:

            def ang(prefix: str) -> np.ndarray:
                j = where[prefix]
                deg, mi, se = d[:, j], d[:, j + 1], d[:, j + 2]
                sgn = np.where(np.signbit(deg), -1.0, 1.0)
                return np.deg2rad(sgn * (np.abs(deg) + mi / 60.0 + se / 3600.0))

            lat, lon, h = ang("latitude"), ang("longitude"), col("height")
        else:
            lat, lon, h = np.deg2rad(col("latitude")), np.deg2rad(col("longitude")), col("height")
        keep &= _range_mask(np.rad2deg(lat), lines, -90, 90, "latitude", bad, keep)
        q = col("Q")
        q_ok = np.isnan(q) | ((q == np.round(q)) & (q >= 0) & (q <= 7)) | ~keep
        for i in np.flatnonzero(~q_ok):
            bad.fault(int(lines[i]), f"Q={q[i]:g}, expected an RTKLIB quality 0..7", "bad_values")
        keep &= q_ok
        n = d.shape[0]
        if ecef:
            C = _dcm_ne(lat, lon)
            names_sd = ["sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx"]
            cov_e = _cov_from_sd(np.column_stack([col(k) for k in names_sd]))
            pos_cov = C @ cov_e @ np.swapaxes(C, 1, 2)
            if "vx" in where:
                vel = np.einsum("nij,nj->ni", C, np.column_stack([col("vx"), col("vy"), col("vz")]))
                vcov_e = _cov_from_sd(
                    np.column_stack(
                        [col(k) for k in ["sdvx", "sdvy", "sdvz", "sdvxy", "sdvyz", "sdvzx"]]
                    )
                )
                vel_cov = C @ vcov_e @ np.swapaxes(C, 1, 2)
            else:
                vel = np.full((n, 3), np.nan)
                vel_cov = np.full((n, 3, 3), np.nan)
        else:
            neu = _cov_from_sd(
                np.column_stack([col(k) for k in ["sdn", "sde", "sdu", "sdne", "sdeu", "sdun"]])
            )
            pos_cov = _NEU_TO_NED @ neu @ _NEU_TO_NED
            vel = np.column_stack([col("vn"), col("ve"), -col("vu")])
            vneu = _cov_from_sd(
                np.column_stack(
                    [col(k) for k in ["sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun"]]
                )
            )
            vel_cov = _NEU_TO_NED @ vneu @ _NEU_TO_NED
        with np.errstate(invalid="ignore"):
            pos_std = np.sqrt(np.diagonal(pos_cov, axis1=1, axis2=2))
            vel_std = np.sqrt(np.diagonal(vel_cov, axis1=1, axis2=2))
        counts: dict[str, int] = {}
        if p.min_quality is not None:
            gate = (q >= 1) & (q <= p.min_quality)
            n_rej = int((keep & ~gate).sum())
            if n_rej:
                counts["quality_rejected"] = n_rej
            keep &= gate
        kept_idx = np.flatnonzero(keep)
        mono = check_increasing(t[kept_idx], lines[kept_idx], bad)
        keep[kept_idx[~mono]] = False
        tm = _TimeMapper(p.time, p.time_origin, src)
        cols_out = {
            "lat_rad": lat,
            "lon_rad": lon,
            "h_m": h,
            "vel_n_mps": vel,
            "sats": col("ns"),
            "pdop": np.full(n, np.nan),
            "pos_std_m": pos_std,
            "vel_std_mps": vel_std,
            "quality": np.nan_to_num(q, nan=0.0),
            "pos_cov_m2": pos_cov,
            "vel_cov_m2ps2": vel_cov,
            "age_s": col("age"),
            "ratio": col("ratio"),
        }
        cols_out = {k: v[keep] for k, v in cols_out.items()}
        if not keep.any():
            raise InputError(
                f"{src}:{int(lines[-1])}: no usable epochs left, expected RTKLIB solutions"
            )
        counts.update(bad.counts)
        meta = {
            "format": "rtklib_pos",
            "time_format": "calendar" if calendar else "week_tow",
            "time_system_file": time_sys,
            "position": "ecef" if ecef else ("llh_dms" if dms else "llh"),
            "columns": cols,
        }
        tt = tm(t[keep])
        meta.update(tm.meta())
        return StreamData("gps", tt, cols_out, src, counts, meta)


# =========================================================================================
# RTKLIB time tags and the IMU CSV they time


_TAG_MAGIC = b"TIMETAG RTKLIB"
_TAG_HEADER = 60 + 4 + 4 + 8


class TimeTags:
    """An RTKLIB time-tag file (``<stream file>.tag``), little-endian.

    Layout: a 60-byte text header beginning ``TIMETAG RTKLIB``, ``uint32 tick_f``,
    ``uint32 time_time``, ``float64 time_sec`` (start = ``time_time + time_sec``, GPST
    as Unix-style seconds), then records ``(uint32 tick_ms, uint32 file_pos)``: ``tick_ms``
    milliseconds after the start, the stream file had ``file_pos`` bytes.

    Attributes
    ----------
    t0 : float               start time, ``gpst_unix`` [s]
    n_records : int
    last_tick_ms : int       tick of the last record [ms]
    gaps : int               record intervals longer than the gap threshold
    largest_gap_s : float
    partial_record : bool    the file ends in a partial record (ignored)
    ticks, fpos : ndarray or None   all records (only when loaded with ``records=True``)
    """

    def __init__(self, path: Path, gap_s: float = 0.5, records: bool = False, chunk: int = 1 << 20):
        self.path = str(path)
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(_TAG_HEADER)
            if len(head) < _TAG_HEADER or not head.startswith(_TAG_MAGIC):
                shown = head[:20].decode("latin-1", "replace")
                raise InputError(
                    f"{self.path}:1: not an RTKLIB time-tag file (starts {shown!r}), expected a "
                    f"{_TAG_HEADER}-byte header beginning 'TIMETAG RTKLIB'"
                )
            self.header = head[:60].rstrip(b"\0").decode("latin-1")
            self.tick_f, time_time = struct.unpack("<II", head[60:68])
            (time_sec,) = struct.unpack("<d", head[68:76])
            self.t0 = float(time_time) + float(time_sec)
            n_rec = (size - _TAG_HEADER) // 8
            self.partial_record = (size - _TAG_HEADER) % 8 != 0
            if n_rec < 1:
                raise InputError(
                    f"{self.path}: record 1: no time-tag records, expected at least one"
                )
            self.n_records = int(n_rec)
            self.gaps = 0
            self.largest_gap_s = 0.0
            wrap = 0
            prev_tick: int | None = None
            prev_pos = -1
            all_t: list[np.ndarray] = []
            all_p: list[np.ndarray] = []
            done = 0
            while done < n_rec:
                k = min(chunk, n_rec - done)
                rec = np.frombuffer(f.read(8 * k), dtype="<u4").reshape(k, 2).astype(np.int64)
                tick = rec[:, 0]
                pos = rec[:, 1]
                # RTKLIB ticks are uint32 milliseconds: unwrap a wrap-around (49.7 days)
                tick = tick + (wrap << 32)
                full = np.concatenate([[prev_tick], tick]) if prev_tick is not None else tick
                d = np.diff(full)
                w = d < -(1 << 31)
                if w.any():
                    add = np.cumsum(w).astype(np.int64) << 32
                    if prev_tick is not None:
                        tick = tick + add
                    else:
                        tick[1:] += add
                    wrap += int(w.sum())
                    full = np.concatenate([[prev_tick], tick]) if prev_tick is not None else tick
                    d = np.diff(full)
                back = np.flatnonzero(d < 0)
                if back.size:
                    r = done + int(back[0]) + (0 if prev_tick is not None else 1) + 1
                    raise InputError(
                        f"{self.path}: record {r}: tick goes back by {int(-d[back[0]])} ms, "
                        "expected non-decreasing time tags"
                    )
                fp = np.concatenate([[prev_pos], pos])
                pb = np.flatnonzero(np.diff(fp) < 0)
                if pb.size:
                    r = done + int(pb[0]) + 1
                    raise InputError(
                        f"{self.path}: record {r}: file position goes back, expected "
                        "non-decreasing positions"
                    )
                big = d > gap_s * 1000.0
                self.gaps += int(big.sum())
                if big.any():
                    self.largest_gap_s = max(self.largest_gap_s, float(d[big].max()) / 1000.0)
                prev_tick = int(tick[-1])
                prev_pos = int(pos[-1])
                if records:
                    all_t.append(tick)
                    all_p.append(pos)
                done += k
            self.last_tick_ms = int(prev_tick)  # type: ignore[arg-type]
            self.last_pos = int(prev_pos)
            self.ticks = np.concatenate(all_t) if records else None
            self.fpos = np.concatenate(all_p) if records else None


def read_time_tags(path: str | os.PathLike[str], gap_s: float = 0.5) -> TimeTags:
    """Read a whole RTKLIB time-tag file (see :class:`TimeTags`)."""
    return TimeTags(Path(path), gap_s=gap_s, records=True)


class RtklibImuParams(_BadLineOptions, _GpsTimeOptions, _ImuOptions):
    """Options of ``format: rtklib_imu`` (IMU CSV logged by RTKLIB with a ``.tag`` file)."""

    tag_path: str | None = Field(
        None, description="time-tag file (default: the data path + '.tag'; relative to the config)"
    )
    tag_method: Literal["span", "fit"] = Field(
        "span",
        description="span: first kept sample at the tag start, last at the last tag's tick, "
        "counter spread linearly (RTKLIB-demo5 practice); fit: least-squares line of each "
        "line's arrival tick against the counter, shifted to the earliest arrival",
    )
    drop_edge_lines: bool = Field(
        True, description="drop the first and the last line (a log starts and stops mid-line)"
    )
    gravity_mps2: float = Field(G0, gt=0, description="value of the unit g [m/s^2]")
    tag_gap_s: float = Field(
        0.5, gt=0, description="time-tag intervals longer than this count as gaps"
    )
    max_rate_error: float = Field(
        0.01,
        gt=0,
        description="span: the tag and counter spans may differ by this fraction plus 1 s",
    )


_RTKIMU_NAMES = ["acc_x_g", "acc_y_g", "acc_z_g", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps", "t_ms"]


def _valid_row(line: bytes, n: int) -> list[float] | None:
    f = line.strip().split(b",")
    if len(f) != n:
        return None
    try:
        v = [float(x) for x in f]
    except ValueError:
        return None
    return v if all(math.isfinite(x) for x in v) else None


def _tail_info(path: Path, n_cols: int, drop_last: bool) -> tuple[int | None, float, int]:
    """``(end_byte, last_counter, n_dropped)`` from the end of the file.

    ``end_byte`` is where the dropped last line starts (``None`` if nothing is dropped);
    ``last_counter`` the counter (last field) of the last valid line before it.
    """
    size = path.stat().st_size
    take = min(size, 1 << 16)
    with open(path, "rb") as f:
        f.seek(size - take)
        tail = f.read(take)
    base = size - take
    body_end = len(tail)
    end_byte: int | None = None
    dropped = 0
    if drop_last:
        if tail.endswith(b"\n"):
            cut = tail.rfind(b"\n", 0, len(tail) - 1)
        else:
            cut = tail.rfind(b"\n")
        if cut < 0 and base > 0:
            raise InputError(f"{path}: the last line is longer than 64 KiB, expected text lines")
        end_byte = base + cut + 1
        body_end = cut + 1
        dropped = 1
    lines = tail[:body_end].split(b"\n")
    start = 1 if base > 0 else 0  # the first piece may be cut
    for ln in reversed(lines[start:]):
        v = _valid_row(ln, n_cols)
        if v is not None:
            return end_byte, v[-1], dropped
    raise InputError(f"{path}: no valid line near the end of the file, expected {n_cols} numbers")


def _line_arrivals(
    path: Path,
    tags: TimeTags,
    crlf: bool,
    skip_first: bool,
    end_byte: int | None,
    chunk: int = 4 << 20,
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Per data line: (counter, arrival tick [ms]) from the tag records' file positions."""
    assert tags.ticks is not None and tags.fpos is not None
    limit = path.stat().st_size if end_byte is None else end_byte
    off = 0
    n_lines_before = 0
    carry = b""
    first = True
    with open(path, "rb") as f:
        while off < limit or carry:
            data = f.read(min(chunk, limit - off)) if off < limit else b""
            base = off - len(carry)
            off += len(data)
            buf = carry + data
            cut = buf.rfind(b"\n") if data else len(buf) - 1
            if cut < 0:
                carry = buf
                continue
            part, carry = buf[: cut + 1], buf[cut + 1 :]
            if not data:
                carry = b""
            arr = np.frombuffer(part, dtype=np.uint8)
            nl = np.flatnonzero(arr == 10)
            ends = base + nl + 1
            if not part.endswith(b"\n"):
                ends = np.concatenate([ends, [base + len(part)]])
            idx = np.arange(ends.size) + n_lines_before
            n_lines_before += ends.size
            stream_end = ends + (idx + 1 if crlf else 0)
            rows = part.split(b"\n")
            if rows and rows[-1] == b"":
                rows.pop()
            cnt = np.full(len(rows), np.nan)
            for i, r in enumerate(rows):
                j = r.rfind(b",")
                try:
                    cnt[i] = float(r[j + 1 :])
                except ValueError:
                    pass
            if first and skip_first and cnt.size:
                cnt[0] = np.nan
            first = False
            rec = np.searchsorted(tags.fpos, stream_end[: cnt.size], side="left")
            ok = np.isfinite(cnt) & (rec < tags.fpos.size)
            yield cnt[ok], tags.ticks[rec[ok]].astype(np.float64)
            if not data:
                break


class RtklibImuReader(_BaseReader):
    """IMU CSV logged through RTKLIB (str2str/rtknavi) with a time-tag file.

    Data lines: ``acc_x, acc_y, acc_z [g], gyro_x, gyro_y, gyro_z [deg/s], t_ms`` (no
    header; ``t_ms`` the IMU's millisecond counter). Output: GPS time (see ``time``), SI
    rates in the *sensor* frame (mounting is the stream option ``mounting_rpy_deg``).
    The counter is mapped to GPST with the tag file (``tag_method``); the first and last
    lines are dropped (``partial_lines``) since a log starts and stops mid-line.
    """

    streams: ClassVar[tuple[str, ...]] = ("imu",)
    format_name = "rtklib_imu"
    streaming = ("imu",)

    @classmethod
    def params_model(cls) -> type[Params]:
        return RtklibImuParams

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: RtklibImuParams = self.params
        src = str(path)
        tag_path = _resolve(p.tag_path, self.ctx) if p.tag_path else Path(src + ".tag")
        if not tag_path.is_file():
            raise InputError(
                f"{src}: tag_path: no time-tag file {tag_path}, expected the RTKLIB .tag file "
                "beside the data (or set tag_path)"
            )
        if path.stat().st_size == 0:
            raise InputError(f"{src}:1: empty file, expected lines of {','.join(_RTKIMU_NAMES)}")
        tags = TimeTags(tag_path, p.tag_gap_s, records=(p.tag_method == "fit"))
        end_byte, c_last, n_tail = _tail_info(path, 7, p.drop_edge_lines)
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tm = _TimeMapper(p.time, p.time_origin, src)
        tracker = _ImuTracker(src, p.check_units, p.gravity_mps2, "g", p.gap_factor)
        before: dict[str, int] = {}
        first_block = True
        mapping: tuple[float, float, float] | None = None  # (c_first, offset_s, scale_s_per_count)
        meta: dict[str, Any] = {
            "format": "rtklib_imu",
            "frame": "sensor",
            "tag_file": str(tag_path),
            "tag_method": p.tag_method,
            "imu_samples": "as logged (rates)",
        }
        for blk in iter_numeric_csv(
            path,
            7,
            delimiter=",",
            skip_header=1 if p.drop_edge_lines else 0,
            names=_RTKIMU_NAMES,
            time_col=6,
            bad=bad,
            block_rows=block_rows,
            source=src,
            end_byte=end_byte,
        ):
            d = blk.data
            if mapping is None:
                c_first = float(d[0, 6])
                if c_last <= c_first:
                    raise InputError(
                        f"{src}:{blk.first_line}: the IMU counter does not advance between the "
                        f"first and the last line ({c_first:g} -> {c_last:g}), expected "
                        "increasing t_ms"
                    )
                if p.tag_method == "span":
                    span_c = (c_last - c_first) * 1e-3
                    span_t = tags.last_tick_ms * 1e-3
                    rel = span_t / span_c - 1.0
                    if abs(span_t - span_c) > p.max_rate_error * span_c + 1.0:
                        raise InputError(
                            f"{tags.path}: record {tags.n_records}: the time tags span "
                            f"{span_t:.3f} s but the IMU counter {span_c:.3f} s, expected the "
                            "same recording "
                            "(check tag_path, or tag_method: fit)"
                        )
                    mapping = (c_first, 0.0, span_t / (c_last - c_first))
                    meta["clock_rate_ppm"] = rel * 1e6
                else:
                    mapping = self._fit(path, tags, c_first, c_last, end_byte, p, meta)
            c0, off_s, scale = mapping
            t_gpst = tags.t0 + off_s + (d[:, 6] - c0) * scale
            t = tm(t_gpst)
            acc = d[:, 0:3] * p.gravity_mps2
            gyro = np.deg2rad(d[:, 3:6])
            gaps = tracker.update(t, gyro, acc, blk.lines)
            counts = _counts_delta(bad, before)
            before = dict(bad.counts)
            if gaps:
                counts["gaps"] = gaps
            if first_block:
                first_block = False
                edge = (1 if p.drop_edge_lines else 0) + n_tail
                if edge:
                    counts["partial_lines"] = edge
                if tags.gaps:
                    counts["tag_gaps"] = tags.gaps
                if tags.partial_record:
                    counts["tag_partial_record"] = 1
                meta.update(tm.meta())
                meta["tag_start_gpst_unix"] = tags.t0
                if tags.largest_gap_s:
                    meta["tag_largest_gap_s"] = tags.largest_gap_s
            yield _imu_data(t, gyro, acc, src, counts, {**meta, **tracker.meta()})

    @staticmethod
    def _fit(
        path: Path,
        tags: TimeTags,
        c_first: float,
        c_last: float,
        end_byte: int | None,
        p: RtklibImuParams,
        meta: dict[str, Any],
    ) -> tuple[float, float, float]:
        size = path.stat().st_size
        n_nl = 0
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(4 << 20), b""):
                n_nl += chunk.count(b"\n")
        if tags.last_pos == size:
            crlf = False
        elif tags.last_pos == size + n_nl:
            crlf = True  # logged with CR LF, stored with LF
        else:
            raise InputError(
                f"{tags.path}: record {tags.n_records}: the tags cover {tags.last_pos} bytes but "
                f"{path} has {size} ({size + n_nl} with CR LF), expected the tags of this file "
                "(tag_method: span does not need them to match)"
            )
        xm = 0.5 * (c_last - c_first)
        ym = 0.5 * tags.last_tick_ms
        s = np.zeros(5)
        for c, y in _line_arrivals(path, tags, crlf, p.drop_edge_lines, end_byte):
            x = c - c_first - xm
            yy = y - ym
            s += [x.size, x.sum(), yy.sum(), (x * x).sum(), (x * yy).sum()]
        n, sx, sy, sxx, sxy = s
        if n < 2:
            raise InputError(f"{tags.path}: record 1: too few tagged lines to fit the IMU clock")
        b = (n * sxy - sx * sy) / (n * sxx - sx * sx)
        a = (sy - b * sx) / n
        rmin, rmax = np.inf, -np.inf
        for c, y in _line_arrivals(path, tags, crlf, p.drop_edge_lines, end_byte):
            r = (y - ym) - (a + b * (c - c_first - xm))
            if r.size:
                rmin, rmax = min(rmin, float(r.min())), max(rmax, float(r.max()))
        # t_ms of counter c: ym + a + rmin + b * (c - c_first - xm)
        off_ms = ym + a + rmin - b * xm
        meta["clock_rate_ppm"] = float((b - 1.0) * 1e6)
        meta["arrival_spread_s"] = (rmax - rmin) * 1e-3
        meta["tag_crlf"] = crlf
        return c_first, off_ms * 1e-3, b * 1e-3


# =========================================================================================
# NMEA 0183


class NmeaParams(_BadLineOptions, _GpsTimeOptions):
    """Options of ``format: nmea``."""

    date: str | None = Field(
        None,
        description="UTC date YYYY-MM-DD of the first epoch, for files without RMC/ZDA dates",
    )
    require_checksum: bool = Field(True, description="a sentence without '*hh' checksum is bad")
    min_quality: int | None = Field(
        None, ge=1, le=7, description="keep epochs with 1 <= Q <= this (RTKLIB Q scale, see docs)"
    )
    leap_seconds: int | None = Field(
        None, description="GPS-UTC [s] to use instead of the built-in leap-second table"
    )

    @field_validator("date")
    @classmethod
    def _date_ok(cls, v: str | None) -> str | None:
        if v is not None and not re.fullmatch(r"\d{4}-\d{2}-\d{2}", v):
            raise ValueError(f"date {v!r}: expected YYYY-MM-DD")
        return v


#: NMEA GGA fix quality -> RTKLIB Q (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 7 DR, 0 none).
GGA_TO_Q = {1: 5, 2: 4, 3: 5, 4: 1, 5: 2, 6: 7, 7: 0, 8: 0, 9: 3}
#: RMC/GNS mode indicator -> RTKLIB Q.
RMC_MODE_TO_Q = {"A": 5, "D": 4, "R": 1, "F": 2, "E": 7, "P": 5, "S": 0, "M": 0}


def _nmea_checksum(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def _tod(f: str) -> float:
    """hhmmss.ss -> seconds of day."""
    if len(f) < 6:
        raise ValueError(f"time {f!r}")
    return int(f[0:2]) * 3600.0 + int(f[2:4]) * 60.0 + float(f[4:])


def _latlon(v: str, hemi: str, deg_digits: int) -> float:
    """ddmm.mmmm + N/S (or dddmm.mmmm + E/W) -> degrees (NaN if empty)."""
    if not v:
        return math.nan
    deg = int(v[:deg_digits])
    minutes = float(v[deg_digits:])
    if minutes >= 60.0 or hemi not in ("N", "S", "E", "W"):
        raise ValueError(f"{v},{hemi}")
    x = deg + minutes / 60.0
    return -x if hemi in ("S", "W") else x


def _num(v: str) -> float:
    return float(v) if v else math.nan


class _Epoch:
    __slots__ = (
        "tod",
        "line",
        "date_days",
        "lat",
        "lon",
        "alt",
        "sep",
        "q",
        "sats",
        "hdop",
        "pdop",
        "sog",
        "cog",
        "std",
        "rmc_ok",
    )

    def __init__(self, tod: float, line: int):
        self.tod = tod
        self.line = line
        self.date_days: int | None = None
        self.lat = self.lon = self.alt = self.sep = math.nan
        self.q: int | None = None
        self.sats = self.hdop = self.pdop = math.nan
        self.sog = self.cog = math.nan
        self.std = (math.nan, math.nan, math.nan)
        self.rmc_ok: bool | None = None


class NmeaReader(_BaseReader):
    """NMEA 0183 logs: GGA (position, fix quality, satellites, HDOP, geoid separation), RMC
    (date, speed, course), VTG (speed, course), and when present GST (position std), GSA
    (PDOP) and ZDA (date).

    Sentences with the same UTC time form one epoch; VTG and GSA (no time) join the
    epoch before them. Heights are ellipsoidal (altitude + geoid separation); velocity is
    horizontal (``vd`` NaN). UTC -> GPST with the leap-second table.
    """

    streams: ClassVar[tuple[str, ...]] = ("gps",)
    format_name = "nmea"

    @classmethod
    def params_model(cls) -> type[Params]:
        return NmeaParams

    def _read(self, path: Path, stream: str) -> StreamData:
        p: NmeaParams = self.params
        src = str(path)
        if path.stat().st_size == 0:
            raise InputError(f"{src}:1: empty file, expected NMEA 0183 sentences ($GPGGA,...)")
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        epochs: list[_Epoch] = []
        cur: _Epoch | None = None
        ignored = 0
        orphan = 0
        with open(path, "rb") as f:
            for line_no, raw in enumerate(f, start=1):
                s = raw.strip()
                if not s:
                    continue
                k = s.find(b"$")
                if k < 0:
                    bad.fault(
                        line_no, "not an NMEA sentence, expected a line '$...*hh'", "bad_sentences"
                    )
                    continue
                s = s[k:]
                star = s.rfind(b"*")
                if star >= 0:
                    body, cs = s[1:star], s[star + 1 : star + 3]
                    try:
                        want = int(cs, 16)
                    except ValueError:
                        want = -1
                    got = _nmea_checksum(body)
                    if want != got:
                        bad.fault(
                            line_no,
                            f"checksum {cs.decode('latin-1')!r} but the sentence sums to "
                            f"{got:02X}, expected a valid NMEA checksum",
                            "bad_checksum",
                        )
                        continue
                else:
                    if p.require_checksum:
                        bad.fault(
                            line_no,
                            "sentence without checksum, expected '*hh' at the end "
                            "(require_checksum: false accepts it)",
                            "bad_checksum",
                        )
                        continue
                    body = s[1:]
                try:
                    text = body.decode("ascii")
                except UnicodeDecodeError:
                    bad.fault(
                        line_no, "binary data, expected an ASCII NMEA sentence", "bad_sentences"
                    )
                    continue
                fields = text.split(",")
                addr = fields[0]
                if addr.startswith("P") or len(addr) < 5:
                    ignored += 1
                    continue
                kind = addr[-3:]
                try:
                    if kind in ("GGA", "RMC", "GST", "ZDA"):
                        tod = _tod(fields[1])
                        if cur is None or tod != cur.tod:
                            cur = _Epoch(tod, line_no)
                            epochs.append(cur)
                    elif kind in ("VTG", "GSA"):
                        if cur is None:
                            orphan += 1
                            continue
                    else:
                        ignored += 1
                        continue
                    self._apply(cur, kind, fields)
                except (ValueError, IndexError) as e:
                    bad.fault(
                        line_no,
                        f"bad {kind} sentence ({e}), expected NMEA 0183 fields",
                        "bad_sentences",
                    )
                    continue
        counts: dict[str, int] = {}
        if ignored:
            counts["ignored_sentences"] = ignored
        if orphan:
            counts["orphan_sentences"] = orphan
        return self._build(epochs, p, bad, counts, src)

    @staticmethod
    def _apply(e: _Epoch, kind: str, f: list[str]) -> None:
        if kind == "GGA":
            e.lat = _latlon(f[2], f[3], 2)
            e.lon = _latlon(f[4], f[5], 3)
            q = int(f[6]) if f[6] else 0
            e.q = GGA_TO_Q.get(q, 0) if q else 0
            e.sats = _num(f[7])
            e.hdop = _num(f[8])
            e.alt = _num(f[9])
            e.sep = _num(f[11]) if len(f) > 11 else math.nan
        elif kind == "RMC":
            e.rmc_ok = f[2] == "A"
            if math.isnan(e.lat) and e.rmc_ok:
                e.lat = _latlon(f[3], f[4], 2)
                e.lon = _latlon(f[5], f[6], 3)
            if f[7]:
                e.sog = float(f[7]) * _KNOT_MPS
            e.cog = _num(f[8])
            d = f[9]
            if d:
                if len(d) != 6:
                    raise ValueError(f"date {d!r}")
                yy = int(d[4:6])
                e.date_days = int(
                    ts.days_from_civil(
                        2000 + yy if yy < 80 else 1900 + yy, int(d[2:4]), int(d[0:2])
                    )
                )
            if e.q is None and len(f) > 12 and f[12]:
                e.q = RMC_MODE_TO_Q.get(f[12][0], 0) if e.rmc_ok else 0
        elif kind == "VTG":
            if len(f) > 2 and f[2] == "T":
                cog, kn, kmh = f[1], f[5] if len(f) > 5 else "", f[7] if len(f) > 7 else ""
            else:
                cog, kn, kmh = f[1], f[3] if len(f) > 3 else "", f[4] if len(f) > 4 else ""
            if kmh:
                e.sog = float(kmh) / 3.6
            elif kn:
                e.sog = float(kn) * _KNOT_MPS
            if cog:
                e.cog = float(cog)
        elif kind == "GST":
            e.std = (_num(f[6]), _num(f[7]), _num(f[8].split("*")[0]))
        elif kind == "GSA":
            if len(f) > 15:
                e.pdop = _num(f[15])
        elif kind == "ZDA":
            if f[2] and f[3] and f[4]:
                e.date_days = int(ts.days_from_civil(int(f[4]), int(f[3]), int(f[2])))

    def _build(
        self, epochs: list[_Epoch], p: NmeaParams, bad: BadLines, counts: dict[str, int], src: str
    ) -> StreamData:
        if not epochs:
            raise InputError(f"{src}:1: no GGA/RMC epochs, expected NMEA position sentences")
        n = len(epochs)
        tod = np.array([e.tod for e in epochs])
        lines = np.array([e.line for e in epochs], dtype=np.int64)
        days = np.array([e.date_days if e.date_days is not None else -(10**9) for e in epochs])
        known = days > -(10**9)
        if not known.any():
            if p.date is None:
                raise InputError(
                    f"{src}:{int(lines[0])}: no RMC or ZDA sentence with a date, expected one or "
                    "the reader option date: YYYY-MM-DD"
                )
            y, m, d = (int(x) for x in p.date.split("-"))
            days[0] = int(ts.days_from_civil(y, m, d))
            known[0] = True
        # fill unknown dates: forward from each known one (a drop of > 12 h in time of day is
        # a midnight), and backward before the first known date
        first_known = int(np.flatnonzero(known)[0])
        for i in range(first_known + 1, n):
            if not known[i]:
                days[i] = days[i - 1] + (1 if tod[i] < tod[i - 1] - 43200 else 0)
        for i in range(first_known - 1, -1, -1):
            days[i] = days[i + 1] - (1 if tod[i] > tod[i + 1] + 43200 else 0)
        utc = days * float(ts.SECONDS_PER_DAY) + tod
        t = utc + p.leap_seconds if p.leap_seconds is not None else ts.utc_to_gpst(utc)
        lat = np.array([e.lat for e in epochs])
        lon = np.array([e.lon for e in epochs])
        alt = np.array([e.alt for e in epochs])
        sep = np.array([e.sep for e in epochs])
        q = np.array([(e.q if e.q is not None else (5 if e.rmc_ok else 0)) for e in epochs], float)
        sog = np.array([e.sog for e in epochs])
        cog = np.deg2rad(np.array([e.cog for e in epochs]))
        vel = np.full((n, 3), np.nan)
        have_cog = np.isfinite(cog)
        vel[have_cog, 0] = sog[have_cog] * np.cos(cog[have_cog])
        vel[have_cog, 1] = sog[have_cog] * np.sin(cog[have_cog])
        still = ~have_cog & (sog == 0.0)
        vel[still, 0:2] = 0.0
        hdop = np.array([e.hdop for e in epochs])
        pdop = np.array([e.pdop for e in epochs])
        n_gsa = int(np.isfinite(pdop).sum())
        pdop = np.where(np.isfinite(pdop), pdop, hdop)
        std = np.array([e.std for e in epochs], dtype=float).reshape(n, 3)
        no_sep = np.isfinite(alt) & ~np.isfinite(sep)
        h = alt + np.where(np.isfinite(sep), sep, 0.0)
        keep = np.isfinite(lat) & np.isfinite(lon) & (q > 0)
        if (~keep).any():
            counts["no_fix"] = int((~keep).sum())
        if p.min_quality is not None:
            gate = keep & (q >= 1) & (q <= p.min_quality)
            if (keep & ~gate).any():
                counts["quality_rejected"] = int((keep & ~gate).sum())
            keep = gate
        idx = np.flatnonzero(keep)
        mono = check_increasing(t[idx], lines[idx], bad)
        keep[idx[~mono]] = False
        if not keep.any():
            raise InputError(
                f"{src}:{int(lines[-1])}: no epoch with a position fix, expected GGA/RMC fixes"
            )
        if no_sep[keep].any():
            counts["no_geoid_separation"] = int(no_sep[keep].sum())
        counts.update(bad.counts)
        tm = _TimeMapper(p.time, p.time_origin, src)
        tt = tm(t[keep])
        cols = {
            "lat_rad": np.deg2rad(lat[keep]),
            "lon_rad": np.deg2rad(lon[keep]),
            "h_m": h[keep],
            "vel_n_mps": vel[keep],
            "sats": np.array([e.sats for e in epochs])[keep],
            "pdop": pdop[keep],
            "pos_std_m": std[keep],
            "vel_std_mps": np.full((int(keep.sum()), 3), np.nan),
            "quality": q[keep],
            "hdop": hdop[keep],
        }
        meta = {
            "format": "nmea",
            "time_system_file": "UTC",
            "pdop_from": "GSA" if n_gsa == n else ("GSA, else HDOP" if n_gsa else "HDOP (no GSA)"),
            **tm.meta(),
        }
        return StreamData("gps", tt, cols, src, counts, meta)


# =========================================================================================
# KF-GINS text files


class KfGinsParams(_BadLineOptions, _ImuOptions):
    """Options of ``format: kfgins``."""

    time: TimeScale = Field(
        "gps_week_seconds",
        description="output scale: the files' GPS seconds of week as they are, gpst_unix "
        "(needs gps_week) or relative (to time_origin)",
    )
    gps_week: int | None = Field(None, ge=0, description="GPS week of the files' seconds of week")
    time_origin: float | str | None = Field(
        None, description="relative: origin as gpst_unix seconds or GPST calendar"
    )
    imu_columns: int = Field(7, ge=7, description="columns of the IMU file (the first 7 are used)")

    @model_validator(mode="after")
    def _week_needed(self) -> KfGinsParams:
        if self.time == "gpst_unix" and self.gps_week is None:
            raise ValueError("time: gpst_unix needs gps_week (the files hold seconds of week)")
        return self


def _sniff_delimiter(path: Path) -> str | None:
    with open(path, "rb") as f:
        for raw in f:
            s = raw.strip()
            if s and not s.startswith(b"#") and not s.startswith(b"%"):
                return "," if b"," in s else None
    return None


def _count_fields(path: Path, delimiter: str | None) -> int:
    with open(path, "rb") as f:
        for raw in f:
            s = raw.strip()
            if s and not s.startswith(b"#") and not s.startswith(b"%"):
                return len(s.split(delimiter.encode()) if delimiter else s.split())
    return 0


class KfGinsReader(_BaseReader):
    """KF-GINS text files (white space or comma separated, no header).

    - imu: ``time, dtheta_x, dtheta_y, dtheta_z [rad], dvel_x, dvel_y, dvel_z [m/s]``,
      increments over the interval ending at ``time`` (GPS seconds of week), FRD; turned
      into rates ``increment / (t_k - t_{k-1})`` (the first line only starts the clock).
    - gps: 7 columns ``time, lat, lon [deg], h [m], std_n, std_e, std_d [m]`` or 13 with
      ``vn, ve, vd`` after ``h`` and their std at the end (KF-GINS's layout).
    - reference (KF-GINS ``.nav``): ``week, time, lat, lon, h, vn, ve, vd, roll, pitch,
      yaw`` (degrees).
    """

    streams: ClassVar[tuple[str, ...]] = ("imu", "gps", "reference")
    format_name = "kfgins"
    streaming = ("imu",)

    @classmethod
    def params_model(cls) -> type[Params]:
        return KfGinsParams

    def _time(self, sow: np.ndarray, tm: _TimeMapper, week: np.ndarray | None = None) -> np.ndarray:
        p: KfGinsParams = self.params
        if p.time == "gps_week_seconds":
            return sow
        wk = week if week is not None else np.full(sow.shape, p.gps_week or 0)
        return tm(ts.week_seconds_to_gpst(wk.astype(np.int64), sow))

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: KfGinsParams = self.params
        src = str(path)
        if path.stat().st_size == 0:
            raise InputError(
                f"{src}:1: empty file, expected KF-GINS IMU lines of {p.imu_columns} numbers"
            )
        delim = _sniff_delimiter(path)
        names = ["time", "dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z"]
        names += [f"col{i + 1}" for i in range(7, p.imu_columns)]
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tm = _TimeMapper(
            p.time if p.time != "gps_week_seconds" else "gpst_unix", p.time_origin, src
        )
        tracker = _ImuTracker(src, p.check_units, 1.0, "m/s^2", p.gap_factor)
        t_prev: float | None = None
        before: dict[str, int] = {}
        meta = {
            "format": "kfgins",
            "imu_samples": "increments -> interval-average rates",
            "time_scale": p.time,
        }
        for blk in iter_numeric_csv(
            path,
            p.imu_columns,
            delimiter=delim,
            names=names,
            usecols=list(range(7)),
            time_col=0,
            bad=bad,
            block_rows=block_rows,
            source=src,
        ):
            d = blk.data
            sow = d[:, 0]
            keep, gyro, acc, dropped = _increments_to_rates(sow, d[:, 1:4], d[:, 4:7], t_prev)
            t_prev = float(sow[-1])
            t = self._time(sow[keep], tm)
            lines = blk.lines[keep]
            gaps = tracker.update(t, gyro, acc, lines) if t.size else 0
            counts = _counts_delta(bad, before)
            before = dict(bad.counts)
            if dropped:
                counts["first_increment_dropped"] = dropped
            if gaps:
                counts["gaps"] = gaps
            yield _imu_data(t, gyro, acc, src, counts, {**tm.meta(), **meta, **tracker.meta()})

    def _read(self, path: Path, stream: str) -> StreamData:
        p: KfGinsParams = self.params
        src = str(path)
        if path.stat().st_size == 0:
            raise InputError(f"{src}:1: empty file, expected KF-GINS {stream} lines")
        delim = _sniff_delimiter(path)
        nf = _count_fields(path, delim)
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tm = _TimeMapper(
            p.time if p.time != "gps_week_seconds" else "gpst_unix", p.time_origin, src
        )
        if stream == "gps":
            if nf not in (7, 13):
                nf = 7
            names = ["time", "lat_deg", "lon_deg", "h_m"]
            if nf == 13:
                names += ["vn", "ve", "vd", "std_n", "std_e", "std_d", "std_vn", "std_ve", "std_vd"]
            else:
                names += ["std_n", "std_e", "std_d"]
            blocks = list(
                iter_numeric_csv(
                    path,
                    nf,
                    delimiter=delim,
                    names=names,
                    time_col=0,
                    finite=[0, 1, 2, 3],
                    bad=bad,
                    source=src,
                )
            )
            d = np.concatenate([b.data for b in blocks])
            lines = np.concatenate([b.lines for b in blocks])
            keep = _range_mask(d[:, 1], lines, -90, 90, "lat_deg", bad)
            d = d[keep]
            n = d.shape[0]
            if nf == 13:
                vel, std, vstd = d[:, 4:7], d[:, 7:10], d[:, 10:13]
            else:
                vel, std, vstd = np.full((n, 3), np.nan), d[:, 4:7], np.full((n, 3), np.nan)
            cols = {
                "lat_rad": np.deg2rad(d[:, 1]),
                "lon_rad": np.deg2rad(d[:, 2]),
                "h_m": d[:, 3].copy(),
                "vel_n_mps": np.array(vel),
                "sats": np.full(n, np.nan),
                "pdop": np.full(n, np.nan),
                "pos_std_m": np.abs(std),
                "vel_std_mps": np.abs(vstd),
                "quality": np.zeros(n),
            }
            t = self._time(d[:, 0], tm)
            return StreamData(
                "gps",
                t,
                cols,
                src,
                dict(bad.counts),
                {"format": "kfgins", **tm.meta(), "time_scale": p.time},
            )
        names = [
            "week",
            "time",
            "lat_deg",
            "lon_deg",
            "h_m",
            "vn",
            "ve",
            "vd",
            "roll_deg",
            "pitch_deg",
            "yaw_deg",
        ]
        blocks = list(
            iter_numeric_csv(
                path, 11, delimiter=delim, names=names, time_col=1, bad=bad, source=src
            )
        )
        d = np.concatenate([b.data for b in blocks])
        week = d[:, 0] if np.all(d[:, 0] > 0) else None
        t = self._time(d[:, 1], tm, week)
        cols = {
            "lat_rad": np.deg2rad(d[:, 2]),
            "lon_rad": np.deg2rad(d[:, 3]),
            "h_m": d[:, 4].copy(),
            "vel_n_mps": d[:, 5:8].copy(),
            "rpy_rad": np.deg2rad(d[:, 8:11]),
        }
        return StreamData(
            "reference",
            t,
            cols,
            src,
            dict(bad.counts),
            {"format": "kfgins", **tm.meta(), "time_scale": p.time},
        )


# =========================================================================================
# generic CSV declared in the config


_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_GYRO_RATE_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "deg/h": math.pi / 180.0 / 3600.0}
_GYRO_INC_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
_ACC_RATE_UNITS = {"m/s^2": 1.0, "g": G0, "mg": G0 * 1e-3}
_ACC_INC_UNITS = {"m/s": 1.0}
_MAG_UNITS = {"uT": 1.0, "nT": 1e-3, "mG": 0.1, "G": 100.0}
_SPEED_UNITS = {"m/s": 1.0, "km/h": 1.0 / 3.6}
_ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}

#: Quantities per stream: key -> (width, required).
GENERIC_QUANTITIES: dict[str, dict[str, tuple[int, bool]]] = {
    "imu": {"t": (1, True), "gyro": (3, True), "acc": (3, True)},
    "gps": {
        "t": (1, True),
        "lat": (1, True),
        "lon": (1, True),
        "h": (1, True),
        "vel": (3, False),
        "sats": (1, False),
        "pdop": (1, False),
        "pos_std": (3, False),
        "vel_std": (3, False),
        "quality": (1, False),
    },
    "odometer": {"t": (1, True), "speed": (1, True)},
    "magnetometer": {"t": (1, True), "mag": (3, True)},
    "reference": {
        "t": (1, True),
        "lat": (1, True),
        "lon": (1, True),
        "h": (1, True),
        "vel": (3, True),
        "rpy": (3, True),
    },
}

ColumnRef = str | int


def _axes_matrix(axes: Sequence[str]) -> np.ndarray:
    """``axes: [-y, x, -z]`` -> the signed permutation M with ``out = M @ in``."""
    if len(axes) != 3:
        raise ValueError(f"axes {list(axes)}: expected three entries such as [-y, x, -z]")
    m = np.zeros((3, 3))
    seen = set()
    for i, a in enumerate(axes):
        mt = re.fullmatch(r"\s*([+-]?)\s*([xyzXYZ])\s*", str(a))
        if not mt:
            raise ValueError(f"axes entry {a!r}: expected x, y, z with an optional sign")
        j = "xyz".index(mt.group(2).lower())
        if j in seen:
            raise ValueError(f"axes {list(axes)}: axis {mt.group(2)} appears twice")
        seen.add(j)
        m[i, j] = -1.0 if mt.group(1) == "-" else 1.0
    if np.linalg.det(m) < 0:
        raise ValueError(
            f"axes {list(axes)} is a reflection (left-handed), expected a rotation of the axes"
        )
    return m


class GenericCsvParams(_BadLineOptions, _ImuOptions):
    """Options of ``format: generic_csv``: the file's layout, declared in the config.

    Example (an IMU log ``time_ms;ax;ay;az;gx;gy;gz`` in mg and deg/s, sensor axes
    x = right, y = forward, z = up)::

        inputs:
          imu:
            path: log.csv
            format: generic_csv
            delimiter: ";"
            columns: {t: time_ms, acc: [ax, ay, az], gyro: [gx, gy, gz]}
            time_unit: ms
            acc_unit: mg
            gyro_unit: deg/s
            axes: [y, x, -z]
    """

    columns: dict[str, ColumnRef | list[ColumnRef]] = Field(
        default_factory=dict,
        description="quantity -> column name (needs a header) or 0-based index; "
        "imu: t, gyro[3], acc[3]; gps: t, lat, lon, h, vel[3], sats, pdop, pos_std[3|1], "
        "vel_std[3|1], quality; odometer: t, speed; magnetometer: t, mag[3]; "
        "reference: t, lat, lon, h, vel[3], rpy[3]",
    )
    delimiter: str = Field(",", description="field separator; 'whitespace' for runs of blanks")
    header_lines: int = Field(1, ge=0, description="lines before the data; names from the last")
    comment: str | None = Field("#", description="lines starting with this are ignored")
    time_unit: Literal["s", "ms", "us", "ns"] = Field("s", description="unit of the time column")
    time_base_s: float = Field(
        0.0, description="t = time_base_s + time column * time_unit [s] (before time_offset_s)"
    )
    gyro_unit: Literal["rad/s", "deg/s", "deg/h", "rad", "deg"] = Field(
        "rad/s", description="gyro unit; rad or deg with increments: true"
    )
    acc_unit: Literal["m/s^2", "g", "mg", "m/s"] = Field(
        "m/s^2", description="accelerometer unit; m/s with increments: true"
    )
    increments: bool = Field(
        False, description="imu values are increments over the interval ending at t, not rates"
    )
    instantaneous: bool = Field(
        False, description="imu rates are instantaneous samples (converted to interval averages)"
    )
    axes: list[str] | None = Field(
        None,
        description="body axis i = signed file axis: [-y, x, -z] means x_out = -y_in, "
        "y_out = x_in, z_out = -z_in (imu, magnetometer); applied before mounting_rpy_deg",
    )
    angle_unit: Literal["deg", "rad"] = Field("deg", description="lat, lon, roll, pitch, yaw")
    mag_unit: Literal["uT", "nT", "mG", "G"] = Field("uT", description="magnetometer unit")
    speed_unit: Literal["m/s", "km/h"] = Field("m/s", description="speed and velocity unit")
    vel_frame: Literal["ned", "enu"] = Field("ned", description="frame of the vel columns")
    gravity_mps2: float = Field(G0, gt=0, description="value of the unit g [m/s^2]")

    @model_validator(mode="after")
    def _units_match(self) -> GenericCsvParams:
        if self.increments:
            if self.gyro_unit not in _GYRO_INC_UNITS or self.acc_unit not in _ACC_INC_UNITS:
                raise ValueError(
                    f"increments: true needs gyro_unit rad|deg and acc_unit m/s, got "
                    f"{self.gyro_unit} and {self.acc_unit}"
                )
            if self.instantaneous:
                raise ValueError("increments and instantaneous exclude each other")
        elif self.gyro_unit not in _GYRO_RATE_UNITS or self.acc_unit not in _ACC_RATE_UNITS:
            raise ValueError(
                f"rates need gyro_unit rad/s|deg/s|deg/h and acc_unit m/s^2|g|mg, got "
                f"{self.gyro_unit} and {self.acc_unit} (increments: true for rad/deg and m/s)"
            )
        if self.axes is not None:
            _axes_matrix(self.axes)
        return self


class GenericCsvReader(_BaseReader):
    """Delimited text of numbers whose layout the config declares (``GenericCsvParams``)."""

    streams: ClassVar[tuple[str, ...]] = STREAMS
    format_name = "generic_csv"
    streaming = STREAMS

    @classmethod
    def params_model(cls) -> type[Params]:
        return GenericCsvParams

    def _layout(self, path: Path, stream: str) -> tuple[list[str], int, dict[str, list[int]]]:
        p: GenericCsvParams = self.params
        src = str(path)
        delim = None if p.delimiter.lower() == "whitespace" else p.delimiter
        quantities = GENERIC_QUANTITIES[stream]
        if not p.columns:
            raise InputError(
                f"{src}: inputs.{stream}.columns: generic_csv needs the columns of "
                f"{', '.join(k for k, (_, r) in quantities.items() if r)}, expected e.g. "
                "columns: {t: 0, gyro: [1, 2, 3], acc: [4, 5, 6]}"
            )
        unknown = [k for k in p.columns if k not in quantities]
        if unknown:
            raise InputError(
                f"{src}: inputs.{stream}.columns.{unknown[0]}: not a {stream} quantity, expected "
                f"one of {', '.join(quantities)}"
            )
        missing = [k for k, (_, r) in quantities.items() if r and k not in p.columns]
        if missing:
            raise InputError(
                f"{src}: inputs.{stream}.columns: {missing[0]} is missing, expected the columns of "
                f"{', '.join(k for k, (_, r) in quantities.items() if r)}"
            )
        names: list[str] = []
        if path.stat().st_size == 0:
            raise InputError(
                f"{src}:1: empty file, expected {p.header_lines} header line(s) and data"
            )
        if p.header_lines:
            with open(path, "rb") as f:
                head = [f.readline() for _ in range(p.header_lines)]
            text = head[-1].decode("utf-8", "replace").lstrip("\ufeff").strip()
            names = [n.strip() for n in (text.split(delim) if delim else text.split())]
        n_cols = 0
        with open(path, "rb") as f:
            for i, raw in enumerate(f):
                if i < p.header_lines:
                    continue
                s = raw.strip()
                if s and not (p.comment and s.startswith(p.comment.encode())):
                    n_cols = len(s.split(delim.encode()) if delim else s.split())
                    break
        if n_cols == 0:
            raise InputError(f"{src}:{p.header_lines + 1}: no data lines, expected numbers")
        cols: dict[str, list[int]] = {}
        for key, ref in p.columns.items():
            width = quantities[key][0]
            refs = ref if isinstance(ref, list) else [ref]
            if key in ("pos_std", "vel_std") and len(refs) == 1:
                refs = refs * 3
            if len(refs) != width:
                raise InputError(
                    f"{src}: inputs.{stream}.columns.{key}: {len(refs)} columns, expected {width}"
                )
            idx = []
            for r in refs:
                if isinstance(r, int):
                    if not 0 <= r < n_cols:
                        raise InputError(
                            f"{src}: inputs.{stream}.columns.{key}: index {r} outside the "
                            f"{n_cols} columns of the file (0-based)"
                        )
                    idx.append(r)
                else:
                    if not names:
                        raise InputError(
                            f"{src}: inputs.{stream}.columns.{key}: column name {r!r} needs a "
                            "header (header_lines >= 1), or give a 0-based index"
                        )
                    if r not in names:
                        raise InputError(
                            f"{src}:{p.header_lines}: no column {r!r} in the header, "
                            f"expected one of {', '.join(names)}"
                        )
                    idx.append(names.index(r))
            cols[key] = idx
        if not names:
            names = [f"column{i + 1}" for i in range(n_cols)]
        elif len(names) != n_cols:
            raise InputError(
                f"{src}:{p.header_lines + 1}: {n_cols} columns, expected {len(names)} as in the "
                "header"
            )
        return names, n_cols, cols

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: GenericCsvParams = self.params
        src = str(path)
        names, n_cols, cols = self._layout(path, stream)
        delim = None if p.delimiter.lower() == "whitespace" else p.delimiter
        usecols: list[int] = []
        pos: dict[str, slice] = {}
        for key, idx in cols.items():
            pos[key] = slice(len(usecols), len(usecols) + len(idx))
            usecols += idx
        t_slot = pos["t"].start
        must = list(range(len(usecols))) if stream not in ("gps",) else [t_slot]
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        unit_t = _TIME_UNITS[p.time_unit]
        axes = _axes_matrix(p.axes) if p.axes is not None else None
        if stream == "imu":
            fg = (_GYRO_INC_UNITS if p.increments else _GYRO_RATE_UNITS)[p.gyro_unit]
            fa = (_ACC_INC_UNITS if p.increments else _ACC_RATE_UNITS)[p.acc_unit]
            if p.acc_unit in ("g", "mg"):
                fa *= p.gravity_mps2 / G0
        tracker = _ImuTracker(
            src,
            p.check_units,
            (1.0 if p.increments else _ACC_RATE_UNITS.get(p.acc_unit, 1.0)),
            p.acc_unit if not p.increments else "m/s^2",
            p.gap_factor,
        )
        t_prev: float | None = None
        last: tuple[np.ndarray, np.ndarray] | None = None
        before: dict[str, int] = {}
        meta = {
            "format": "generic_csv",
            "columns": {k: [names[i] for i in v] for k, v in cols.items()},
        }
        ang = _ANGLE_UNITS[p.angle_unit]
        for blk in iter_numeric_csv(
            path,
            n_cols,
            delimiter=delim,
            skip_header=p.header_lines,
            comment=p.comment,
            names=names,
            usecols=usecols,
            finite=must,
            time_col=t_slot,
            bad=bad,
            block_rows=block_rows,
            source=src,
        ):
            d = blk.data
            t = p.time_base_s + d[:, t_slot] * unit_t

            def q(key: str, d: np.ndarray = d) -> np.ndarray:
                return d[:, pos[key]]

            counts: dict[str, int] = {}
            if stream == "imu":
                gyro, acc = q("gyro") * fg, q("acc") * fa
                if axes is not None:
                    gyro, acc = gyro @ axes.T, acc @ axes.T
                lines = blk.lines
                if p.increments:
                    keep, gyro, acc, dropped = _increments_to_rates(t, gyro, acc, t_prev)
                    t_prev = float(t[-1])
                    t, lines = t[keep], lines[keep]
                    if dropped:
                        counts["first_increment_dropped"] = dropped
                elif p.instantaneous:
                    pg = np.vstack([last[0] if last else gyro[:1], gyro[:-1]])
                    pa = np.vstack([last[1] if last else acc[:1], acc[:-1]])
                    last = (gyro[-1].copy(), acc[-1].copy())
                    gyro, acc = 0.5 * (gyro + pg), 0.5 * (acc + pa)
                gaps = tracker.update(t, gyro, acc, lines) if t.size else 0
                if gaps:
                    counts["gaps"] = gaps
                counts.update(_counts_delta(bad, before))
                before = dict(bad.counts)
                yield _imu_data(t, gyro, acc, src, counts, {**meta, **tracker.meta()})
                continue
            n = t.shape[0]
            out: dict[str, np.ndarray]
            if stream == "odometer":
                out = {"speed_mps": q("speed")[:, 0] * _SPEED_UNITS[p.speed_unit]}
            elif stream == "magnetometer":
                m = q("mag") * _MAG_UNITS[p.mag_unit]
                out = {"mag_uT": m @ axes.T if axes is not None else m}
            else:
                vel = (
                    q("vel") * _SPEED_UNITS[p.speed_unit]
                    if "vel" in pos
                    else np.full((n, 3), np.nan)
                )
                if p.vel_frame == "enu":
                    vel = vel @ _ENU_TO_NED.T
                out = {
                    "lat_rad": q("lat")[:, 0] * ang,
                    "lon_rad": q("lon")[:, 0] * ang,
                    "h_m": q("h")[:, 0].copy(),
                    "vel_n_mps": vel,
                }
                if stream == "reference":
                    out["rpy_rad"] = q("rpy") * ang
                else:
                    for key, col in (("sats", "sats"), ("pdop", "pdop"), ("quality", "quality")):
                        out[col] = q(key)[:, 0].copy() if key in pos else np.full(n, np.nan)
                    if "quality" not in pos:
                        out["quality"] = np.zeros(n)
                    out["pos_std_m"] = (
                        q("pos_std").copy() if "pos_std" in pos else np.full((n, 3), np.nan)
                    )
                    vs = (
                        q("vel_std") * _SPEED_UNITS[p.speed_unit]
                        if "vel_std" in pos
                        else np.full((n, 3), np.nan)
                    )
                    out["vel_std_mps"] = vs
                keep = _range_mask(np.rad2deg(out["lat_rad"]), blk.lines, -90, 90, "latitude", bad)
                if not keep.all():
                    t = t[keep]
                    out = {k: v[keep] for k, v in out.items()}
            counts.update(_counts_delta(bad, before))
            before = dict(bad.counts)
            yield StreamData(stream, t, out, src, counts, dict(meta))


# =========================================================================================
# registration


def _summary(cls: type[_BaseReader]) -> str:
    return (cls.__doc__ or "").strip().splitlines()[0]


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    """The builtin readers (factories are the reader classes: ``cls(params, ctx)``)."""
    return [
        ComponentSpec(
            "reader",
            "fusionkit_csv",
            CsvParams,
            FusionkitCsvReader,
            "fusionkit native CSV (imu.csv, gps.csv, odo.csv, mag.csv, truth.csv)",
        ),
        ComponentSpec(
            "reader",
            "rtklib_pos",
            RtklibPosParams,
            RtklibPosReader,
            "RTKLIB solution .pos: position, velocity, Q, ns, per-epoch std (GPST)",
        ),
        ComponentSpec(
            "reader",
            "rtklib_imu",
            RtklibImuParams,
            RtklibImuReader,
            "IMU CSV logged by RTKLIB (g, deg/s, ms counter) timed by its .tag file",
        ),
        ComponentSpec(
            "reader",
            "nmea",
            NmeaParams,
            NmeaReader,
            "NMEA 0183 GGA/RMC/VTG (GST, GSA, ZDA) with checksums; UTC -> GPST",
        ),
        ComponentSpec(
            "reader",
            "kfgins",
            KfGinsParams,
            KfGinsReader,
            "KF-GINS text: IMU increments, GNSS positions with std, .nav reference",
        ),
        ComponentSpec(
            "reader",
            "generic_csv",
            GenericCsvParams,
            GenericCsvReader,
            "any delimited text: columns, units, axes and time scale declared in config",
        ),
    ]
