"""The ``spec`` IMU model: the sensor datasheet (``sensors.imu``) as an ``imu_model`` component.

* :meth:`SpecImuModel.noise` -- the filter's stochastic figures, from ``sensors.imu``
  (:meth:`fusionkit.nav.sensors.ImuSpec.noise`), so Q is built from the same numbers the
  simulator corrupts the truth with.
* :meth:`SpecImuModel.compensate` -- removes known deterministic errors (the paper's
  "correction block"): the calibration given in the params, plus, with
  ``calibrate_from_spec: true`` and ``sensors.imu.error_draw: fixed`` (e.g. the
  ``paper_raw`` preset), the spec's own bias and scale-factor values (an ideal lab
  calibration of Table I).
  ``w_c = (I + S)^-1 (w_m - b)``.
* :meth:`SpecImuModel.corrupt` -- simulation: the error model of
  :class:`fusionkit.sim.simulate.ImuCorruptor`, state carried across blocks.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field

from fusionkit.constants import G0
from fusionkit.nav.sensors import ImuSpec, NonNegVec3, Vec3, vec3
from fusionkit.plugin import BuildContext, ComponentSpec, ImuModel, ImuNoise, Params, hookimpl

_DEG = math.pi / 180.0
_MG = G0 * 1e-3


class SpecParams(Params):
    """Known calibration of the IMU (subtracted from the raw rates), datasheet units."""

    gyro_bias_deg_per_h: Vec3 = Field(default=0.0, description="known gyro bias to remove")
    acc_bias_mg: Vec3 = Field(default=0.0, description="known accelerometer bias to remove")
    gyro_scale_ppm: Vec3 = Field(default=0.0, description="known gyro scale-factor error to remove")
    acc_scale_ppm: Vec3 = Field(
        default=0.0, description="known accelerometer scale-factor error to remove"
    )
    calibrate_from_spec: bool = Field(
        default=False,
        description="also remove sensors.imu's bias and scale-factor values when its "
        "error_draw is 'fixed' (they are then known numbers, e.g. Table I in paper_raw)",
    )
    noise_scale: NonNegVec3 = Field(
        default=1.0,
        description="multiply the filter's noise PSDs by this (tuning; 1 = the datasheet)",
    )


class SpecImuModel(ImuModel):
    """IMU error model built from ``sensors.imu`` (see the module docstring)."""

    def __init__(self, params: SpecParams, ctx: BuildContext) -> None:
        self.params = params
        sensors = ctx.sensors
        spec = getattr(sensors, "imu", None)
        self.spec: ImuSpec = spec if isinstance(spec, ImuSpec) else ImuSpec()
        bg = vec3(params.gyro_bias_deg_per_h, _DEG / 3600.0)
        ba = vec3(params.acc_bias_mg, _MG)
        sg = vec3(params.gyro_scale_ppm, 1e-6)
        sa = vec3(params.acc_scale_ppm, 1e-6)
        if params.calibrate_from_spec and self.spec.error_draw == "fixed":
            bg = bg + vec3(self.spec.gyro_bias_deg_per_h, _DEG / 3600.0)
            ba = ba + vec3(self.spec.acc_bias_mg, _MG)
            sg = sg + vec3(self.spec.gyro_scale_ppm, 1e-6)
            sa = sa + vec3(self.spec.acc_scale_ppm, 1e-6)
        self.bias_g, self.bias_a = bg, ba
        self.inv_scale_g = 1.0 / (1.0 + sg)
        self.inv_scale_a = 1.0 / (1.0 + sa)
        self.active = bool(np.any(bg) or np.any(ba) or np.any(sg) or np.any(sa))
        self._corruptor: Any = None
        self._t_prev: float | None = None

    def noise(self) -> ImuNoise:
        n = self.spec.noise()
        k = vec3(self.params.noise_scale)
        if np.all(k == 1.0):
            return n
        return ImuNoise(
            n.gyro_psd * k,
            n.acc_psd * k,
            n.gyro_bias_std,
            n.acc_bias_std,
            n.gyro_gm_beta,
            n.gyro_gm_std,
            n.gyro_rw_psd * k,
            n.acc_rw_psd * k,
        )

    def compensate(
        self, gyro_radps: np.ndarray, acc_mps2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        if not self.active:
            return gyro_radps, acc_mps2
        return (
            (gyro_radps - self.bias_g) * self.inv_scale_g,
            (acc_mps2 - self.bias_a) * self.inv_scale_a,
        )

    def corrupt(
        self, t: np.ndarray, gyro_radps: np.ndarray, acc_mps2: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        from fusionkit.sim.simulate import ImuCorruptor

        t = np.asarray(t, dtype=np.float64)
        if self._corruptor is None:
            children = rng.spawn(len(ImuCorruptor.terms))
            self._corruptor = ImuCorruptor(
                self.spec, dict(zip(ImuCorruptor.terms, children)), 1.0 / self.spec.rate_hz
            )
            self._t_prev = float(t[0] - 1.0 / self.spec.rate_hz) if t.size else None
        if t.size == 0:
            return gyro_radps, acc_mps2
        t_prev = float(t[0] - 1.0 / self.spec.rate_hz) if self._t_prev is None else self._t_prev
        dt = np.diff(t, prepend=t_prev)
        self._t_prev = float(t[-1])
        return self._corruptor.apply(dt, np.asarray(gyro_radps, float), np.asarray(acc_mps2, float))


def _factory(params: SpecParams, ctx: BuildContext) -> SpecImuModel:
    return SpecImuModel(params, ctx)


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "imu_model",
            "spec",
            SpecParams,
            _factory,
            "IMU errors from sensors.imu: filter noise, calibration, simulation",
        )
    ]
