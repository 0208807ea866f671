"""The builtin ``nhc`` aiding source: the non-holonomic constraint of a car.

The body-frame lateral and vertical velocity are zero while driving:
``z = (C_bn v_n)[1:]``, ``delta v_b = C_bn dV - C_bn [v_n x] phi`` (docs/aiding.md).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from fusionkit.plugin import AidingSource, BuildContext, EpochContext, ErrorModel, Measurement, Params
from fusionkit_builtins.aiding.common import NavIndex, count, skew

__all__ = ["NhcParams", "Nhc"]


class NhcParams(Params):
    std_mps: float = Field(0.1, gt=0, description="1-sigma of the lateral and vertical body velocity")
    min_speed_mps: float = Field(1.0, ge=0, description="apply only above this speed")


class Nhc(AidingSource):
    """Non-holonomic constraint of a car: body-frame lateral and vertical velocity are zero."""

    stream: ClassVar[str] = ""

    def __init__(self, params: NhcParams, ctx: BuildContext):
        self.p = params
        self.counts: dict[str, int] = {}
        self._nav_index = NavIndex()

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        if ctx.mode not in ("NAV", "PRED"):
            return None
        vel_n = nav[3:6]
        if math.hypot(vel_n[0], vel_n[1]) < self.p.min_speed_mps:
            return None
        iv = self._nav_index(model)
        dcm_bn = ctx.dcm_nb.T
        H = np.zeros((2, model.n_states))
        H[:, iv[0] : iv[0] + 3] = dcm_bn[1:]
        H[:, iv[3] : iv[3] + 3] = -(dcm_bn @ skew(vel_n))[1:]
        z = (dcm_bn @ vel_n)[1:]
        count(self.counts, "applied")
        return Measurement(z, H, np.eye(2) * self.p.std_mps**2, "nhc", float(ctx.t))
