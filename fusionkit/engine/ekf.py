"""The EKF step of an epoch: prediction, gated Joseph-form update (eq. 12), recovery.

The prediction of an epoch is held *pending* and fused with the epoch's first update in
one compiled call (the kernel of :func:`fusionkit.nav.kalman.epoch_step`); an epoch without
a measurement applies it alone (:meth:`Ekf.predict`).
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit.kalman import epoch_step
from fusionkit.engine.recorder import RunRecorder
from fusionkit.nav.kalman import chi2_threshold, inflate_to_fit
from fusionkit.plugin import Measurement

__all__ = ["Ekf"]


class Ekf:
    """Error state ``x`` (n,), covariance ``P`` (n, n) and the gate of eq. 12.

    Parameters
    ----------
    n : number of error states
    nav_idx : (9,) indices of the navigation states (the recovery widens only these)
    gate_probability : chi-square probability of the gate (``filter.gate_probability``)
    recovery_rejections : rejections in a row after which a source is forced through
    rec : where rejections, recoveries and NIS are recorded
    """

    def __init__(
        self,
        n: int,
        nav_idx: np.ndarray,
        gate_probability: float,
        recovery_rejections: int,
        rec: RunRecorder,
    ):
        self.n = n
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.nav_idx = nav_idx
        self.gate_prob = gate_probability
        self.recovery_rejections = recovery_rejections
        self.rec = rec
        self.pending: tuple[np.ndarray, np.ndarray] | None = None
        #: the prediction the epoch applied (kept for a smoother's history; the reader resets it)
        self.consumed: tuple[np.ndarray, np.ndarray] | None = None
        #: the recovery's widening of this epoch, ``P <- D P D`` with ``D = diag(widened)`` (for a
        #: smoother's history; the reader resets it), or None
        self.widened: np.ndarray | None = None
        self.consecutive_rejects: dict[str, int] = {}
        self._thresholds: dict[int, float] = {}
        self._I = np.eye(n)
        self._Z = np.zeros((n, n))
        self._z0 = np.zeros(0)
        self._H0 = np.zeros((0, n))
        self._R0 = np.zeros((0, 0))

    def threshold(self, dim: int) -> float:
        th = self._thresholds.get(dim)
        if th is None:
            th = self._thresholds[dim] = chi2_threshold(self.gate_prob, dim)
        return th

    def predict(self) -> bool:
        """Apply the pending prediction of this epoch (no measurement); False if none was pending."""
        if self.pending is None:
            return False
        Phi, Qd = self.consumed = self.pending
        self.pending = None
        self.x, self.P, _, _ = epoch_step(
            self.x, self.P, Phi, Qd, self._z0, self._H0, self._R0, math.inf
        )
        return True

    def update(self, meas: Measurement, key: str, may_recover: bool) -> tuple[bool, bool]:
        """Gate (eq. 12 with the inverse the printed equation lacks) and Joseph-form update.

        Returns ``(applied, rejected)``. After ``recovery_rejections`` rejections in a row of
        a source that ``may_recover`` (not a pseudo-measurement), the navigation-state
        covariance is widened until the innovation is typical and the measurement applied.
        """
        z, H, R = meas.z, meas.H, meas.R
        dim = z.shape[0]
        th = self.threshold(dim)
        Phi, Qd = self.pending if self.pending is not None else (self._I, self._Z)
        if self.pending is not None:
            self.consumed = self.pending
        self.pending = None
        z = np.ascontiguousarray(z, dtype=np.float64)
        H = np.ascontiguousarray(H, dtype=np.float64)
        R = np.ascontiguousarray(R, dtype=np.float64)
        x, P, shock, ok = epoch_step(self.x, self.P, Phi, Qd, z, H, R, th)
        self.x, self.P = x, P  # the update, or the prediction alone when rejected
        if math.isfinite(shock):
            self.rec.innovation(key, shock, dim)
        if ok:
            self.consecutive_rejects[key] = 0
            return True, False
        n_rej = self.consecutive_rejects.get(key, 0) + 1
        self.consecutive_rejects[key] = n_rej
        self.rec.rejection(meas.t, key, shock, th)
        if n_rej < self.recovery_rejections or not math.isfinite(shock):
            return False, True
        if not may_recover:
            # a rejected constraint (ZUPT while creeping off, NHC in a skid) is wrong, not a jump
            # of the truth: never force it through
            self.consecutive_rejects[key] = 0
            return False, True
        # recovery: a real jump would lock the filter out forever. Widen the navigation-state
        # covariance (correlations kept) until the innovation is typical, then accept it.
        nu = z - H @ self.x
        self.P, alpha = inflate_to_fit(self.P, H, R, nu, float(dim), states=self.nav_idx)
        d = np.ones(self.n)
        d[self.nav_idx] = math.sqrt(alpha)
        self.widened = d if self.widened is None else self.widened * d
        self.rec.event(meas.t, "gate recovery", source=key, rejections=n_rej, inflation=alpha)
        self.x, self.P, shock, ok = epoch_step(
            self.x, self.P, self._I, self._Z, z, H, R, math.inf
        )
        self.consecutive_rejects[key] = 0
        return True, True

    def reset_block(self, idx: list[int] | np.ndarray, var: list[float] | np.ndarray) -> None:
        """Forget what is known about states ``idx``: zero their estimate and correlations, and
        give them the variances ``var`` (a re-initialisation from an external source)."""
        for i, v in zip(idx, var):
            self.x[i] = 0.0
            self.P[i, :] = 0.0
            self.P[:, i] = 0.0
            self.P[i, i] = v
