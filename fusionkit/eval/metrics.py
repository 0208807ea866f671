"""Accuracy and consistency metrics of a navigation run (pure functions, no I/O).

The estimate is scored against a reference: the simulator's truth, or, for real
data, the GNSS solution withheld during artificial outages (the paper's method,
section VI; for drive_0708 the RTK-fixed, Q = 1, epochs). The estimate is
interpolated onto the reference times; errors are ``delta = computed - true``.

Trajectories are dicts of arrays (see :func:`evaluate`)::

    t         (N,)    time [s] on the input files' scale, increasing
    lat_rad   (N,)    geodetic latitude [rad]
    lon_rad   (N,)    longitude [rad]
    h_m       (N,)    ellipsoidal height [m]
    vel_n_mps (N, 3)  velocity, NED [m/s]            (optional in a reference)
    rpy_rad   (N, 3)  roll, pitch, yaw, 3-2-1 [rad]  (optional)
    mode      (N,)    regime strings INIT/COARSE/FINE/NAV/PRED (optional, estimate only)

Position errors are resolved in the local NED frame at the reference point
(:func:`fusionkit.nav.earth.lla_to_ned`, exact through ECEF).

Per outage window ``[t0, t1]`` (only reference epochs with ``t0 <= t <= t1``
count) :func:`evaluate` gives Table III's RMS of the north and east position
errors and of the north and east velocity errors, the maximum horizontal error,
the horizontal error at the end of the outage (last reference epoch ``<= t1``),
and the drift: that end error as a percentage of the distance travelled in the
window. The windows are also pooled, and the whole run is scored (horizontal,
vertical, velocity and attitude RMS). See ``docs/metrics.md``.

NEES/NIS helpers: :func:`nees`, :func:`nis`, :func:`chi2_band`,
:func:`nees_consistency`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fusionkit.nav import earth

__all__ = [
    "WINDOW_METRICS",
    "RUN_METRICS",
    "NAV_MODES",
    "T_TOL_S",
    "interpolate_trajectory",
    "errors_at_reference",
    "window_metrics",
    "pooled_metrics",
    "run_metrics",
    "evaluate",
    "wrap_angle",
    "rms",
    "nees",
    "nis",
    "chi2_band",
    "nees_consistency",
]

#: Time tolerance [s]: a reference epoch this close outside the estimate's span is still
#: scored (the value at the end is held), and window bounds are widened by it.
T_TOL_S: float = 1e-6

#: Regimes that count as navigation for the whole-run metrics when ``mode`` is given.
NAV_MODES: tuple[str, ...] = ("NAV", "PRED")

#: Metric names of one outage window, in output order (units in the names).
WINDOW_METRICS: tuple[str, ...] = (
    "n",
    "rms_n_m",
    "rms_e_m",
    "rms_vn_mps",
    "rms_ve_mps",
    "rms_h_m",
    "rms_v_m",
    "max_h_m",
    "end_h_m",
    "end_t_s",
    "distance_m",
    "drift_pct",
    "rms_yaw_deg",
    "pred_fraction",
)

#: Metric names of the whole run, in output order.
RUN_METRICS: tuple[str, ...] = (
    "n",
    "rms_h_m",
    "rms_v_m",
    "rms_n_m",
    "rms_e_m",
    "max_h_m",
    "rms_vn_mps",
    "rms_ve_mps",
    "rms_vd_mps",
    "rms_roll_deg",
    "rms_pitch_deg",
    "rms_yaw_deg",
    "max_yaw_deg",
)


# ----------------------------------------------------------------------------- helpers


def wrap_angle(a_rad: Any) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)`` [rad]."""
    a = np.asarray(a_rad, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def rms(x: Any, axis: int | None = None) -> Any:
    """Root mean square over finite values (NaN ignored); NaN when there are none."""
    a = np.asarray(x, dtype=np.float64)
    finite = np.isfinite(a)
    n = finite.sum(axis=axis)
    s = np.where(finite, a * a, 0.0).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(s / n)


def _f(x: Any) -> float | None:
    """A JSON-able float: ``None`` for NaN/inf."""
    v = float(x)
    return v if math.isfinite(v) else None


def _nanmax(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def _col(d: Mapping[str, Any], key: str, n: int, width: int | None = None) -> np.ndarray | None:
    if key not in d or d[key] is None:
        return None
    a = np.asarray(d[key], dtype=np.float64)
    shape = (n,) if width is None else (n, width)
    if a.shape != shape:
        raise ValueError(f"{key}: expected shape {shape}, found {a.shape}")
    return a


# ----------------------------------------------------------------------------- errors


def interpolate_trajectory(traj: Mapping[str, Any], t: np.ndarray) -> dict[str, np.ndarray]:
    """Linear interpolation of a trajectory onto times ``t``.

    Longitude and the Euler angles are unwrapped before interpolation and
    wrapped after; ``mode`` is held from the last sample at or before ``t``.
    Times outside ``[traj.t[0], traj.t[-1]]`` give NaN (no extrapolation).

    Parameters
    ----------
    traj : mapping
        Trajectory dict (see the module docstring); ``t`` increasing.
    t : ndarray, shape (M,)
        Times [s].

    Returns
    -------
    dict
        The same keys as ``traj`` (those present), sampled at ``t``.
    """
    tt = np.asarray(traj["t"], dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    n = tt.size
    out: dict[str, np.ndarray] = {"t": t}
    inside = (t >= tt[0] - T_TOL_S) & (t <= tt[-1] + T_TOL_S) if n else np.zeros(t.shape, bool)

    def interp(y: np.ndarray) -> np.ndarray:
        v = np.interp(t, tt, y)
        v[~inside] = np.nan
        return v

    for key in ("lat_rad", "h_m"):
        a = _col(traj, key, n)
        if a is not None:
            out[key] = interp(a)
    lon = _col(traj, "lon_rad", n)
    if lon is not None:
        out["lon_rad"] = wrap_angle(interp(np.unwrap(lon)))
    vel = _col(traj, "vel_n_mps", n, 3)
    if vel is not None:
        out["vel_n_mps"] = np.stack([interp(vel[:, i]) for i in range(3)], axis=1)
    rpy = _col(traj, "rpy_rad", n, 3)
    if rpy is not None:
        out["rpy_rad"] = np.stack(
            [wrap_angle(interp(np.unwrap(rpy[:, i]))) for i in range(3)], axis=1
        )
    if "mode" in traj and traj["mode"] is not None:
        mode = np.asarray(traj["mode"]).astype(str)
        idx = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, max(n - 1, 0))
        held = mode[idx] if n else np.full(t.shape, "", dtype=str)
        out["mode"] = np.where(inside, held, "")
    return out


def errors_at_reference(traj: Mapping[str, Any], ref: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Errors of the estimate at the reference epochs (``delta = computed - true``).

    Parameters
    ----------
    traj : mapping
        The estimate (module docstring); needs ``t, lat_rad, lon_rad, h_m``.
    ref : mapping
        The reference, same layout, sampled at its own times; ``vel_n_mps`` and
        ``rpy_rad`` optional, NaN marks a missing component.

    Returns
    -------
    dict
        ``t (M,)`` reference times; ``pos_ned_m (M, 3)`` position error in NED at the
        reference point [m]; ``h_m (M,)`` height error [m]; ``horiz_m (M,)``;
        ``vel_n_mps (M, 3)`` [m/s] and ``rpy_rad (M, 3)`` (wrapped) when both sides
        have them; ``mode (M,)`` when the estimate has it; ``ref_lla (M, 3)`` the
        reference ``[lat_rad, lon_rad, h_m]`` (for distances travelled).
    """
    t_ref = np.asarray(ref["t"], dtype=np.float64)
    m = t_ref.size
    est = interpolate_trajectory(traj, t_ref)
    lat_r = _col(ref, "lat_rad", m)
    lon_r = _col(ref, "lon_rad", m)
    h_r = _col(ref, "h_m", m)
    if lat_r is None or lon_r is None or h_r is None:
        raise ValueError("reference needs t, lat_rad, lon_rad, h_m")
    pos = earth.lla_to_ned(est["lat_rad"], est["lon_rad"], est["h_m"], lat_r, lon_r, h_r)
    out: dict[str, np.ndarray] = {
        "t": t_ref,
        "pos_ned_m": pos,
        "h_m": est["h_m"] - h_r,
        "horiz_m": np.hypot(pos[:, 0], pos[:, 1]),
    }
    v_r = _col(ref, "vel_n_mps", m, 3)
    if v_r is not None and "vel_n_mps" in est:
        out["vel_n_mps"] = est["vel_n_mps"] - v_r
    a_r = _col(ref, "rpy_rad", m, 3)
    if a_r is not None and "rpy_rad" in est:
        out["rpy_rad"] = wrap_angle(est["rpy_rad"] - a_r)
    if "mode" in est:
        out["mode"] = est["mode"]
    out["ref_lla"] = np.stack([lat_r, lon_r, h_r], axis=1)
    return out


# ----------------------------------------------------------------------------- metrics


def _path_length(lla: np.ndarray) -> float:
    """Horizontal length of a polyline of geodetic points ``(K, 3)`` [m], NaN points skipped."""
    p = lla[np.all(np.isfinite(lla), axis=1)]
    if len(p) < 2:
        return 0.0
    d = np.diff(p, axis=0)
    mid_lat = 0.5 * (p[1:, 0] + p[:-1, 0])
    mid_h = 0.5 * (p[1:, 2] + p[:-1, 2])
    ned = earth.dlla_to_ned(d[:, 0], wrap_angle(d[:, 1]), d[:, 2], mid_lat, mid_h)
    return float(np.hypot(ned[:, 0], ned[:, 1]).sum())


def _rms_or_none(
    err: Mapping[str, np.ndarray], key: str, sel: np.ndarray, col: int
) -> float | None:
    if key not in err:
        return None
    return _f(rms(err[key][sel, col]))


def window_metrics(err: Mapping[str, np.ndarray], t0: float, t1: float) -> dict[str, Any]:
    """Metrics of one outage window from :func:`errors_at_reference` output.

    Only reference epochs with ``t0 <= t <= t1`` count. Keys are
    :data:`WINDOW_METRICS` plus ``index``-free ``t0``/``t1``; a metric that cannot
    be computed (no epochs, no velocity in the reference, zero distance) is ``None``.

    Returns
    -------
    dict
        ``t0, t1`` [s]; ``n`` reference epochs; ``rms_n_m, rms_e_m`` (Table III
        position columns) [m]; ``rms_vn_mps, rms_ve_mps`` (Table III velocity
        columns) [m/s]; ``rms_h_m`` horizontal RMS [m]; ``rms_v_m`` height RMS [m];
        ``max_h_m``; ``end_h_m`` horizontal error at the last epoch ``<= t1`` [m] and
        its time ``end_t_s``; ``distance_m`` travelled along the reference between the
        first and last epoch of the window; ``drift_pct = 100 end_h_m / distance_m``;
        ``rms_yaw_deg``; ``pred_fraction`` (share of epochs the estimate was in PRED).
    """
    t = err["t"]
    sel = (t >= t0 - T_TOL_S) & (t <= t1 + T_TOL_S) & np.isfinite(err["horiz_m"])
    n = int(sel.sum())
    out: dict[str, Any] = {"t0": float(t0), "t1": float(t1), "n": n}
    pos = err["pos_ned_m"][sel]
    horiz = err["horiz_m"][sel]
    out["rms_n_m"] = _f(rms(pos[:, 0]))
    out["rms_e_m"] = _f(rms(pos[:, 1]))
    out["rms_vn_mps"] = _rms_or_none(err, "vel_n_mps", sel, 0)
    out["rms_ve_mps"] = _rms_or_none(err, "vel_n_mps", sel, 1)
    out["rms_h_m"] = _f(rms(horiz))
    out["rms_v_m"] = _f(rms(err["h_m"][sel]))
    out["max_h_m"] = _f(_nanmax(horiz))
    if n:
        last = int(np.flatnonzero(sel)[-1])
        out["end_h_m"] = _f(err["horiz_m"][last])
        out["end_t_s"] = float(t[last])
    else:
        out["end_h_m"] = None
        out["end_t_s"] = None
    dist = _path_length(err["ref_lla"][sel]) if n else 0.0
    out["distance_m"] = float(dist) if n else None
    out["drift_pct"] = (
        _f(100.0 * out["end_h_m"] / dist) if out["end_h_m"] is not None and dist > 0.0 else None
    )
    out["rms_yaw_deg"] = (
        _f(np.degrees(rms(err["rpy_rad"][sel, 2]))) if "rpy_rad" in err and n else None
    )
    if "mode" in err and n:
        out["pred_fraction"] = float(np.mean(err["mode"][sel] == "PRED"))
    else:
        out["pred_fraction"] = None
    return out


def pooled_metrics(
    err: Mapping[str, np.ndarray], windows: Sequence[tuple[float, float]]
) -> dict[str, Any]:
    """All windows together: RMS over the union of their epochs (an epoch in two
    overlapping windows counts twice), the largest horizontal error, and the mean
    (and largest) end error and mean drift over the windows.

    Returns
    -------
    dict
        ``n_windows, n, rms_n_m, rms_e_m, rms_vn_mps, rms_ve_mps, rms_h_m, rms_v_m,
        max_h_m, end_h_m`` (mean over windows), ``end_h_max_m``, ``drift_pct``
        (mean over windows with a distance).
    """
    t = err["t"]
    idx_parts = [
        np.flatnonzero((t >= a - T_TOL_S) & (t <= b + T_TOL_S) & np.isfinite(err["horiz_m"]))
        for a, b in windows
    ]
    idx = np.concatenate(idx_parts) if idx_parts else np.zeros(0, dtype=np.intp)
    pos = err["pos_ned_m"][idx]
    horiz = err["horiz_m"][idx]
    out: dict[str, Any] = {"n_windows": len(windows), "n": int(idx.size)}
    out["rms_n_m"] = _f(rms(pos[:, 0]))
    out["rms_e_m"] = _f(rms(pos[:, 1]))
    out["rms_vn_mps"] = _rms_or_none(err, "vel_n_mps", idx, 0)
    out["rms_ve_mps"] = _rms_or_none(err, "vel_n_mps", idx, 1)
    out["rms_h_m"] = _f(rms(horiz))
    out["rms_v_m"] = _f(rms(err["h_m"][idx]))
    out["max_h_m"] = _f(_nanmax(horiz))
    per = [window_metrics(err, a, b) for a, b in windows]
    ends = np.array([w["end_h_m"] for w in per if w["end_h_m"] is not None], dtype=float)
    drifts = np.array([w["drift_pct"] for w in per if w["drift_pct"] is not None], dtype=float)
    out["end_h_m"] = _f(ends.mean()) if ends.size else None
    out["end_h_max_m"] = _f(ends.max()) if ends.size else None
    out["drift_pct"] = _f(drifts.mean()) if drifts.size else None
    return out


def run_metrics(
    err: Mapping[str, np.ndarray],
    windows: Sequence[tuple[float, float]] = (),
    exclude_windows: bool = False,
    nav_modes: Sequence[str] | None = NAV_MODES,
) -> dict[str, Any]:
    """Whole-run metrics over the reference epochs the estimate covers.

    Parameters
    ----------
    err : mapping
        :func:`errors_at_reference` output.
    windows : sequence of (t0, t1)
        Outage windows (used only with ``exclude_windows``).
    exclude_windows : bool
        Leave the epochs inside the windows out (the GPS-aided part only).
    nav_modes : sequence of str or None
        When the estimate has ``mode``, count only epochs in these regimes
        (default NAV and PRED: alignment excluded); ``None`` counts all.

    Returns
    -------
    dict
        :data:`RUN_METRICS`: ``rms_h_m`` horizontal, ``rms_v_m`` vertical [m];
        N/E RMS and max horizontal [m]; N/E/D velocity RMS [m/s]; roll, pitch,
        yaw RMS and max |yaw| error [deg] (yaw wrapped), ``None`` where unavailable.
    """
    t = err["t"]
    sel = np.isfinite(err["horiz_m"])
    if exclude_windows:
        for a, b in windows:
            sel &= ~((t >= a - T_TOL_S) & (t <= b + T_TOL_S))
    if nav_modes is not None and "mode" in err:
        sel &= np.isin(err["mode"], list(nav_modes))
    pos = err["pos_ned_m"][sel]
    horiz = err["horiz_m"][sel]
    out: dict[str, Any] = {"n": int(sel.sum())}
    out["rms_h_m"] = _f(rms(horiz))
    out["rms_v_m"] = _f(rms(err["h_m"][sel]))
    out["rms_n_m"] = _f(rms(pos[:, 0]))
    out["rms_e_m"] = _f(rms(pos[:, 1]))
    out["max_h_m"] = _f(_nanmax(horiz))
    for i, key in enumerate(("rms_vn_mps", "rms_ve_mps", "rms_vd_mps")):
        out[key] = _rms_or_none(err, "vel_n_mps", sel, i)
    if "rpy_rad" in err:
        a = np.degrees(err["rpy_rad"][sel])
        out["rms_roll_deg"] = _f(rms(a[:, 0]))
        out["rms_pitch_deg"] = _f(rms(a[:, 1]))
        out["rms_yaw_deg"] = _f(rms(a[:, 2]))
        out["max_yaw_deg"] = _f(_nanmax(np.abs(a[:, 2])))
    else:
        for key in ("rms_roll_deg", "rms_pitch_deg", "rms_yaw_deg", "max_yaw_deg"):
            out[key] = None
    return out


def evaluate(
    traj: Mapping[str, Any],
    ref: Mapping[str, Any],
    windows: Sequence[tuple[float, float]],
    exclude_windows: bool = False,
    nav_modes: Sequence[str] | None = NAV_MODES,
) -> dict[str, Any]:
    """Score a trajectory against a reference, per outage window, pooled and whole-run.

    Parameters
    ----------
    traj : mapping of arrays
        The estimate: ``t (N,)``, ``lat_rad``, ``lon_rad``, ``h_m`` (N,),
        ``vel_n_mps (N, 3)``, ``rpy_rad (N, 3)``, optional ``mode (N,)`` strings.
    ref : mapping of arrays
        The reference (truth, or the withheld GNSS epochs), same layout at its own
        times ``t (M,)``; ``vel_n_mps``/``rpy_rad`` optional. Only reference epochs
        the estimate covers are scored (no extrapolation).
    windows : sequence of (t0, t1)
        Outage windows [s], scored separately (inclusive bounds).
    exclude_windows : bool
        Whole-run metrics without the window epochs.
    nav_modes : sequence of str or None
        Regimes counted in the whole-run metrics (see :func:`run_metrics`).

    Returns
    -------
    dict
        JSON-able: ``{"windows": [window_metrics + {"index": i}, ...],
        "pooled": pooled_metrics, "whole": run_metrics, "dropped_epochs": int,
        "outside_epochs": int}``; undefined values are ``None``; ``dropped_epochs`` counts the
        reference epochs inside the estimate's span that no metric could use (a NaN component),
        ``outside_epochs`` those before the first or after the last estimate.

    Examples
    --------
    A constant 3 m north offset gives RMS N = 3 m and E = 0 m:

    >>> import numpy as np
    >>> from fusionkit.nav import earth
    >>> t = np.arange(0.0, 10.0)
    >>> lat = np.full(10, 0.7); lon = np.full(10, 0.3); h = np.zeros(10)
    >>> r_m, _ = earth.radii(0.7)
    >>> ref = {"t": t, "lat_rad": lat, "lon_rad": lon, "h_m": h}
    >>> est = {"t": t, "lat_rad": lat + 3.0 / r_m, "lon_rad": lon, "h_m": h}
    >>> w = evaluate(est, ref, [(2.0, 6.0)])["windows"][0]
    >>> round(w["rms_n_m"], 6), round(w["rms_e_m"], 6), w["n"]
    (3.0, 0.0, 5)
    """
    wins = [(float(a), float(b)) for a, b in windows]
    err = errors_at_reference(traj, ref)
    t_est = np.asarray(traj["t"], float)
    t_ref = np.asarray(ref["t"], float)
    inside = (
        (t_ref >= t_est[0]) & (t_ref <= t_est[-1]) if len(t_est) else np.zeros(len(t_ref), bool)
    )
    per = []
    for i, (a, b) in enumerate(wins):
        w = {"index": i}
        w.update(window_metrics(err, a, b))
        per.append(w)
    return {
        "windows": per,
        "pooled": pooled_metrics(err, wins),
        "whole": run_metrics(err, wins, exclude_windows=exclude_windows, nav_modes=nav_modes),
        # reference epochs inside the estimate's span with no finite error (a NaN on either
        # side): left out of every metric above, and told here (the run shows it as a warning);
        # the reference epochs before the first or after the last estimate are counted apart
        "dropped_epochs": int(np.count_nonzero(~np.isfinite(err["horiz_m"]) & inside)),
        "outside_epochs": int(np.count_nonzero(~inside)),
    }


# ----------------------------------------------------------------------------- consistency


def nees(err: Any, cov: Any) -> np.ndarray:
    """Normalised estimation error squared, ``e' P^-1 e`` per epoch.

    Parameters
    ----------
    err : array_like, shape (N, k)
        Estimation errors (``computed - true``).
    cov : array_like, shape (N, k, k)
        Their covariances (the filter's ``P`` block).

    Returns
    -------
    ndarray, shape (N,)
        NEES; chi-square with ``k`` degrees of freedom for a consistent filter.
    """
    e = np.asarray(err, dtype=np.float64)
    p = np.asarray(cov, dtype=np.float64)
    if e.ndim == 1:
        e = e[:, None]
        p = p.reshape(-1, 1, 1)
    x = np.linalg.solve(p, e[..., None])[..., 0]
    return np.einsum("ni,ni->n", e, x)


def nis(innov: Any, cov: Any) -> np.ndarray:
    """Normalised innovation squared, ``nu' S^-1 nu`` (eq. 12's Shock, with the inverse).

    Parameters
    ----------
    innov : array_like, shape (N, m)
        Innovations ``z - H x_minus``.
    cov : array_like, shape (N, m, m)
        Innovation covariances ``S = H P H' + R``.

    Returns
    -------
    ndarray, shape (N,)
    """
    return nees(innov, cov)


def chi2_band(dof: int, n_runs: int = 1, prob: float = 0.95) -> tuple[float, float]:
    """Two-sided ``prob`` band of the NEES averaged over ``n_runs`` Monte Carlo runs.

    The sum of ``n_runs`` independent chi-square(``dof``) values is
    chi-square(``n_runs dof``), so the average lies in
    ``[chi2.ppf((1-prob)/2, M k) / M, chi2.ppf((1+prob)/2, M k) / M]``.

    Parameters
    ----------
    dof : int
        Dimension ``k`` of the error vector.
    n_runs : int
        Number of runs ``M`` (seeds) averaged.
    prob : float
        Band probability.

    Returns
    -------
    (lo, hi) : tuple of float
    """
    from scipy.stats import chi2

    m = int(n_runs)
    k = int(dof)
    lo = float(chi2.ppf(0.5 * (1.0 - prob), m * k) / m)
    hi = float(chi2.ppf(0.5 * (1.0 + prob), m * k) / m)
    return lo, hi


def nees_consistency(nees_runs: Any, dof: int, prob: float = 0.95) -> dict[str, Any]:
    """Average NEES over runs and the share of epochs inside the chi-square band.

    Parameters
    ----------
    nees_runs : array_like, shape (M, N)
        NEES of ``M`` runs (seeds) at the same ``N`` epochs.
    dof : int
        Error dimension ``k``.
    prob : float
        Band probability.

    Returns
    -------
    dict
        ``anees`` (N,) list, ``mean`` (over epochs), ``lo``/``hi`` band,
        ``inside_fraction`` (expected about ``prob`` when consistent).
    """
    a = np.atleast_2d(np.asarray(nees_runs, dtype=np.float64))
    m = a.shape[0]
    avg = a.mean(axis=0)
    lo, hi = chi2_band(dof, m, prob)
    return {
        "anees": avg.tolist(),
        "mean": float(avg.mean()),
        "lo": lo,
        "hi": hi,
        "inside_fraction": float(np.mean((avg >= lo) & (avg <= hi))),
        "n_runs": m,
        "dof": int(dof),
    }
