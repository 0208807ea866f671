"""The builtin ``magnetometer`` aiding source: tilt-compensated magnetic heading.

Used in FINE alignment (and optionally while navigating). ``d yaw = (C20 C00 phiN + C20 C10 phiE)
/ (C00^2 + C10^2) - phiD`` (docs/aiding.md). :func:`mag_heading` is also the COARSE azimuth
of the ``two_stage`` alignment.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from fusionkit.plugin import (
    AidingSource,
    BuildContext,
    EpochContext,
    ErrorModel,
    Measurement,
    Params,
    StreamData,
)
from fusionkit_builtins.aiding.common import NavIndex, bin_mean, bins, count

__all__ = ["MagParams", "Magnetometer", "mag_heading"]


def mag_heading(mag_b: np.ndarray, roll: float, pitch: float, declination_rad: float) -> float:
    """Tilt-compensated magnetic heading + declination = true yaw [rad].

    ``m_level = R_y(pitch) R_x(roll) m_b``; ``yaw = atan2(-m_level_y, m_level_x) + D``.
    """
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    mx, my, mz = mag_b
    xh = cp * mx + sp * sr * my + sp * cr * mz
    yh = cr * my - sr * mz
    yaw = math.atan2(-yh, xh) + declination_rad
    return (yaw + math.pi) % (2 * math.pi) - math.pi


class MagParams(Params):
    heading_std_deg: float = Field(3.0, gt=0, description="1-sigma of the magnetic heading")
    in_navigation: bool = Field(False, description="also aid while navigating (disturbed near cars, steel)")
    rate_hz: float = Field(1.0, gt=0)


class Magnetometer(AidingSource):
    """Heading from the tilt-compensated magnetometer (coarse alignment; optional aiding)."""

    stream: ClassVar[str] = "magnetometer"

    def __init__(self, params: MagParams, ctx: BuildContext):
        self.p = params
        self.decl = math.radians(float(ctx.declination_deg))
        self.active_modes = None if params.in_navigation else frozenset({"FINE"})
        self.counts: dict[str, int] = {}
        self.t = np.zeros(0)
        self._nav_index = NavIndex()

    def bind(self, data: StreamData | None) -> None:
        if data is None:
            return
        t, m = data.t, data.columns["mag_uT"]
        if len(t) > 1:
            k, n, _ = bins(t, self.p.rate_hz)
            if k > 1:
                t = t[k - 1 : n : k]
                m = bin_mean(m, k, n)
        self.t, self.mag = t, m

    def epochs(self) -> np.ndarray | None:
        return self.t

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        if ctx.mode != "FINE" and not self.p.in_navigation:
            return None
        if not np.isfinite(self.mag[k]).all():
            return None
        c = ctx.dcm_nb
        roll = math.atan2(c[2, 1], c[2, 2])
        pitch = -math.asin(max(-1.0, min(1.0, c[2, 0])))
        yaw_ins = math.atan2(c[1, 0], c[0, 0])
        yaw_mag = mag_heading(self.mag[k], roll, pitch, self.decl)
        dz = (yaw_ins - yaw_mag + math.pi) % (2 * math.pi) - math.pi
        iv = self._nav_index(model)
        d = c[0, 0] ** 2 + c[1, 0] ** 2
        H = np.zeros((1, model.n_states))
        H[0, iv[3]] = c[2, 0] * c[0, 0] / d
        H[0, iv[4]] = c[2, 0] * c[1, 0] / d
        H[0, iv[5]] = -1.0
        count(self.counts, "applied")
        return Measurement(
            np.array([dz]),
            H,
            np.array([[math.radians(self.p.heading_std_deg) ** 2]]),
            "magnetometer",
            float(self.t[k]),
        )
