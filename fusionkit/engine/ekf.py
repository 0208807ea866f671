"""The EKF step of an epoch: prediction, gated Joseph-form update (eq. 12), recovery.

The prediction of an epoch is held *pending* and fused with the epoch's first update in
one compiled call (the kernel of :func:`fusionkit.nav.kalman.epoch_step`); an epoch without
a measurement applies it alone (:meth:`Ekf.predict`).
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit import geo as _geo
from fusionkit._jit import plain
from fusionkit._jit.kalman import epoch_step
from fusionkit.engine.recorder import RunRecorder
from fusionkit.nav.kalman import chi2_threshold, inflate_to_fit
from fusionkit.plugin import Fix, Measurement

__all__ = ["Ekf", "FixTrack", "nearest_spd"]


class Ekf:
    """Error state ``x`` (n,), covariance ``P`` (n, n) and the gate of eq. 12.

    Parameters
    ----------
    n : number of error states
    nav_idx : (9,) indices of the navigation states (the recovery widens only these)
    gate_probability : chi-square probability of the gate (``filter.gate_probability``)
    recovery_rejections : rejections in a row after which a source is forced through
    rec : where rejections, recoveries and NIS are recorded
    recovery_bridge_s : the longest burst of jumped GNSS fixes the INS bridges before it
        recovers anyway (``filter.recovery_bridge_s``) [s]
    """

    def __init__(
        self,
        n: int,
        nav_idx: np.ndarray,
        gate_probability: float,
        recovery_rejections: int,
        rec: RunRecorder,
        recovery_bridge_s: float = 60.0,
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
        self.recovery_bridge_s = recovery_bridge_s
        self.tracks: dict[str, FixTrack] = {}
        self._burst: dict[str, float] = {}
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

    def update(
        self, meas: Measurement, key: str, may_recover: bool, fix: Fix | None = None
    ) -> tuple[bool, bool]:
        """Gate (eq. 12 with the inverse the printed equation lacks) and Joseph-form update.

        Returns ``(applied, rejected)``. A source that ``may_recover`` (not a pseudo-measurement)
        and is rejected several times in a row is either a diverged INS or a burst of bad
        measurements; :meth:`_recovery_reason` tells them apart (with ``fix``, the GNSS fix
        behind ``meas``). On a recovery the navigation-state covariance is widened until the
        innovation is typical and the measurement applied.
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
        track = self.tracks.setdefault(key, FixTrack()) if fix is not None else None
        jumped = track.add(fix) if track is not None and fix is not None else False
        # one reduction per array (a NaN/inf anywhere makes the sum non-finite)
        if not math.isfinite(float(z.sum()) + float(H.sum()) + float(R.sum())):
            # a broken measurement (NaN in z, H or R): the prediction alone, told
            self.x, self.P, _, _ = epoch_step(
                self.x, self.P, Phi, Qd, self._z0, self._H0, self._R0, math.inf
            )
            self.rec.warn(
                "ekf.nonfinite_measurement", 1, f"{key}: measurements with NaN/inf not used", t=meas.t
            )
            return False, True
        x, P, shock, ok = epoch_step(self.x, self.P, Phi, Qd, z, H, R, th)
        self.x, self.P = x, P  # the update, or the prediction alone when rejected
        if not math.isfinite(shock):
            # S = H P H' + R not positive definite: P has lost definiteness (or R is not PD).
            # Repair P (symmetric, eigenvalues floored) and gate again; told either way
            self.P = nearest_spd(self.P)
            self.rec.warn(
                "ekf.non_pd_innovation", 1,
                "innovation covariance not positive definite: covariance repaired", t=meas.t,
            )
            x, P, shock, ok = epoch_step(self.x, self.P, self._I, self._Z, z, H, R, th)
            self.x, self.P = x, P
        if math.isfinite(shock):
            self.rec.innovation(key, shock, dim)
        if ok:
            self.consecutive_rejects[key] = 0
            if track is not None:
                track.accepted(meas.t)
            self._burst_over(meas.t, key)
            return True, False
        n_rej = self.consecutive_rejects.get(key, 0) + 1
        self.consecutive_rejects[key] = n_rej
        self.rec.rejection(meas.t, key, shock, th)
        if not may_recover:
            # a rejected constraint (ZUPT while creeping off, NHC in a skid) is wrong, not a jump
            # of the truth: never force it through
            self.consecutive_rejects[key] = 0
            return False, True
        reason = self._recovery_reason(meas.t, key, n_rej, track, jumped, shock)
        if reason is None:
            return False, True
        # recovery: a real jump would lock the filter out forever. Widen the navigation-state
        # covariance (correlations kept) until the innovation is typical, then accept it.
        nu = z - H @ self.x
        self.P, alpha = inflate_to_fit(self.P, H, R, nu, float(dim), states=self.nav_idx)
        d = np.ones(self.n)
        d[self.nav_idx] = math.sqrt(alpha)
        self.widened = d if self.widened is None else self.widened * d
        self.rec.event(meas.t, "gate recovery", source=key, rejections=n_rej, inflation=alpha, reason=reason)
        self.rec.warn("ekf.recovery", 1, "gate recoveries (the filter re-opened to a source)", t=meas.t)
        self.x, self.P, shock, ok = epoch_step(
            self.x, self.P, self._I, self._Z, z, H, R, math.inf
        )
        self.consecutive_rejects[key] = 0
        if track is not None:
            track.accepted(meas.t)
        self._burst_over(meas.t, key)
        return True, True

    def _recovery_reason(
        self, t: float, key: str, n_rej: int, track: FixTrack | None, jumped: bool, shock: float
    ) -> str | None:
        """Whether a run of rejections re-opens the filter, and why (None: keep rejecting).

        - The fixes of the run jumped away from the track of the last accepted fix (two
          consecutive fixes disagree with each other and with the motion between them): a
          *burst* of bad fixes. The INS bridges it: no recovery, until the run is longer than
          ``recovery_bridge_s`` (the INS cannot be trusted that long; the truth may have moved).
        - The fixes agree with each other and with a consistent motion (two or more links of
          the run checked, none jumped): it is the INS that is off, recover after 2 rejections.
        - Otherwise (no fix to check, e.g. the first fixes after an outage when the links are
          too long to check, or a source without fixes): after ``recovery_rejections``.
        """
        if track is None:
            return "rejections" if n_rej >= self.recovery_rejections else None
        since = track.since_accepted
        run_s = t - since if since is not None else 0.0
        if track.jumps:
            if key not in self._burst:
                self._burst[key] = t
                self.rec.event(t, "GNSS burst: no recovery", source=key, jump_at=track.jumps[0])
            self.rec.warn(
                "gnss.burst_rejected", 1,
                "GNSS fixes rejected as a burst (they jumped off the INS track; the INS bridged them)",
                t=t,
            )
            if run_s > self.recovery_bridge_s:
                return "burst longer than recovery_bridge_s"
            return None
        if track.links >= 2 and n_rej >= 2:
            return "fixes consistent"
        return "rejections" if n_rej >= self.recovery_rejections else None

    def _burst_over(self, t: float, key: str) -> None:
        t0 = self._burst.pop(key, None)
        if t0 is not None:
            self.rec.event(t, "GNSS burst over", source=key, since=t0)

    def reset_block(self, idx: list[int] | np.ndarray, var: list[float] | np.ndarray) -> None:
        """Forget what is known about states ``idx``: zero their estimate and correlations, and
        give them the variances ``var`` (a re-initialisation from an external source)."""
        for i, v in zip(idx, var):
            self.x[i] = 0.0
            self.P[i, :] = 0.0
            self.P[:, i] = 0.0
            self.P[i, i] = v


