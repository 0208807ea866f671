"""``kfgins``: KF-GINS text files (IMU increments, GNSS, ``.nav`` reference)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field, model_validator

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.io.csvio import BadLines, concat_blocks, iter_numeric_csv
from fusionkit.plugin import Params, StreamData
from fusionkit_builtins.readers.common import (
    BadLineOptions,
    BaseReader,
    ImuOptions,
    ImuTracker,
    NewCounts,
    TimeMapper,
    TimeScale,
    imu_data,
    increments_to_rates,
    range_mask,
    reference_columns,
)


class KfGinsParams(BadLineOptions, ImuOptions):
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


def _first_data_line(path: Path) -> bytes:
    """The first line that is neither blank nor a ``#``/``%`` comment (b"" if none)."""
    with open(path, "rb") as f:
        for raw in f:
            s = raw.strip()
            if s and not s.startswith(b"#") and not s.startswith(b"%"):
                return s
    return b""


def _sniff_delimiter(path: Path) -> str | None:
    """Comma if the first data line has one, else white space (None)."""
    return "," if b"," in _first_data_line(path) else None


def _count_fields(path: Path, delimiter: str | None) -> int:
    s = _first_data_line(path)
    return len(s.split(delimiter.encode()) if delimiter else s.split()) if s else 0


class KfGinsReader(BaseReader):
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

    def _time_mapper(self, src: str) -> TimeMapper:
        """GPST -> the output scale; gps_week_seconds passes the seconds of week through."""
        p: KfGinsParams = self.params
        return TimeMapper(p.time if p.time != "gps_week_seconds" else "gpst_unix", p.time_origin, src)

    def _data(
        self, stream: str, t: np.ndarray, cols: dict[str, np.ndarray], src: str, bad: BadLines, tm: TimeMapper
    ) -> StreamData:
        meta = {"format": "kfgins", **tm.meta(), "time_scale": self.params.time}
        return StreamData(stream, t, cols, src, dict(bad.counts), meta)

    def _time(self, sow: np.ndarray, tm: TimeMapper, week: np.ndarray | None = None) -> np.ndarray:
        p: KfGinsParams = self.params
        if p.time == "gps_week_seconds":
            return sow
        wk = week if week is not None else np.full(sow.shape, p.gps_week or 0)
        return tm(ts.week_seconds_to_gpst(wk.astype(np.int64), sow))

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: KfGinsParams = self.params
        src = str(path)
        if path.stat().st_size == 0:
            raise InputError(f"{src}:1: empty file, expected KF-GINS IMU lines of {p.imu_columns} numbers")
        delim = _sniff_delimiter(path)
        names = ["time", "dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z"]
        names += [f"col{i + 1}" for i in range(7, p.imu_columns)]
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tm = self._time_mapper(src)
        tracker = ImuTracker(src, p.check_units, 1.0, "m/s^2", p.gap_factor)
        t_prev: float | None = None
        new_counts = NewCounts(bad)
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
            keep, gyro, acc, dropped = increments_to_rates(sow, d[:, 1:4], d[:, 4:7], t_prev)
            t_prev = float(sow[-1])
            t = self._time(sow[keep], tm)
            lines = blk.lines[keep]
            gaps = tracker.update(t, gyro, acc, lines) if t.size else 0
            counts = new_counts()
            if dropped:
                counts["first_increment_dropped"] = dropped
            if gaps:
                counts["gaps"] = gaps
            yield imu_data(t, gyro, acc, src, counts, {**tm.meta(), **meta, **tracker.meta()})

    def _read(self, path: Path, stream: str) -> StreamData:
        p: KfGinsParams = self.params
        src = str(path)
        if path.stat().st_size == 0:
            raise InputError(f"{src}:1: empty file, expected KF-GINS {stream} lines")
        delim = _sniff_delimiter(path)
        nf = _count_fields(path, delim)
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tm = self._time_mapper(src)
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
            d, lines = concat_blocks(blocks, nf)
            keep = range_mask(d[:, 1], lines, -90, 90, "lat_deg", bad)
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
            return self._data("gps", t, cols, src, bad, tm)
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
            iter_numeric_csv(path, 11, delimiter=delim, names=names, time_col=1, bad=bad, source=src)
        )
        d, _ = concat_blocks(blocks, 11)
        week = d[:, 0] if np.all(d[:, 0] > 0) else None
        t = self._time(d[:, 1], tm, week)
        return self._data("reference", t, reference_columns(d[:, 2:11]), src, bad, tm)
