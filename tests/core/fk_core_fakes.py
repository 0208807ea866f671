"""Small fake plugins covering every slot, for the config and CLI tests (registered through the
``plugins=`` seam, so the tests do not depend on which builtins exist yet).

Component names follow :data:`fusionkit.config.loader.SLOT_DEFAULTS`, so a config may leave those slots out.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from fusionkit.plugin import (
    AidingSource,
    Alignment,
    AlignmentResult,
    ComponentSpec,
    DampingPolicy,
    ErrorModel,
    ImuModel,
    ImuNoise,
    Measurement,
    Mechanization,
    Params,
    Reader,
    Smoother,
    StreamData,
    hookimpl,
)


class CsvParams(Params):
    delimiter: str = Field(",", description="column separator")
    instantaneous: bool = False


class CsvReader(Reader):
    def __init__(self, params: CsvParams, ctx: Any):
        self.p = params

    def read(self, path: Any, stream: str) -> StreamData:
        raise NotImplementedError


class SpecParams(Params):
    scale: float = 1.0


class SpecImu(ImuModel):
    def __init__(self, params: Any, ctx: Any):
        pass

    def noise(self) -> ImuNoise:
        z = np.zeros(3)
        return ImuNoise(z, z, z, z, z, z, z, z)


class MechParams(Params):
    coning: bool = True


class Mech(Mechanization):
    def __init__(self, params: Any, ctx: Any):
        pass

    def propagate(self, nav, dt, dtheta_b, dvel_b, out=None):  # type: ignore[no-untyped-def]
        return nav


class ErrParams(Params):
    frame: Literal["body", "ned"] = "body"


class Err(ErrorModel):
    n_states = 1
    state_names = ("dh",)

    def __init__(self, params: Any, ctx: Any):
        pass

    def system(self, nav, f_n, noise, dt):  # type: ignore[no-untyped-def]
        return np.eye(1), np.zeros((1, 1))

    def control_matrix(self, nav):  # type: ignore[no-untyped-def]
        return np.zeros((1, 4))

    def control_gain(self, k1_per_s, k2_per_m):  # type: ignore[no-untyped-def]
        return np.zeros((4, 1))

    def initial_covariance(self, noise, pos_std_m, vel_std_mps, att_std_rad, nav):  # type: ignore[no-untyped-def]
        return np.eye(1)

    def correct(self, nav, x):  # type: ignore[no-untyped-def]
        return nav.copy()

    def sensor_errors(self, nav, x):  # type: ignore[no-untyped-def]
        return np.zeros(3), np.zeros(3)

    def reset_sensor_states(self, x, P):  # type: ignore[no-untyped-def]
        return x, P


class AdaptiveParams(Params):
    k1_per_s: float = Field(0.0205, ge=0, description="velocity gain [1/s]")
    k2_per_m: float = Field(12.35e-6, ge=0, description="tilt gain [1/m]")
    f_high_mps2: float = Field(0.5, gt=0)


class FixedParams(Params):
    k1_per_s: float = Field(0.01, ge=0)


class Damp(DampingPolicy):
    def __init__(self, params: Any, ctx: Any):
        self.p = params

    def gains(self, info: Any) -> tuple[float, float]:
        return float(self.p.k1_per_s), 0.0


class TwoStageParams(Params):
    coarse_s: float = Field(60.0, gt=0)
    fine_s: float = Field(120.0, ge=0)


class TwoStage(Alignment):
    def __init__(self, params: Any, ctx: Any):
        pass

    def plan(self, imu_head: StreamData) -> tuple[float, float]:
        return 60.0, 180.0

    def coarse(self, imu, gps, mag, declination_rad):  # type: ignore[no-untyped-def]
        z = np.zeros(3)
        return AlignmentResult(np.zeros(10), 0.0, z, z, z)


class GpsParams(Params):
    pos_std_m: float | None = Field(None, gt=0)
    use_velocity: bool = True


class OdoParams(Params):
    role: Literal["damping", "update"] = "damping"
    speed_std_mps: float = Field(0.05, gt=0)


class Src(AidingSource):
    def __init__(self, params: Any, ctx: Any):
        pass

    def measure(self, k: int, nav: Any, model: Any, ctx: Any) -> Measurement | None:
        return None


class SmootherParams(Params):
    keep_store: bool = False


class Smooth(Smoother):
    def __init__(self, params: Any, ctx: Any):
        self.p = params

    def smooth(self, history: Any) -> Any:
        return iter(())


class CorePlugin:
    """Every slot's default component."""

    @hookimpl
    def fusionkit_register_components(self) -> list[ComponentSpec]:
        return [
            ComponentSpec("reader", "fusionkit_csv", CsvParams, CsvReader, "native CSV"),
            ComponentSpec("imu_model", "spec", SpecParams, SpecImu, "datasheet IMU"),
            ComponentSpec("mechanization", "stancic_dual_rate", MechParams, Mech, "dual-rate strapdown"),
            ComponentSpec("error_model", "stancic15", ErrParams, Err, "15-state model"),
            ComponentSpec("damping", "maneuver_adaptive", AdaptiveParams, Damp, "adaptive damping"),
            ComponentSpec("alignment", "two_stage", TwoStageParams, TwoStage, "coarse then fine"),
            ComponentSpec("aiding", "gps", GpsParams, Src, "GPS fix"),
            ComponentSpec("aiding", "odometer", OdoParams, Src, "odometer speed"),
            ComponentSpec("smoother", "rts", SmootherParams, Smooth, "RTS smoother"),
        ]


class ExtraPlugin:
    """A second provider: one more damping law."""

    @hookimpl
    def fusionkit_register_components(self) -> list[ComponentSpec]:
        return [ComponentSpec("damping", "fixed", FixedParams, Damp, "fixed gains")]


#: ``plugins=`` argument: (plugin name, object) pairs.
PLUGINS = [("core_fake", CorePlugin()), ("extra_fake", ExtraPlugin())]