def nearest_spd(P: np.ndarray, floor: float = 1e-12) -> np.ndarray:
    """``P`` made symmetric positive definite: eigenvalues floored at ``floor`` times the largest
    (and at least ``floor``)."""
    S = 0.5 * (P + P.T)
    S = np.where(np.isfinite(S), S, 0.0)
    w, V = np.linalg.eigh(S)
    w = np.maximum(w, max(floor, floor * float(np.abs(w).max(initial=0.0))))
    return (V * w) @ V.T


_ELLIPSOID_W2 = plain(_geo.ellipsoid_w2)
_RADII_W2 = plain(_geo.radii_w2)


class FixTrack:
    """The recent GNSS fixes of one source: do consecutive fixes agree with each other and with
    the motion between them?

    Two fixes ``dt`` apart (at most :attr:`MAX_LINK_S`) *jump* when their horizontal
    displacement differs from the mean of their velocities times ``dt`` (or, without
    velocities, from the previous displacement's) by more than
    ``4 sqrt(var_a + var_b) + 1 m/s dt + 1.5 m/s^2 dt^2 + 1 m`` (position noise, velocity
    noise, acceleration). ``jumps`` holds the times of the jumps since the last accepted fix,
    ``links`` how many links were checked since then.
    """

    MAX_LINK_S = 3.0

    def __init__(self) -> None:
        self.prev: Fix | None = None
        self.prev_vel: tuple[float, float] | None = None
        self.since_accepted: float | None = None
        self.jumps: list[float] = []
        self.links = 0

    def add(self, fix: Fix) -> bool:
        """Check ``fix`` against the previous one; True if it jumped."""
        prev, self.prev = self.prev, fix
        if prev is None:
            return False
        dt = fix.t - prev.t
        if not 0.0 < dt <= self.MAX_LINK_S:
            self.prev_vel = None
            return False
        # scalar arithmetic: this runs at every GNSS epoch (small numpy ops cost ~10x here); the
        # radii (eq. 5) from the kernels' own plain-Python source, as fusionkit.nav.earth does
        lat = float(prev.lat_rad)
        r_m, r_p = _RADII_W2(_ELLIPSOID_W2(math.sin(lat)))
        h = float(prev.h_m)
        dn = (float(fix.lat_rad) - lat) * (r_m + h)
        de = (float(fix.lon_rad) - float(prev.lon_rad)) * (r_p + h) * math.cos(lat)
        va, vb = prev.vel_n_mps, fix.vel_n_mps
        van, vae, vbn, vbe = float(va[0]), float(va[1]), float(vb[0]), float(vb[1])
        if math.isfinite(van + vae + vbn + vbe):
            vn, ve = 0.5 * (van + vbn), 0.5 * (vae + vbe)
        elif self.prev_vel is not None:
            vn, ve = self.prev_vel
        else:
            self.prev_vel = (dn / dt, de / dt)
            return False
        self.prev_vel = (dn / dt, de / dt)
        pa, pb = prev.pos_var_m2, fix.pos_var_m2
        var = float(pa[0]) + float(pa[1]) + float(pb[0]) + float(pb[1])
        tol = 4.0 * math.sqrt(max(var, 0.0)) + 1.0 * dt + 1.5 * dt * dt + 1.0
        miss = math.hypot(dn - vn * dt, de - ve * dt)
        self.links += 1
        if not math.isfinite(miss) or miss > tol:
            self.jumps.append(fix.t)
            return True
        return False

    def accepted(self, t: float) -> None:
        """The filter accepted the current fix: a new run starts here."""
        self.since_accepted = t
        self.jumps = []
        self.links = 0
