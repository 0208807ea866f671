"""The builtin ``odometer`` aiding source: wheel speed along body x.

``role: damping`` (the paper): in PREDICTION its speed drives the damping control,
``dV_n = V_INS - C_nb [s, 0, 0]'``; ``role: update``: an EKF measurement of the body
velocity (with the non-holonomic constraint). Linearisation: ``v_b = C_bn v_n``, so
``delta v_b = C_bn dV - C_bn [v_n x] phi`` (docs/aiding.md).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from fusionkit.constants import G0
from fusionkit.plugin import (
    AidingSource,
    BuildContext,
    EpochContext,
    ErrorModel,
    Measurement,
    Params,
    StreamData,
)
from fusionkit_builtins.aiding.common import NavIndex, bin_mean, bins, count, skew

__all__ = ["OdometerParams", "Odometer"]


class OdometerParams(Params):
    role: Literal["damping", "update"] = Field(
        "damping",
        description="damping: drives the control signals in PREDICTION (the paper); update: EKF measurement",
    )
    speed_std_mps: float | None = Field(
        None, gt=0, description="1-sigma; default sensors.odometer.speed_std_mps"
    )
    nhc: bool = Field(True, description="with role=update, add the non-holonomic constraint (v_y = v_z = 0)")
    nhc_std_mps: float = Field(0.1, gt=0)
    rate_hz: float = Field(1.0, gt=0, description="use the odometer at most this often [Hz]")
    min_speed_mps: float = Field(0.0, ge=0)
    max_age_s: float = Field(
        2.0,
        gt=0,
        description="role=damping: a speed older than this at the epoch (an odometer gap) gives no "
        "damping signal; counted as 'stale' and warned [s]",
    )


class Odometer(AidingSource):
    """Odometer speed along body x: damping signal in PREDICTION, or a body-velocity measurement."""

    stream: ClassVar[str] = "odometer"

    def __init__(self, params: OdometerParams, ctx: BuildContext):
        self.p = params
        self.role = params.role
        spec = getattr(ctx.sensors, "odometer", None)
        self.std = params.speed_std_mps or max(float(getattr(spec, "speed_std_mps", 0.05)), 0.01)
        # the scale-factor uncertainty (1-sigma fraction) enters R in proportion to the speed
        self.scale_std = float(spec.si().scale_error) if spec is not None else 0.0
        self.counts: dict[str, int] = {}
        self.t = np.zeros(0)
        self.t_known = np.zeros(0)
        self.speed = np.zeros(0)
        self._nav_index = NavIndex()

    def bind(self, data: StreamData | None) -> None:
        if data is None:
            return
        t, s = data.t, data.columns["speed_mps"]
        if len(t) > 1:
            # thin to rate_hz by averaging the samples of each bin (white noise falls by sqrt(k));
            # each sample averages the interval ending at its t, so a bin's mean belongs to the
            # middle of the bin, not to its end
            k, n, dt = bins(t, self.p.rate_hz)
            if k > 1:
                # a bin is known only once its last sample has arrived
                self.t_known = t[k - 1 : n : k].copy()
                t = bin_mean(t, k, n) - 0.5 * dt
                s = bin_mean(s, k, n)
                self.std = self.std / math.sqrt(k)
            else:
                self.t_known = t.copy()
                t = t - 0.5 * dt
        else:
            self.t_known = t.copy()
        self.t, self.speed = t, s

    def epochs(self) -> np.ndarray | None:
        return self.t

    def speed_at(self, t: float, accel_mps2: float = 0.0) -> float:
        """The odometer speed at ``t`` [s] from the samples known by then (causal).

        The newest (thinned) sample whose last raw sample is stamped at or before ``t`` is
        carried forward to ``t`` with the along-track acceleration ``accel_mps2`` (from the
        IMU): ``s(t) = s_k + a (t - t_k)``, where ``t_k`` is the middle of the sample's interval.
        NaN before the first sample, for a NaN sample, or when that sample is older than
        ``max_age_s`` (a gap: no damping signal)."""
        k = int(np.searchsorted(self.t_known, t + 1e-9, side="right")) - 1
        if k < 0:
            return math.nan
        age = t - float(self.t[k])
        if age > self.p.max_age_s:
            count(self.counts, "stale")
            return math.nan
        return float(self.speed[k]) + accel_mps2 * age

    def damping_measurement(
        self, nav: np.ndarray, model: ErrorModel, ctx: EpochContext
    ) -> Measurement | None:
        """``z = V_INS - C_nb [s(t), 0, 0]`` (horizontal NED, m/s) at the INS time ``ctx.t``: the
        damping signal of the paper.

        The speed is the last one known at ``t``, carried forward by the IMU's along-track
        acceleration (:meth:`speed_at`): a stale sample alone would read as a velocity error of
        acceleration x age while the vehicle speeds up or brakes, and a later sample would make
        the filter non-causal. The engine gates the signal with its own innovation test (a slip,
        a spin, a stuck or zero speed while the IMU says the vehicle moves gives no damping).
        The measured ``dV`` is ``dV - [v_n x] phi + C_nb [n, 0, 0]'``: the loop couples tilt
        and heading, and the noise (white + scale factor) lies along body x.
        """
        dcm_nb = ctx.dcm_nb
        # along-track acceleration from the IMU (a = f + g, body x), to carry the last known
        # speed forward to the epoch without waiting for a later sample
        accel = float(ctx.f_b[0]) + G0 * float(dcm_nb[2, 0])
        s = self.speed_at(ctx.t, accel)
        if not math.isfinite(s):
            return None
        dv = nav[3:6] - dcm_nb[:, 0] * s
        speed = math.hypot(nav[3], nav[4])
        var = float(self.std) ** 2 + (float(self.scale_std) * speed) ** 2
        iv = self._nav_index(model)
        H = np.zeros((2, model.n_states))
        H[0, iv[0]] = H[1, iv[1]] = 1.0
        H[:, iv[3:6]] = -skew(nav[3:6])[:2]
        c = dcm_nb[:2, 0]
        R = var * np.outer(c, c) + 1e-8 * np.eye(2)
        return Measurement(dv[:2], H, R, "odometer", float(ctx.t))

    def measure(self, k: int, nav: np.ndarray, model: ErrorModel, ctx: EpochContext) -> Measurement | None:
        s = self.speed[k]
        if not math.isfinite(s):
            count(self.counts, "missing")
            return None
        iv = self._nav_index(model)
        dcm_nb = ctx.dcm_nb
        dcm_bn = dcm_nb.T
        vel_n = nav[3:6]
        vel_b = dcm_bn @ vel_n
        n = model.n_states
        m = 3 if self.p.nhc else 1
        H = np.zeros((m, n))
        hv = dcm_bn[:m]
        hphi = -(dcm_bn @ skew(vel_n))[:m]
        H[:, iv[0] : iv[0] + 3] = hv
        H[:, iv[3] : iv[3] + 3] = hphi
        z = vel_b[:m].copy()
        z[0] -= s
        var = [self.std**2 + (self.scale_std * s) ** 2] + [self.p.nhc_std_mps**2] * (m - 1)
        return Measurement(z, H, np.diag(var), "odometer", float(self.t[k]))
