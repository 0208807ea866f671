"""A barometer: a new input stream (``baro``) with its own reader, and the source that uses it.

This is how a plugin adds a sensor fusionkit does not know:

- the reader ``baro_csv`` declares ``streams = ("baro",)``, so a config may name
  ``inputs.baro: {path: baro.csv, format: baro_csv}`` (the only reader of the stream is its
  default format);
- the aiding source ``barometer`` declares ``stream = "baro"``, so the navigator binds that
  stream to it and asks it at each of its epochs.

File: a header line, then ``t,alt_m`` (barometric altitude [m], any datum). The source
learns the offset between that datum and the INS's ellipsoidal height over its first
``calibration_epochs`` NAV epochs (GNSS present, so the INS height is good), then measures

    z = h_INS - (alt + offset),    H = e_dh,    R = alt_std_m**2.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import ClassVar

import numpy as np
from fusionkit.errors import InputError
from fusionkit.io.csvio import header_columns, read_header, read_numeric_csv
from fusionkit.plugin import (
    AidingSource,
    BuildContext,
    EpochContext,
    ErrorModel,
    Measurement,
    Params,
    Reader,
    StreamData,
)
from pydantic import Field

__all__ = ["BaroCsv", "BaroCsvParams", "Barometer", "BarometerParams"]


class BaroCsvParams(Params):
    """Options of ``format: baro_csv`` (none beyond the ones every stream has)."""


class BaroCsv(Reader):
    """``t,alt_m`` CSV -> the ``baro`` stream with column ``alt_m`` (N,)."""

    streams: ClassVar[tuple[str, ...]] = ("baro",)

    def __init__(self, params: BaroCsvParams, ctx: BuildContext):
        self.p = params

    def read(self, path: Path, stream: str) -> StreamData:
        if stream != "baro":
            raise InputError(f"{path}: baro_csv carries the baro stream, not {stream}")
        cols = header_columns(read_header(path, expected="t,alt_m"), ["t", "alt_m"], source=str(path))
        data, counts = read_numeric_csv(path, len(cols), skip_header=1, source=str(path))
        t = np.ascontiguousarray(data[:, cols["t"]])
        alt = np.ascontiguousarray(data[:, cols["alt_m"]])
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            i = int(np.nonzero(np.diff(t) <= 0)[0][0])
            raise InputError(f"{path}:{i + 3}: time not increasing (t = {t[i + 1]} after {t[i]})")
        return StreamData("baro", t, {"alt_m": alt}, str(path), counts)


class BarometerParams(Params):
    """Params of ``aiding/barometer``."""

    alt_std_m: float = Field(0.5, gt=0, allow_inf_nan=False, description="1-sigma of the altitude [m]")
    calibration_epochs: int = Field(
        20, ge=1, description="NAV epochs over which the datum offset to the INS height is averaged"
    )


class Barometer(AidingSource):
    """Barometric altitude of the ``baro`` stream as a height measurement (after a datum calibration)."""

    stream: ClassVar[str] = "baro"

    def __init__(self, params: BarometerParams, ctx: BuildContext):
        self.p = params
        self.counts: dict[str, int] = {}
        self.t = np.zeros(0)
        self.alt = np.zeros(0)
        self._offsets: list[float] = []
        self.offset: float | None = None

    def bind(self, data: StreamData | None) -> None:
        if data is not None:
            self.t, self.alt = data.t, data.columns["alt_m"]
        self._offsets, self.offset, self.counts = [], None, {}

    def epochs(self) -> np.ndarray | None:
        return self.t

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        alt = float(self.alt[k])
        if not math.isfinite(alt):
            self.counts["missing"] = self.counts.get("missing", 0) + 1
            return None
        h_ins = float(nav[2]) - float(nav[5]) * ctx.dt_extrap  # the INS height at the sample's time
        if self.offset is None:
            if ctx.mode == "NAV":
                self._offsets.append(h_ins - alt)
                if len(self._offsets) >= self.p.calibration_epochs:
                    self.offset = float(np.mean(self._offsets))
                    self.counts["calibrated"] = 1
            return None
        H = np.zeros((1, model.n_states))
        H[0, model.index("dh")] = 1.0
        self.counts["applied"] = self.counts.get("applied", 0) + 1
        z = np.array([h_ins - (alt + self.offset)])
        return Measurement(z, H, np.array([[self.p.alt_std_m**2]]), "barometer", float(self.t[k]))
