"""Builtin mechanization: the paper's dual-rate strapdown INS (eqs. 1-6).

A thin wrapper of :func:`fusionkit.nav.strapdown.propagate` for the ``mechanization``
slot: it keeps the multi-sample history (coning/sculling increments and the
slow-rate Earth terms) between the navigator's block calls, so that a drive
propagated block by block is identical to one call over the whole drive.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from fusionkit import kernels
from fusionkit.nav import strapdown
from fusionkit.plugin import BuildContext, ComponentSpec, Mechanization, Params, hookimpl


class StancicParams(Params):
    """Params of ``stancic_dual_rate``."""

    coning_order: Literal[1, 2, 4] = Field(
        4, description="angular increments in the coning/sculling correction (eq. 3; paper: 4)"
    )
    low_rate_ratio: int = Field(
        4,
        ge=1,
        description="IMU samples per slow update of Earth/transport rate, Coriolis, gravity (eq 6)",
    )
    hold_height: bool = Field(
        False, description="keep height and vertical velocity fixed (no vertical channel)"
    )


class StancicDualRate(Mechanization):
    """Dual-rate quaternion strapdown mechanization of Stancic and Graovac, section III.

    Parameters
    ----------
    params : StancicParams
    ctx : BuildContext
        Unused.
    """

    def __init__(self, params: StancicParams, ctx: BuildContext | None = None) -> None:
        self.params = params
        self.cfg = strapdown.StrapdownConfig(
            coning_order=int(params.coning_order),
            low_rate_ratio=int(params.low_rate_ratio),
            hold_height=bool(params.hold_height),
        )
        self._carry: np.ndarray | None = None
        self._order = int(self.cfg.coning_order)
        self._ratio = int(self.cfg.low_rate_ratio)
        self._hold = bool(self.cfg.hold_height)

    def propagate(
        self,
        nav: np.ndarray,
        dt: np.ndarray,
        dtheta_b: np.ndarray,
        dvel_b: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Propagate over one block; see :func:`fusionkit.nav.strapdown.propagate` (shapes, units).

        The first call after construction or :meth:`reset` starts without coning
        history; later calls continue the previous block seamlessly.
        """
        if (
            out is not None
            and self._carry is not None
            and _fast_ok(nav, dt, dtheta_b, dvel_b, out)
        ):
            # the navigator's hot path: arrays already float64 and C-contiguous, so call the
            # compiled kernel without the checks of strapdown.propagate (same arithmetic)
            nav_end = np.empty(10)
            status = kernels.propagate_kernel(
                nav, dt, dtheta_b, dvel_b, out, True, self._carry, self._order, self._ratio,
                self._hold, nav_end,
            )
            if status == 0 and dt.shape[0]:
                return nav_end
        nav_end, self._carry = strapdown.propagate(
            nav, dt, dtheta_b, dvel_b, out, self._carry, self.cfg
        )
        return nav_end

    def reset(self) -> None:
        """Drop the sample history (after a data gap or a restart)."""
        self._carry = None


def _fast_ok(nav: Any, dt: Any, dtheta: Any, dvel: Any, out: Any) -> bool:
    """All five are C-contiguous float64 arrays (what the navigator passes): the kernel may be
    called directly. Written out, not as a loop: this runs once per filter epoch."""
    f8 = _F8
    return (
        type(nav) is np.ndarray and nav.dtype == f8 and nav.flags.c_contiguous
        and type(dt) is np.ndarray and dt.dtype == f8 and dt.flags.c_contiguous
        and type(dtheta) is np.ndarray and dtheta.dtype == f8 and dtheta.flags.c_contiguous
        and type(dvel) is np.ndarray and dvel.dtype == f8 and dvel.flags.c_contiguous
        and type(out) is np.ndarray and out.dtype == f8 and out.flags.c_contiguous
    )  # fmt: skip


_F8 = np.dtype(np.float64)


def make_stancic(params: StancicParams, ctx: BuildContext) -> StancicDualRate:
    """Factory for the registry: ``factory(params, ctx) -> StancicDualRate``."""
    return StancicDualRate(params, ctx)


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "mechanization",
            "stancic_dual_rate",
            StancicParams,
            make_stancic,
            "paper's dual-rate quaternion strapdown INS (eqs. 1-6), 1/2/4-sample coning/sculling",
        )
    ]
