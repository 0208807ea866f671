"""A constant-height pseudo-measurement for land vehicles on flat ground.

The free-inertial vertical channel of a strapdown INS is unstable (``dh`` grows
like ``exp(t sqrt(2 g / R))`` and, worse, with every accelerometer bias); GPS
bounds it while it is present. A vehicle that stays on flat ground (an airfield,
a test track, a flat city) knows its height anyway: this source turns that into
a measurement of the error state at every filter epoch,

    z = h_INS - h_ref,    H = e_dh,    R = height_std_m**2,

with ``delta = computed - true``: the true height is ``h_ref + v``, ``v ~ N(0, R)``
(the road's departure from flat), so ``z = dh + v``.

``h_ref`` is ``height_m`` when given, else the INS height at the end of
alignment (captured at the first NAV or PRED epoch, after FINE alignment has
fixed the height from GPS).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from fusionkit.plugin import (
    AidingSource,
    BuildContext,
    EpochContext,
    ErrorModel,
    Measurement,
    Params,
    StreamData,
)
from pydantic import Field

__all__ = ["ConstantHeight", "ConstantHeightParams"]


class ConstantHeightParams(Params):
    """Params of ``aiding/constant_height`` (units in the names)."""

    height_m: float | None = Field(
        None,
        allow_inf_nan=False,
        description="reference ellipsoidal height [m]; None = the INS height at the end of alignment",
    )
    height_std_m: float = Field(
        1.0, gt=0, allow_inf_nan=False, description="1-sigma of the ground's height about the reference [m]"
    )
    max_speed_mps: float = Field(
        40.0,
        gt=0,
        allow_inf_nan=False,
        description="silent while the INS horizontal speed is above this [m/s] (a diverged INS, a motorway)",
    )
    modes: tuple[Literal["NAV", "PRED"], ...] = Field(
        ("NAV", "PRED"), min_length=1, description="regimes it applies in; [PRED] = only while GPS is absent"
    )


class ConstantHeight(AidingSource):
    """``z = h_INS - h_ref`` at every filter epoch in NAV/PRED (a pseudo-measurement: no stream)."""

    stream: ClassVar[str] = ""
    #: capturing the reference height is normal work, not a handled problem (no warning)
    tallies: ClassVar[frozenset[str]] = AidingSource.tallies | {"captured"}
    role = "update"

    def __init__(self, params: ConstantHeightParams, ctx: BuildContext):
        self.p = params
        self.var_m2 = params.height_std_m**2
        self.h_ref: float | None = params.height_m
        self.counts: dict[str, int] = {}
        self._dh_index: tuple[int, int] | None = None  # (id(model), index)

    def bind(self, data: StreamData | None) -> None:
        """A new run: forget a captured reference height."""
        self.h_ref = self.p.height_m
        self.counts = {}

    def _index(self, model: ErrorModel) -> int:
        cached = self._dh_index
        if cached is None or cached[0] != id(model):
            cached = self._dh_index = (id(model), model.index("dh"))
        return cached[1]

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        """The height measurement at this filter epoch, or None outside ``modes`` or above ``max_speed_mps``.

        Parameters
        ----------
        k : int                ignored (a pseudo-measurement is asked at every filter epoch)
        nav : ndarray (10,)    INS state; ``nav[2]`` is its ellipsoidal height [m]
        model : ErrorModel     must have a state named ``dh`` [m]
        ctx : EpochContext     ``mode`` (``FINE``/``NAV``/``PRED``) and ``t`` [s] are used
        """
        if ctx.mode not in self.p.modes:
            return None
        h_ins = float(nav[2])
        if self.h_ref is None:
            self.h_ref = h_ins  # first NAV/PRED epoch: the end of alignment
            self.counts["captured"] = 1
        if math.hypot(float(nav[3]), float(nav[4])) > self.p.max_speed_mps:
            self.counts["too_fast"] = self.counts.get("too_fast", 0) + 1
            return None
        H = np.zeros((1, model.n_states))
        H[0, self._index(model)] = 1.0
        self.counts["applied"] = self.counts.get("applied", 0) + 1
        return Measurement(
            np.array([h_ins - self.h_ref]), H, np.array([[self.var_m2]]), "constant_height", float(ctx.t)
        )
