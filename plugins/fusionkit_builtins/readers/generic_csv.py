"""``generic_csv``: delimited text whose layout (columns, units, axes) the config declares."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from fusionkit.constants import G0
from fusionkit.errors import InputError
from fusionkit.io.csvio import BadLines, iter_numeric_csv
from fusionkit.plugin import STREAMS, Params, StreamData
from fusionkit_builtins.readers.common import (
    ACC_RATE_UNITS,
    ENU_TO_NED,
    BadLineOptions,
    BaseReader,
    ImuOptions,
    ImuTracker,
    NewCounts,
    imu_data,
    increments_to_rates,
    interval_averages,
    range_mask,
)

_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_GYRO_RATE_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "deg/h": math.pi / 180.0 / 3600.0}
_GYRO_INC_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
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
        raise ValueError(f"axes {list(axes)} is a reflection (left-handed), expected a rotation of the axes")
    return m


class GenericCsvParams(BadLineOptions, ImuOptions):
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
        elif self.gyro_unit not in _GYRO_RATE_UNITS or self.acc_unit not in ACC_RATE_UNITS:
            raise ValueError(
                f"rates need gyro_unit rad/s|deg/s|deg/h and acc_unit m/s^2|g|mg, got "
                f"{self.gyro_unit} and {self.acc_unit} (increments: true for rad/deg and m/s)"
            )
        if self.axes is not None:
            _axes_matrix(self.axes)
        return self


class GenericCsvReader(BaseReader):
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
            raise InputError(f"{src}:1: empty file, expected {p.header_lines} header line(s) and data")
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
                f"{src}:{p.header_lines + 1}: {n_cols} columns, expected {len(names)} as in the header"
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
            fa = (_ACC_INC_UNITS if p.increments else ACC_RATE_UNITS)[p.acc_unit]
            if p.acc_unit in ("g", "mg"):
                fa *= p.gravity_mps2 / G0
        tracker = ImuTracker(
            src,
            p.check_units,
            (1.0 if p.increments else ACC_RATE_UNITS.get(p.acc_unit, 1.0)),
            p.acc_unit if not p.increments else "m/s^2",
            p.gap_factor,
        )
        t_prev: float | None = None
        last: tuple[np.ndarray, np.ndarray] | None = None
        new_counts = NewCounts(bad)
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
                    keep, gyro, acc, dropped = increments_to_rates(t, gyro, acc, t_prev)
                    t_prev = float(t[-1])
                    t, lines = t[keep], lines[keep]
                    if dropped:
                        counts["first_increment_dropped"] = dropped
                elif p.instantaneous:
                    gyro, acc, last = interval_averages(gyro, acc, last)
                gaps = tracker.update(t, gyro, acc, lines) if t.size else 0
                if gaps:
                    counts["gaps"] = gaps
                counts.update(new_counts())
                yield imu_data(t, gyro, acc, src, counts, {**meta, **tracker.meta()})
                continue
            n = t.shape[0]
            out: dict[str, np.ndarray]
            if stream == "odometer":
                out = {"speed_mps": q("speed")[:, 0] * _SPEED_UNITS[p.speed_unit]}
            elif stream == "magnetometer":
                m = q("mag") * _MAG_UNITS[p.mag_unit]
                out = {"mag_uT": m @ axes.T if axes is not None else m}
            else:
                vel = q("vel") * _SPEED_UNITS[p.speed_unit] if "vel" in pos else np.full((n, 3), np.nan)
                if p.vel_frame == "enu":
                    vel = vel @ ENU_TO_NED.T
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
                    out["pos_std_m"] = q("pos_std").copy() if "pos_std" in pos else np.full((n, 3), np.nan)
                    vs = (
                        q("vel_std") * _SPEED_UNITS[p.speed_unit]
                        if "vel_std" in pos
                        else np.full((n, 3), np.nan)
                    )
                    out["vel_std_mps"] = vs
                keep = range_mask(np.rad2deg(out["lat_rad"]), blk.lines, -90, 90, "latitude", bad)
                if not keep.all():
                    t = t[keep]
                    out = {k: v[keep] for k, v in out.items()}
            counts.update(new_counts())
            yield StreamData(stream, t, out, src, counts, dict(meta))
