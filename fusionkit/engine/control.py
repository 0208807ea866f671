"""The damping controller (eqs. 7-8, 10): gains from the policy, the control signal, the loop.

At each epoch the damping policy chooses ``(k1, k2)``; the error model turns them into the
control gain ``K_u`` and the control matrix ``L``. The control ``u`` then comes from

- in PREDICTION, a damping-role source's measured velocity error ``z`` (the paper's
  odometer): ``u = -K_d z``, and the error state follows the damped loop
  (:func:`fusionkit.nav.errormodel.measured_control`);
- with output feedback, the estimate itself: ``u = -K_u x`` (a known input: the
  estimate follows the INS). With reset feedback the navigation errors are zero after
  every epoch, so this ``u`` is zero: damping acts only through a measured signal.

The navigator applies ``u`` to the INS with :func:`fusionkit.nav.errormodel.apply_control`.
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit.engine.ekf import Ekf
from fusionkit.engine.recorder import RunRecorder
from fusionkit.engine.regimes import FINE, MODES, PRED
from fusionkit.nav.errormodel import measured_control
from fusionkit.plugin import AidingSource, DampingPolicy, EpochContext, EpochInfo, ErrorModel, Measurement

__all__ = ["DampingController"]


class DampingController:
    """Chooses and computes the control signal of an epoch.

    Parameters
    ----------
    policy : the damping policy (``pipeline.damping``)
    model : the error model (``control_gain``, ``control_matrix``)
    sources : the damping-role aiding sources, in config order
    feedback : ``filter.feedback`` (``reset`` or ``output``)
    rec : where the gains are recorded
    """

    def __init__(
        self,
        policy: DampingPolicy,
        model: ErrorModel,
        sources: list[AidingSource],
        feedback: str,
        rec: RunRecorder,
    ):
        self.policy = policy
        self.model = model
        self.sources = sources
        self.feedback = feedback
        self.rec = rec
        self.iv = [model.index("dVn"), model.index("dVe")]
        self._cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray]] = {}
        self._fault_since: float | None = None
        #: the last step's damped-loop map of the error state ``A = I - L K_d H dt``, or None
        self.loop: np.ndarray | None = None

    def reset(self) -> None:
        self.policy.reset()

    def _matrices(self, k1: float, k2: float, nav: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = (k1, k2)
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = (self.model.control_gain(k1, k2), self.model.control_matrix(nav))
        return hit

    def step(
        self,
        mode: int,
        dt_e: float,
        f_n: np.ndarray,
        stats: np.ndarray,
        gps_applied: bool,
        nav: np.ndarray,
        ekf: Ekf,
        ctx: EpochContext,
    ) -> np.ndarray | None:
        """The control ``u`` (4,) to apply over the next block, or None; updates ``ekf``'s loop.

        ``stats`` are the block statistics of :func:`fusionkit.kernels.compensate_increments`
        (largest |yaw rate| at 5, largest horizontal specific force at 9).
        """
        t = ctx.t
        f_h = math.hypot(f_n[0], f_n[1])
        info = EpochInfo(
            t,
            MODES[mode],
            gps_applied,
            f_h,
            max(f_h, float(stats[9])),
            float(stats[5]),
            math.hypot(nav[3], nav[4]),
            dt_e,
        )
        k1, k2 = self.policy.gains(info)
        code = 0
        u = None
        self.loop = None
        if (k1 or k2) and dt_e > 0 and mode != FINE:
            K_u, L = self._matrices(k1, k2, nav)
            meas = self._measurement(nav, ctx) if mode == PRED and self.sources else None
            if meas is not None and not self._consistent(meas, ekf):
                meas = None  # a faulty wheel speed: this epoch runs undamped
            if meas is not None:
                # PREDICTION: control from the measured velocity error, u = -K_d (H x + n)
                code = 2
                ekf.x, ekf.P, u = measured_control(
                    ekf.x, ekf.P, L, K_u[:, self.iv], meas.z, meas.H, meas.R, dt_e
                )
                self.loop = np.eye(len(ekf.x)) - (L @ K_u[:, self.iv]) @ meas.H * dt_e
            elif self.feedback == "output":
                u = -K_u @ ekf.x
                if u.any():
                    code = 1
                    ekf.x = ekf.x + (L @ u) * dt_e  # a known input: the estimate follows the INS
                else:
                    u = None
        self.rec.gains(t, k1, k2, code)
        return u

    def _consistent(self, meas: Measurement, ekf: Ekf) -> bool:
        """The damping signal's innovation test, with the IMU as the referee.

        ``z`` is the INS velocity minus the odometer's; the INS velocity error is known to
        ``P`` (the IMU's noise, propagated), the odometer's to ``R``. A slip, a spin, or a stuck
        or zero speed while the INS moves gives, along track (``c``, the axis of ``R``),
        ``Shock = (c' nu)^2 / (c' S c)`` above the 1-dof gate of ``filter.gate_probability``:
        the epoch is not damped (the INS alone drifts no more than ``P`` says), the stretch is
        logged as events ("odometer fault" ... "odometer resumed") and warned. A non-finite
        ``S`` is a rejection as well."""
        z, H, R = meas.z, meas.H, meas.R
        nu = z - H @ ekf.x
        S = H @ ekf.P @ H.T + R
        # the test is along the direction the wheel measures (R's principal axis): every wheel
        # fault is a wrong speed along track, while the cross-track part is the vehicle's
        # no-sideslip assumption, which a heading error moves (not the odometer's business)
        evals, evecs = np.linalg.eigh(0.5 * (R + R.T))
        c = evecs[:, -1]
        s_along = float(c @ S @ c)
        shock = float((c @ nu) ** 2 / s_along) if s_along > 0 and math.isfinite(s_along) else math.inf
        th = ekf.threshold(1)
        ok = shock <= th
        if not ok:
            self.rec.warn(
                "damping.rejected",
                1,
                "damping epochs skipped: the wheel speed disagrees with the INS (slip, spin, stuck)",
                t=meas.t,
            )
            if self._fault_since is None:
                self._fault_since = meas.t
                self.rec.event(meas.t, "odometer fault", source=meas.source, shock=shock, threshold=th)
        elif self._fault_since is not None:
            self.rec.event(meas.t, "odometer resumed", source=meas.source, since=self._fault_since)
            self._fault_since = None
        return ok

    def _measurement(self, nav: np.ndarray, ctx: EpochContext) -> Measurement | None:
        """The first damping source with a signal at ``ctx.t``."""
        for src in self.sources:
            meas = src.damping_measurement(nav, self.model, ctx)
            if meas is not None:
                return meas
        return None
