"""The error-state Kalman filter: prediction with control (eq. 11), Joseph-form update,
the innovation gate of eq. 12 (with the inverse the printed equation lacks), a recovery
rule against lock-out, and NIS/NEES consistency helpers.

Conventions: ``x`` (n,), ``P`` (n, n); a measurement is ``z = H x + v``, ``v ~ N(0, R)``
with ``z`` = INS-predicted minus measured (:class:`fusionkit.plugin.Measurement`).
Every returned covariance is symmetrised.

The navigator's per-epoch call is :func:`epoch_step` (compiled; a few microseconds for
n = 15, m = 6); :func:`predict` and :func:`update` are the readable numpy reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from fusionkit._jit import kalman as _k

__all__ = [
    "predict",
    "update",
    "innovation_gate",
    "chi2_threshold",
    "chi2_band",
    "nis",
    "nees",
    "whitened_innovation",
    "epoch_step",
    "inflate_to_fit",
    "GateRecovery",
    "GateDecision",
]


def _sym(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + P.T)


def predict(
    x: np.ndarray,
    P: np.ndarray,
    Phi: np.ndarray,
    Qd: np.ndarray,
    L: np.ndarray | None = None,
    u: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Prediction of eq. 11: ``x- = Phi x + L u``, ``P- = Phi P Phi' + Qd``.

    Parameters
    ----------
    x : (n,), P : (n, n), Phi : (n, n), Qd : (n, n)
    L : (n, p), optional
        The *discrete* input matrix (e.g. ``L dt`` for a control held over the step).
    u : (p,), optional
        Control held over the interval (``u = -K_u x_hat``), treated as known.

    Returns
    -------
    x : (n,), P : (n, n)
    """
    xm = Phi @ x
    if L is not None and u is not None:
        xm = xm + L @ u
    return xm, _sym(Phi @ P @ Phi.T + Qd)


