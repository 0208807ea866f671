"""``nmea``: NMEA 0183 logs (GGA/RMC/VTG, with GST, GSA, ZDA when present), the gps stream."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field, field_validator

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.io.csvio import BadLines, check_increasing
from fusionkit.plugin import Params, StreamData
from fusionkit_builtins.readers.common import BadLineOptions, BaseReader, GpsTimeOptions, TimeMapper

#: One knot [m/s].
_KNOT_MPS = 1852.0 / 3600.0


class NmeaParams(BadLineOptions, GpsTimeOptions):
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


class NmeaReader(BaseReader):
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
                    bad.fault(line_no, "not an NMEA sentence, expected a line '$...*hh'", "bad_sentences")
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
                    bad.fault(line_no, "binary data, expected an ASCII NMEA sentence", "bad_sentences")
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
                    ts.days_from_civil(2000 + yy if yy < 80 else 1900 + yy, int(d[2:4]), int(d[0:2]))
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
            raise InputError(f"{src}:{int(lines[-1])}: no epoch with a position fix, expected GGA/RMC fixes")
        if no_sep[keep].any():
            counts["no_geoid_separation"] = int(no_sep[keep].sum())
        counts.update(bad.counts)
        tm = TimeMapper(p.time, p.time_origin, src)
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
