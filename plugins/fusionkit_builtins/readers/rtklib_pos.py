"""``rtklib_pos``: RTKLIB solution files (``.pos``), the gps stream."""

from __future__ import annotations

import re
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.io.csvio import BadLines, check_increasing, concat_blocks, iter_numeric_csv
from fusionkit.nav import earth
from fusionkit.plugin import Params, StreamData
from fusionkit_builtins.readers.common import (
    BadLineOptions,
    BaseReader,
    GpsTimeOptions,
    TimeMapper,
    range_mask,
)


class RtklibPosParams(BadLineOptions, GpsTimeOptions):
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


def _cov_from_sd(sd: np.ndarray) -> np.ndarray:
    """(N, 6) [s11, s22, s33, s12, s23, s31] (RTKLIB signed roots) -> (N, 3, 3) covariance."""
    c = np.empty((sd.shape[0], 3, 3))
    d = _sq(sd)
    c[:, 0, 0], c[:, 1, 1], c[:, 2, 2] = d[:, 0], d[:, 1], d[:, 2]
    c[:, 0, 1] = c[:, 1, 0] = d[:, 3]
    c[:, 1, 2] = c[:, 2, 1] = d[:, 4]
    c[:, 2, 0] = c[:, 0, 2] = d[:, 5]
    return c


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


class RtklibPosReader(BaseReader):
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
        tnames = ["year", "month", "day", "hour", "minute", "second"] if calendar else ["week", "tow"]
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
        d, lines = concat_blocks(blocks, len(names))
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
            bad.fault(int(lines[i]), "time is not a number, expected a date and time", "bad_numbers")

        def col(key: str) -> np.ndarray:
            return d[:, where[key]] if key in where else np.full(d.shape[0], np.nan)

        if ecef:
            xyz = np.column_stack([col("x-ecef"), col("y-ecef"), col("z-ecef")])
            lat, lon, h = earth.ecef_to_lla(xyz)
        elif dms:

            def ang(prefix: str) -> np.ndarray:
                j = where[prefix]
                deg, mi, se = d[:, j], d[:, j + 1], d[:, j + 2]
                sgn = np.where(np.signbit(deg), -1.0, 1.0)
                return np.deg2rad(sgn * (np.abs(deg) + mi / 60.0 + se / 3600.0))

            lat, lon, h = ang("latitude"), ang("longitude"), col("height")
        else:
            lat, lon, h = np.deg2rad(col("latitude")), np.deg2rad(col("longitude")), col("height")
        keep &= range_mask(np.rad2deg(lat), lines, -90, 90, "latitude", bad, keep)
        q = col("Q")
        q_ok = np.isnan(q) | ((q == np.round(q)) & (q >= 0) & (q <= 7)) | ~keep
        for i in np.flatnonzero(~q_ok):
            bad.fault(int(lines[i]), f"Q={q[i]:g}, expected an RTKLIB quality 0..7", "bad_values")
        keep &= q_ok
        n = d.shape[0]
        # standard deviations (signed roots, m or m/s): finite and below 10 km, else the line is bad
        sd_keys = [k for k in where if k.startswith("sd")]
        for k in sd_keys:
            keep &= range_mask(col(k), lines, -1e4, 1e4, k, bad, keep)
        if sd_keys and not keep.all():
            d = d.copy()
            for k in sd_keys:
                d[~keep, where[k]] = np.nan  # dropped rows: no overflow in the covariances below
        if ecef:
            C = earth.dcm_ecef_to_ned(lat, lon)
            names_sd = ["sdx", "sdy", "sdz", "sdxy", "sdyz", "sdzx"]
            cov_e = _cov_from_sd(np.column_stack([col(k) for k in names_sd]))
            pos_cov = C @ cov_e @ np.swapaxes(C, 1, 2)
            if "vx" in where:
                vel = np.einsum("nij,nj->ni", C, np.column_stack([col("vx"), col("vy"), col("vz")]))
                vcov_e = _cov_from_sd(
                    np.column_stack([col(k) for k in ["sdvx", "sdvy", "sdvz", "sdvxy", "sdvyz", "sdvzx"]])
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
                np.column_stack([col(k) for k in ["sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun"]])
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
        tm = TimeMapper(p.time, p.time_origin, src)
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
            raise InputError(f"{src}:{int(lines[-1])}: no usable epochs left, expected RTKLIB solutions")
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
