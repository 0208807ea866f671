"""Builtin error models (the ``error_model`` slot): ``stancic15`` and ``conventional15``.

Thin wrappers of :mod:`fusionkit.nav.errormodel` (state order, conventions and the
derivation are documented there and in ``docs/error-model.md``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from fusionkit.nav.errormodel import Conventional15, Stancic15
from fusionkit.plugin import BuildContext, ComponentSpec, Params, hookimpl


class Stancic15Params(Params):
    """Params of ``stancic15``: eq. 9 (corrected) with the eq. 10 control input."""

    frame: Literal["body", "ned"] = Field(
        "body",
        description="sensor-error states fixed in the body frame (default) or in NED "
        "(paper-faithful eq. 9; wrong once the vehicle turns)",
    )
    vertical_gain: float = Field(
        0.0,
        ge=0.0,
        description="k of eq. 9's (k - 2) g / R height term; 0 = free-inertial vertical channel. "
        "Non-zero only if the mechanization applies the matching vertical control.",
    )
    discretization: Literal["taylor", "van_loan"] = Field(
        "taylor", description="Phi, Qd by compiled Taylor series (fast) or scipy expm (reference)"
    )
    taylor_order: int = Field(
        5,
        ge=2,
        le=10,
        description="powers of dt kept in the Taylor series (5: Qd within 1e-4 at 1 s)",
    )


class Conventional15Params(Params):
    """Params of ``conventional15``: the undamped full-linearisation phi-angle model."""

    discretization: Literal["taylor", "van_loan"] = Field(
        "taylor", description="Phi, Qd by compiled Taylor series (fast) or scipy expm (reference)"
    )
    taylor_order: int = Field(5, ge=2, le=10, description="powers of dt kept in the Taylor series")


def make_stancic15(params: Stancic15Params, ctx: BuildContext) -> Stancic15:
    """Factory: ``factory(params, ctx) -> Stancic15`` (ctx unused)."""
    return Stancic15(params.frame, params.vertical_gain, params.discretization, params.taylor_order)


def make_conventional15(params: Conventional15Params, ctx: BuildContext) -> Conventional15:
    """Factory: ``factory(params, ctx) -> Conventional15`` (ctx unused)."""
    return Conventional15(params.discretization, params.taylor_order)


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "error_model",
            "stancic15",
            Stancic15Params,
            make_stancic15,
            "15-state damped INS error model of eq. 9 (corrected), control input of eq. 10",
        ),
        ComponentSpec(
            "error_model",
            "conventional15",
            Conventional15Params,
            make_conventional15,
            "conventional undamped 15-state phi-angle INS error model (no control input)",
        ),
    ]
