"""``rtklib_imu``: an IMU CSV logged through RTKLIB, timed by its ``.tag`` file."""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from fusionkit.constants import G0
from fusionkit.errors import InputError
from fusionkit.io.csvio import BadLines, iter_numeric_csv
from fusionkit.plugin import Params, StreamData
from fusionkit_builtins.readers.common import (
    BadLineOptions,
    BaseReader,
    GpsTimeOptions,
    ImuOptions,
    ImuTracker,
    NewCounts,
    TimeMapper,
    imu_data,
    resolve_path,
)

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
                raise InputError(f"{self.path}: record 1: no time-tag records, expected at least one")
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
                        f"{self.path}: record {r}: file position goes back, expected non-decreasing positions"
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


class RtklibImuParams(BadLineOptions, GpsTimeOptions, ImuOptions):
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
    tag_gap_s: float = Field(0.5, gt=0, description="time-tag intervals longer than this count as gaps")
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


class RtklibImuReader(BaseReader):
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
        tag_path = resolve_path(p.tag_path, self.ctx) if p.tag_path else Path(src + ".tag")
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
        tm = TimeMapper(p.time, p.time_origin, src)
        tracker = ImuTracker(src, p.check_units, p.gravity_mps2, "g", p.gap_factor)
        new_counts = NewCounts(bad)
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
            counts = new_counts()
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
            yield imu_data(t, gyro, acc, src, counts, {**meta, **tracker.meta()})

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