def update(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joseph-form measurement update.

    ``nu = z - H x``, ``S = H P H' + R``, ``K = P H' S^-1``, ``x+ = x + K nu``,
    ``P+ = (I - K H) P (I - K H)' + K R K'`` (positive semi-definite for any ``K``).

    Returns
    -------
    x : (n,), P : (n, n), nu : (m,) innovation, S : (m, m) its covariance
    """
    nu = z - H @ x
    PHt = P @ H.T
    S = _sym(H @ PHt + R)
    K = np.linalg.solve(S, PHt.T).T
    A = np.eye(P.shape[0]) - K @ H
    Pp = A @ P @ A.T + K @ R @ K.T
    return x + K @ nu, _sym(Pp), nu, S


def nis(nu: np.ndarray, S: np.ndarray) -> float:
    """Normalised innovation squared ``nu' S^-1 nu`` (chi-square with ``m`` dof if consistent)."""
    return float(nu @ np.linalg.solve(S, nu))


def nees(err: np.ndarray, P: np.ndarray) -> float:
    """Normalised estimation error squared ``e' P^-1 e`` (``e = x_hat - x_true``; chi-square)."""
    return float(err @ np.linalg.solve(P, err))


def whitened_innovation(nu: np.ndarray, S: np.ndarray) -> np.ndarray:
    """``Lc^-1 nu`` with ``S = Lc Lc'``: components i.i.d. N(0, 1) if the filter is consistent."""
    return np.linalg.solve(np.linalg.cholesky(S), nu)


# Chi-square quantiles: a table for the usual probabilities and dims 1..9 (scipy.stats
# costs ~0.8 s to import); other values go through scipy lazily and are cached.
_CHI2_TABLE: dict[float, tuple[float, ...]] = {
    0.9: (
        2.705543454095404, 4.605170185988092, 6.251388631170325, 7.779440339734858,
        9.236356899781123, 10.644640675668422, 12.017036623780532, 13.36156613651173,
        14.683656573259837,
    ),
    0.95: (
        3.841458820694124, 5.991464547107979, 7.814727903251179, 9.487729036781154,
        11.070497693516351, 12.591587243743977, 14.067140449340169, 15.50731305586545,
        16.918977604620448,
    ),
    0.99: (
        6.6348966010212145, 9.21034037197618, 11.344866730144373, 13.276704135987622,
        15.08627246938899, 16.811893829770927, 18.475306906582357, 20.090235029663233,
        21.665994333461924,
    ),
    0.995: (
        7.879438576622417, 10.596634733096073, 12.838156466598647, 14.860259000560243,
        16.74960234363904, 18.547584178511087, 20.27773987496262, 21.95495499065953,
        23.589350781257387,
    ),
    0.999: (
        10.827566170662733, 13.815510557964274, 16.26623619623813, 18.46682695290317,
        20.515005652432873, 22.457744484825323, 24.321886347856854, 26.12448155837614,
        27.877164871256568,
    ),
    0.9999: (
        15.136705226623606, 18.420680743952584, 21.107513466160444, 23.512742444991076,
        25.74483195905612, 27.85634123601417, 29.87750390922517, 31.827628001262585,
        33.719948438964906,
    ),
}  # fmt: skip


@lru_cache(maxsize=256)
def chi2_threshold(prob: float, dim: int) -> float:
    """``chi2.ppf(prob, dim)``: the gate threshold for a ``dim``-dimensional innovation.

    Table lookup for ``prob`` in {0.9, 0.95, 0.99, 0.995, 0.999, 0.9999} and
    ``dim <= 9``; otherwise scipy (imported on first need), cached.
    """
    if not 0.0 < prob < 1.0:
        raise ValueError(f"gate probability must be in (0, 1), got {prob}")
    if dim < 1:
        raise ValueError(f"measurement dimension must be >= 1, got {dim}")
    row = _CHI2_TABLE.get(float(prob))
    if row is not None and dim <= len(row):
        return row[dim - 1]
    from scipy.stats import chi2

    return float(chi2.ppf(prob, dim))


def chi2_band(dof: int, n_runs: int, prob: float = 0.95) -> tuple[float, float]:
    """Two-sided ``prob`` band of the average of ``n_runs`` i.i.d. chi-square(``dof``) values.

    For a Monte Carlo NEES (or a time-averaged NIS): the sum is chi-square with
    ``n_runs * dof`` degrees of freedom, so the band is
    ``chi2.ppf([(1-prob)/2, (1+prob)/2], n_runs dof) / n_runs``.
    """
    from scipy.stats import chi2

    a = 0.5 * (1.0 - prob)
    k = dof * n_runs
    return float(chi2.ppf(a, k)) / n_runs, float(chi2.ppf(1.0 - a, k)) / n_runs


def innovation_gate(
    nu: np.ndarray, S: np.ndarray, prob: float = 0.999
) -> tuple[float, float, bool]:
    """The gate of eq. 12 done right: ``Shock = nu' S^-1 nu`` against ``chi2.ppf(prob, m)``.

    (Printed eq. 12 multiplies by ``S`` instead of its inverse: that statistic grows
    with the filter's own uncertainty and has no fixed distribution.)

    Returns
    -------
    shock : float, threshold : float, accepted : bool (``shock <= threshold``)
    """
    shock = nis(nu, S)
    thr = chi2_threshold(prob, int(nu.shape[0]))
    return shock, thr, bool(shock <= thr)


def epoch_step(
    x: np.ndarray,
    P: np.ndarray,
    Phi: np.ndarray,
    Qd: np.ndarray,
    L: np.ndarray | None,
    u: np.ndarray | None,
    z: np.ndarray | None,
    H: np.ndarray | None,
    R: np.ndarray | None,
    gate_threshold: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """Predict, gate and update (the compiled kernel the navigator runs, plus an optional control).

    ``L`` is the discrete input matrix (n, p) and ``u`` (p,) a known control added to the
    prediction, ``x- = Phi x + L u``; ``None`` means none (the navigator's case: its damping
    control enters after the epoch). With a control the prediction and the update are two
    kernel calls. ``z = None`` (or empty) means no measurement: the prediction is
    returned with ``shock = 0``, ``accepted = False``. A measurement whose Shock
    exceeds ``gate_threshold`` is rejected and the prediction returned (the paper:
    "the extrapolated value ... is used as the filter output"); ``inf`` disables the
    gate.

    Returns
    -------
    x : (n,), P : (n, n), shock : float, accepted : bool
    """
    n = x.shape[0]
    f8 = np.float64
    if z is None or H is None or R is None:
        z = np.zeros(0)
        H = np.zeros((0, n))
        R = np.zeros((0, 0))
    x = np.ascontiguousarray(x, f8)
    P = np.ascontiguousarray(P, f8)
    Phi = np.ascontiguousarray(Phi, f8)
    Qd = np.ascontiguousarray(Qd, f8)
    z = np.ascontiguousarray(z, f8)
    H = np.ascontiguousarray(H, f8)
    R = np.ascontiguousarray(R, f8)
    if L is not None and u is not None and np.any(u):
        empty = np.zeros(0), np.zeros((0, n)), np.zeros((0, 0))
        x, P, _, _ = _k.epoch_step(x, P, Phi, Qd, *empty, np.inf)
        x = x + np.asarray(L, f8) @ np.asarray(u, f8)
        Phi, Qd = np.eye(n), np.zeros((n, n))
    xo, Po, shock, acc = _k.epoch_step(x, P, Phi, Qd, z, H, R, float(gate_threshold))
    return xo, Po, float(shock), bool(acc)


def inflate_to_fit(
    P: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
    nu: np.ndarray,
    target: float,
    states: Any = None,
    max_factor: float = 1e12,
) -> tuple[np.ndarray, float]:
    """Widen ``P`` until the innovation ``nu`` is no longer an outlier.

    Finds the smallest ``alpha >= 1`` (bisection in ``log alpha``) such that, with
    ``D = diag(sqrt(alpha) on states, 1 elsewhere)`` and ``P' = D P D``,
    ``nu' (H P' H' + R)^-1 nu <= target``; ``P'`` keeps every correlation and stays
    positive semi-definite. When ``H`` touches only ``states`` this is
    ``H P' H' = alpha H P H'``, monotone in ``alpha``.

    Parameters
    ----------
    P : (n, n), H : (m, n), R : (m, m), nu : (m,)
    target : float   Shock to reach, e.g. ``m`` (a typical innovation) or the threshold
    states : index array, optional   states to widen (default: all)
    max_factor : float   upper bound on ``alpha``

    Returns
    -------
    P : (n, n) widened, alpha : float
    """
    n = P.shape[0]
    mask = np.zeros(n, dtype=bool)
    if states is None:
        mask[:] = True
    else:
        mask[np.asarray(states, dtype=int)] = True

    def widened(alpha: float) -> np.ndarray:
        d = np.where(mask, np.sqrt(alpha), 1.0)
        return P * np.outer(d, d)

    def shock(alpha: float) -> float:
        Pw = widened(alpha)
        return nis(nu, H @ Pw @ H.T + R)

    if shock(1.0) <= target:
        return P.copy(), 1.0
    lo, hi = 0.0, float(np.log(max_factor))
    if shock(max_factor) > target:
        return widened(max_factor), max_factor
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if shock(float(np.exp(mid))) > target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-3:
            break
    alpha = float(np.exp(hi))
    return _sym(widened(alpha)), alpha


@dataclass
class GateDecision:
    """What :meth:`GateRecovery.decide` tells the navigator to do with one measurement.

    Attributes
    ----------
    action : ``"accept"``, ``"reject"`` or ``"recover"`` (widen ``P`` with
        :func:`inflate_to_fit`, then update)
    consecutive : int   rejections of this source in a row, including this one
    """

    action: str
    consecutive: int


@dataclass
class GateRecovery:
    """The recovery rule that keeps a real jump from locking the filter out forever.

    Rule: a source's measurement that fails the gate is rejected (the prediction is
    used, as the paper says). After ``max_consecutive`` rejections *in a row* of the
    same source, the filter concludes that its own state, not the source, is wrong
    (the source has been consistently elsewhere for that long: an undetected INS
    fault, a diverged outage, a real position jump): the next failing measurement
    triggers ``"recover"``: the covariance of ``states`` (default: all navigation
    states) is widened by :func:`inflate_to_fit` until the innovation's Shock equals
    ``target_dim_factor * m`` (a typical, not borderline, innovation), and the
    measurement is applied. Any accepted measurement resets the count. An isolated
    outlier or a burst shorter than ``max_consecutive`` (e.g. a 50-500 m multipath
    jump lasting a few seconds) is therefore rejected, a persistent one is adopted
    after ``max_consecutive`` epochs. ``max_consecutive = 0`` disables recovery.

    Attributes
    ----------
    max_consecutive : int   default 5 (5 s at 1 Hz GPS)
    target_dim_factor : float   default 1.0
    states : index array or None   states to widen (default the 9 navigation states)
    counts : dict   consecutive rejections per source
    """

    max_consecutive: int = 5
    target_dim_factor: float = 1.0
    states: Any = None
    counts: dict[str, int] = field(default_factory=dict)

    def decide(self, source: str, accepted: bool) -> GateDecision:
        """Update the count of ``source`` with a gate outcome and return the action."""
        if accepted:
            self.counts[source] = 0
            return GateDecision("accept", 0)
        c = self.counts.get(source, 0) + 1
        if self.max_consecutive > 0 and c > self.max_consecutive:
            self.counts[source] = 0
            return GateDecision("recover", c)
        self.counts[source] = c
        return GateDecision("reject", c)

    def recover(
        self, P: np.ndarray, H: np.ndarray, R: np.ndarray, nu: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Widened ``P`` (and the factor) for the measurement that triggered ``"recover"``."""
        states = self.states
        if states is None:
            states = [0, 1, 2, 3, 4, 5, 9, 10, 11] if P.shape[0] == 15 else None
        return inflate_to_fit(P, H, R, nu, self.target_dim_factor * nu.shape[0], states)

    def reset(self) -> None:
        """Forget all counts (a new run)."""
        self.counts.clear()
