"""A constant-gain damping law: the control-signal gains of eq. 10, the same in every regime.

The paper schedules ``(k1, k2)`` by regime and manoeuvre (Table III); this law
keeps one pair throughout, the baseline any adaptive law must beat. With the
stable sign choice each horizontal channel of the damped error model is
``s^2 + k1 s + g (1/R + k2)`` (``fusionkit.nav.errormodel``).

The navigator applies the control once per filter epoch (at most 1 s apart at
the GPS rate), a forward-Euler step of ``dV' = -k1 dV``: the factor per step is
``1 - k1 dt``, so gains with ``k1 dt >= 0.5`` at ``dt = 1 s`` are rejected
(within a factor 4 of the step's stability limit, and far beyond any sensible
damping). Likewise the damped natural frequency ``sqrt(g k2)`` must stay below
``0.5 / dt``. Table III, read in consistent units, gives k1 = 0.0205 1/s and
k2 = 12.35e-6 1/m (a period of ~571 s, damping ratio ~0.93): the defaults.
"""

from __future__ import annotations

import math

from fusionkit.constants import G0
from fusionkit.plugin import BuildContext, DampingPolicy, EpochInfo, Params
from pydantic import Field, field_validator

__all__ = ["GRAVITY_MPS2", "UPDATE_DT_S", "ConstantGain", "ConstantGainParams"]

#: The update interval the gains are validated for [s] (1 Hz GPS).
UPDATE_DT_S = 1.0
#: Gravity used for the natural-frequency bound [m/s^2].
GRAVITY_MPS2 = G0


class ConstantGainParams(Params):
    """Params of ``damping/constant_gain``."""

    k1_per_s: float = Field(0.0205, ge=0, allow_inf_nan=False, description="velocity damping gain k1 [1/s]")
    k2_per_m: float = Field(12.35e-6, ge=0, allow_inf_nan=False, description="tilt feedback gain k2 [1/m]")

    @field_validator("k1_per_s")
    @classmethod
    def _k1_stable(cls, v: float) -> float:
        if v * UPDATE_DT_S >= 0.5:
            raise ValueError(
                f"k1_per_s * dt = {v * UPDATE_DT_S:g} at the {1 / UPDATE_DT_S:g} Hz update rate is unstable, "
                "expected k1_per_s < 0.5 (Table III's 20.5 reads 20.5e-3 1/s)"
            )
        return v

    @field_validator("k2_per_m")
    @classmethod
    def _k2_stable(cls, v: float) -> float:
        w0 = math.sqrt(GRAVITY_MPS2 * v)
        if w0 * UPDATE_DT_S >= 0.5:
            limit = (0.5 / UPDATE_DT_S) ** 2 / GRAVITY_MPS2
            raise ValueError(
                f"sqrt(g k2_per_m) * dt = {w0 * UPDATE_DT_S:.3g} at the {1 / UPDATE_DT_S:g} Hz update rate is "
                f"unstable, expected k2_per_m < {limit:.3g} (Table III's 12.35 reads 12.35e-6 1/m)"
            )
        return v


class ConstantGain(DampingPolicy):
    """``(k1, k2)`` from the params, whatever the regime or manoeuvre."""

    def __init__(self, params: ConstantGainParams, ctx: BuildContext | None = None):
        self.k1 = float(params.k1_per_s)
        self.k2 = float(params.k2_per_m)

    def gains(self, info: EpochInfo) -> tuple[float, float]:
        """``(k1 [1/s], k2 [1/m])`` for the coming block: the configured constants."""
        return self.k1, self.k2
