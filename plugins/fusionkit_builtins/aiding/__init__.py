"""Builtin aiding sources, one module each: GPS, odometer, ZUPT, non-holonomic constraint, magnetometer.

Each turns a measurement and the INS state into ``(z, H, R)`` with
``z = INS-predicted - measured`` (delta = computed - true). Error-state indices are
looked up by name in the error model (:data:`fusionkit.plugin.NAV_STATE_NAMES`), so any
error model that uses these names works. The sources use only :mod:`fusionkit.plugin`
and the public numeric API, like a third party's.
"""

from __future__ import annotations

from fusionkit.plugin import ComponentSpec, hookimpl
from fusionkit_builtins.aiding.gps import Gps, GpsParams
from fusionkit_builtins.aiding.magnetometer import Magnetometer, MagParams, mag_heading
from fusionkit_builtins.aiding.nhc import Nhc, NhcParams
from fusionkit_builtins.aiding.odometer import Odometer, OdometerParams
from fusionkit_builtins.aiding.zupt import Zupt, ZuptParams

__all__ = [
    "Gps",
    "GpsParams",
    "Odometer",
    "OdometerParams",
    "Zupt",
    "ZuptParams",
    "Nhc",
    "NhcParams",
    "Magnetometer",
    "MagParams",
    "mag_heading",
    "fusionkit_register_components",
]


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "aiding", "gps", GpsParams, Gps, "GPS position and velocity fix, lever arm, sats/PDOP/Q gating"
        ),
        ComponentSpec(
            "aiding",
            "odometer",
            OdometerParams,
            Odometer,
            "odometer speed: PREDICTION damping signal (paper) or body-velocity update",
        ),
        ComponentSpec("aiding", "zupt", ZuptParams, Zupt, "zero-velocity update at standstill"),
        ComponentSpec("aiding", "nhc", NhcParams, Nhc, "non-holonomic constraint of a car (v_y = v_z = 0)"),
        ComponentSpec("aiding", "magnetometer", MagParams, Magnetometer, "tilt-compensated magnetic heading"),
    ]
