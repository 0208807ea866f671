"""The hook implementations fusionkit loads (entry point ``baro = "fusionkit_baro.plugin"``).

Keep this module light: it is imported for every ``fusionkit`` command, so the
component modules are imported inside the hook body.
"""

from __future__ import annotations

from fusionkit.plugin import ComponentSpec, hookimpl


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    """The components of this package: ``aiding/constant_height``, ``damping/constant_gain``, and a
    barometer (a new input stream): ``reader/baro_csv`` and ``aiding/barometer``."""
    from fusionkit_baro.barometer import BaroCsv, BaroCsvParams, Barometer, BarometerParams
    from fusionkit_baro.damping import ConstantGain, ConstantGainParams
    from fusionkit_baro.height import ConstantHeight, ConstantHeightParams

    return [
        ComponentSpec(
            "aiding",
            "constant_height",
            ConstantHeightParams,
            ConstantHeight,
            "flat ground: height pseudo-measurement z = h_INS - h_ref at every NAV/PRED epoch",
        ),
        ComponentSpec(
            "damping",
            "constant_gain",
            ConstantGainParams,
            ConstantGain,
            "constant k1/k2 control-signal gains in every regime (eq. 10)",
        ),
        ComponentSpec("reader", "baro_csv", BaroCsvParams, BaroCsv, "barometer CSV (t,alt_m): the baro stream"),
        ComponentSpec(
            "aiding",
            "barometer",
            BarometerParams,
            Barometer,
            "barometric altitude of the baro stream as a height measurement (datum learnt in NAV)",
        ),
    ]
