"""``fusionkit_csv``: fusionkit's native CSV files (all five streams)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import Field

from fusionkit.errors import InputError
from fusionkit.io.csvio import (
    NATIVE_COLUMNS,
    BadLines,
    CsvBlock,
    header_columns,
    iter_numeric_csv,
    read_header,
)
from fusionkit.plugin import STREAMS, Params, StreamData
from fusionkit_builtins.readers.common import (
    BadLineOptions,
    BaseReader,
    ImuOptions,
    ImuTracker,
    NewCounts,
    imu_data,
    interval_averages,
    range_mask,
    reference_columns,
)

# the native headers live in the core (fusionkit.io.csvio.NATIVE_COLUMNS): one definition for
# the simulator that writes them, this reader and the pipeline


class CsvParams(BadLineOptions, ImuOptions):
    """Options of the native reader (``format: fusionkit_csv``)."""

    instantaneous: bool = Field(
        False,
        description="imu: samples are instantaneous rates, not averages over the interval ending "
        "at t; they are converted to interval averages (trapezoid of consecutive samples)",
    )


class FusionkitCsvReader(BaseReader):
    """Native CSV files (docs/readers.md): a header line naming the columns, then numbers.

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

    def _header(self, path: Path, expect: str) -> list[str]:
        """The file's column names (the columnar reader reads them from its schema)."""
        return read_header(path, expected=expect)

    def _blocks(
        self,
        path: Path,
        header: list[str],
        usecols: list[int],
        finite: list[int] | bool,
        bad: BadLines,
        block_rows: int,
        src: str,
    ) -> Iterator[CsvBlock]:
        """The good rows, the ``usecols`` columns, in blocks (finite, strictly increasing t)."""
        return iter_numeric_csv(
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
        )

    def _iter(self, path: Path, stream: str, block_rows: int) -> Iterator[StreamData]:
        p: CsvParams = self.params
        src = str(path)
        if p.instantaneous and stream != "imu":
            raise InputError(f"{src}: inputs.{stream}.instantaneous: applies to the imu stream only")
        required, optional = NATIVE_COLUMNS[stream]
        expect = "a header line " + ",".join(required)
        header = self._header(path, expect)
        index = header_columns(header, required, optional, source=src)
        present_opt = [c for c in optional if c in index]
        order = list(required) + present_opt
        usecols = [index[c] for c in order]
        pos = {c: i for i, c in enumerate(order)}
        finite: list[int] | bool = [0] if stream == "gps" else True
        bad = BadLines(src, p.on_bad_line, p.max_bad_lines)
        tracker = ImuTracker(src, p.check_units, 1.0, "m/s^2", p.gap_factor)
        last: tuple[np.ndarray, np.ndarray] | None = None
        new_counts = NewCounts(bad)
        meta = {"format": "fusionkit_csv", "header": header}
        if stream == "imu":
            meta["imu_samples"] = (
                "instantaneous -> interval averages (trapezoid)" if p.instantaneous else "interval averages"
            )
        for blk in self._blocks(path, header, usecols, finite, bad, block_rows, src):
            d, lines = blk.data, blk.lines
            t = d[:, 0].copy()
            keep = np.ones(t.shape[0], dtype=bool)
            if stream == "imu":
                gyro, acc = d[:, 1:4].copy(), d[:, 4:7].copy()
                if p.instantaneous:
                    gyro, acc, last = interval_averages(gyro, acc, last)
                gaps = tracker.update(t, gyro, acc, lines)
                counts = new_counts()
                if gaps:
                    counts["gaps"] = gaps
                yield imu_data(t, gyro, acc, src, counts, {**meta, **tracker.meta()})
                continue
            if stream in ("gps", "reference"):
                keep &= range_mask(d[:, pos["lat_deg"]], lines, -90, 90, "lat_deg", bad, keep)
                keep &= range_mask(d[:, pos["lon_deg"]], lines, -180, 360, "lon_deg", bad, keep)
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
                        keep &= range_mask(pos_std[:, j], lines, 0, np.inf, c, bad, keep)
                if "vel_std_mps" in pos:
                    keep &= range_mask(vel_std[:, 0], lines, 0, np.inf, "vel_std_mps", bad, keep)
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
                cols = reference_columns(d[:, 1:10])
            if not keep.all():
                t = t[keep]
                cols = {k: v[keep] for k, v in cols.items()}
            counts = new_counts()
            yield StreamData(stream, t, cols, src, counts, dict(meta))
