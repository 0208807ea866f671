"""The builtin ``zupt`` aiding source: zero-velocity update at standstill.

In FINE alignment, and while navigating whenever the navigator's standstill detector
(whose thresholds this source sets: :meth:`Zupt.standstill_thresholds`) sees the vehicle
stopped and the INS speed is low.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from fusionkit.plugin import AidingSource, BuildContext, EpochContext, ErrorModel, Measurement, Params
from fusionkit_builtins.aiding.common import NavIndex, count

__all__ = ["ZuptParams", "Zupt"]


class ZuptParams(Params):
    vel_std_mps: float = Field(0.02, gt=0, description="1-sigma of the zero-velocity pseudo-measurement")
    in_navigation: bool = Field(True, description="also apply when a standstill is detected while navigating")
    gyro_threshold_radps: float = Field(
        0.01, gt=0, description="standstill: largest |gyro| (any axis, raw) over the epoch below this"
    )
    acc_threshold_mps2: float = Field(0.05, gt=0, description="standstill: |acc| std below this")
    max_speed_mps: float = Field(0.3, gt=0, description="standstill needs INS speed below this")


class Zupt(AidingSource):
    """Zero-velocity update at standstill (fine alignment, stops in traffic)."""

    stream: ClassVar[str] = ""

    def __init__(self, params: ZuptParams, ctx: BuildContext):
        self.p = params
        self.counts: dict[str, int] = {}
        self._nav_index = NavIndex()

    def standstill_thresholds(self) -> tuple[float, float] | None:
        return float(self.p.gyro_threshold_radps), float(self.p.acc_threshold_mps2)

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        if ctx.mode != "FINE":
            if not self.p.in_navigation or not ctx.stationary:
                return None
            if math.hypot(nav[3], nav[4]) > self.p.max_speed_mps:
                return None
        iv = self._nav_index(model)
        H = np.zeros((3, model.n_states))
        H[0, iv[0]] = H[1, iv[1]] = H[2, iv[2]] = 1.0
        count(self.counts, "applied")
        return Measurement(nav[3:6].copy(), H, np.eye(3) * self.p.vel_std_mps**2, "zupt", float(ctx.t))
