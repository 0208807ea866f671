"""Filter consistency that can fail: NEES bands sized by the effective number of samples.

The NEES of one epoch, ``e^T P^-1 e`` (here with the diagonal of ``P``: ``sum_i (e_i/sigma_i)^2``
over the three axes of position, velocity or attitude), has expectation ``dof`` for a consistent
filter, but the epochs of one run are strongly correlated: a mean over thousands of epochs is
worth far fewer independent draws. This module sizes the band of the mean by the *effective*
number of independent samples,

    n_eff = n / tau,    tau = 1 + 2 sum_k rho_k       (integrated autocorrelation time)

with ``rho_k`` the autocorrelation of the NEES series at lag ``k`` (pooled over the contiguous
segments of every run; the sum stops at Sokal's automatic window, the first lag ``M`` with
``M >= 5 tau(M)``), and uses the chi-square band of a mean of ``n_eff`` draws,
``[chi2(a/2, dof n_eff), chi2(1-a/2, dof n_eff)] / n_eff``. With ``n_eff`` = the number of epochs
this is Bar-Shalom's band for independent samples; with strongly correlated epochs it widens to
what the data can support, so it is narrow enough to fail a filter whose covariance is off by a
factor of a few, and wide enough not to fail a consistent one.

It also gives the per-epoch inside fraction: the share of epochs whose NEES lies inside the
two-sided ``prob`` band of chi-square with ``dof`` degrees of freedom (expected ``prob``).

Examples
--------
Independent draws: ``n_eff`` is close to ``n``.

>>> import numpy as np
>>> x = np.random.default_rng(0).chisquare(3, 4000)
>>> r = nees_check([x], 3)
>>> 3500 < r["n_eff"] <= 4000, r["inside"]
(True, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Sokal's window constant: the autocorrelation is summed up to the lag c * tau.
_SOKAL_C = 5.0

__all__ = ["integrated_autocorr_time", "effective_sample_size", "mean_band", "nees_check"]


def _segments(series: Sequence[np.ndarray]) -> list[np.ndarray]:
    out = []
    for s in series:
        a = np.asarray(s, dtype=np.float64).ravel()
        a = a[np.isfinite(a)]
        if a.size:
            out.append(a)
    return out


def integrated_autocorr_time(series: Sequence[np.ndarray], max_lag: int | None = None) -> float:
    """``tau = 1 + 2 sum_k rho_k`` of one or more segments of a stationary series.

    The autocorrelation is pooled over the segments (each centred on the pooled mean); the sum
    runs up to Sokal's automatic window, the first lag ``M >= 5 tau(M)``. Returns about 1 for
    white data and at least 1.

    >>> integrated_autocorr_time([np.random.default_rng(1).standard_normal(20000)]) < 1.1
    True
    """
    segs = _segments(series)
    if not segs:
        return 1.0
    allv = np.concatenate(segs)
    mu = float(np.mean(allv))
    var = float(np.mean((allv - mu) ** 2))
    if var <= 0.0:
        return 1.0
    longest = max(s.size for s in segs)
    kmax = longest - 1 if max_lag is None else min(max_lag, longest - 1)
    tau = 1.0
    for k in range(1, kmax + 1):
        num = 0.0
        cnt = 0
        for s in segs:
            if s.size > k:
                d = s - mu
                num += float(np.dot(d[:-k], d[k:]))
                cnt += s.size - k
        if cnt == 0:
            break
        tau += 2.0 * num / cnt / var
        if k >= _SOKAL_C * tau:  # Sokal's automatic window: stop once the lag is c * tau
            break
    return max(tau, 1.0)


def effective_sample_size(series: Sequence[np.ndarray]) -> float:
    """``n / tau`` over all segments, at least the number of segments, at most ``n``."""
    segs = _segments(series)
    n = sum(s.size for s in segs)
    if not n:
        return 0.0
    return float(min(n, max(len(segs), n / integrated_autocorr_time(segs))))


def mean_band(dof: int, n_eff: float, prob: float = 0.95) -> tuple[float, float]:
    """Two-sided ``prob`` band of the mean of ``n_eff`` independent chi-square(dof) draws.

    >>> lo, hi = mean_band(3, 1.0)
    >>> round(lo, 3), round(hi, 3)
    (0.216, 9.348)
    """
    from scipy.stats import chi2

    a = (1.0 - prob) / 2.0
    k = dof * max(n_eff, 1e-9)
    return float(chi2.ppf(a, k) / n_eff), float(chi2.ppf(1.0 - a, k) / n_eff)


def nees_check(series: Sequence[np.ndarray], dof: int, prob: float = 0.95) -> dict[str, Any]:
    """Test the mean NEES of some segments (runs, outages) against its effective-sample band.

    Parameters
    ----------
    series : sequence of arrays
        NEES per epoch, one array per independent segment (a run, or a run's outage).
    dof : int
        Degrees of freedom of one epoch's NEES (3 for a position, velocity or attitude).
    prob : float
        Two-sided probability of the band.

    Returns
    -------
    dict
        ``n`` (epochs), ``segments``, ``tau``, ``n_eff``, ``mean``, ``band`` (lo, hi),
        ``inside`` (the mean within the band), ``ratio`` (mean / dof: > 1 over-confident),
        ``inside_fraction`` (epochs within the per-epoch chi-square ``prob`` band) and
        ``inside_fraction_band`` (its binomial ``prob`` band with ``n_eff`` trials).
    """
    from scipy.stats import chi2, norm

    segs = _segments(series)
    n = int(sum(s.size for s in segs))
    if not n:
        return {"n": 0, "segments": 0, "inside": False, "mean": None}
    allv = np.concatenate(segs)
    tau = integrated_autocorr_time(segs)
    n_eff = effective_sample_size(segs)
    mean = float(np.mean(allv))
    lo, hi = mean_band(dof, n_eff, prob)
    a = (1.0 - prob) / 2.0
    e_lo, e_hi = float(chi2.ppf(a, dof)), float(chi2.ppf(1.0 - a, dof))
    frac = float(np.mean((allv >= e_lo) & (allv <= e_hi)))
    half = float(norm.ppf(1.0 - a)) * math.sqrt(prob * (1.0 - prob) / n_eff)
    return {
        "n": n,
        "segments": len(segs),
        "tau": tau,
        "n_eff": n_eff,
        "mean": mean,
        "band": (lo, hi),
        "inside": bool(lo <= mean <= hi),
        "ratio": mean / dof,
        "inside_fraction": frac,
        "inside_fraction_band": (max(0.0, prob - half), min(1.0, prob + half)),
    }


def _read_csv(path: Any) -> tuple[list[str], np.ndarray, np.ndarray | None]:
    with open(path) as fh:
        names = fh.readline().strip().split(",")
    has_mode = names[-1] == "mode"
    cols = range(len(names) - 1) if has_mode else range(len(names))
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=cols, ndmin=2)
    mode = (
        np.loadtxt(path, delimiter=",", skiprows=1, usecols=[len(names) - 1], dtype=str, ndmin=1)
        if has_mode
        else None
    )
    return names, data, mode


def run_nees(run_dir: Any, reference: Any) -> dict[str, dict[str, list[np.ndarray]]]:
    """NEES per filter epoch of a run directory against a reference, by mode and quantity.

    Parameters
    ----------
    run_dir : path
        A run directory with full-rate ``trajectory.csv`` and ``states.csv``.
    reference : StreamData
        The truth (``lat_rad``, ``lon_rad``, ``h_m``, ``vel_n_mps``, ``rpy_rad`` at the IMU sample
        times), e.g. ``simulate_from_config(...).reference``.

    Returns
    -------
    dict
        ``{"NAV"|"PRED": {"pos"|"vel"|"att": [segment arrays]}}``: one array per contiguous
        stretch of that mode (the corrected state at each epoch: the trajectory row right after
        it, scored with the epoch's sigmas).
    """
    from pathlib import Path

    from fusionkit.nav import earth
    from fusionkit.nav.attitude import dcm_from_euler, rotvec_from_dcm

    run_dir = Path(run_dir)
    tnames, tr, mode = _read_csv(run_dir / "trajectory.csv")
    snames, st, _ = _read_csv(run_dir / "states.csv")
    tcol = {n: i for i, n in enumerate(tnames)}
    scol = {n: i for i, n in enumerate(snames)}
    t_tr = tr[:, tcol["t"]]
    t_st = st[:, scol["t"]]
    last = np.r_[t_st[1:] != t_st[:-1], True]  # the final state of each epoch time
    st = st[last]
    t_st = t_st[last]
    row = np.searchsorted(t_tr, t_st + 1e-4, side="right")
    keep = row < t_tr.size
    row, st, t_st = row[keep], st[keep], t_st[keep]
    assert mode is not None
    m = mode[row]
    ref = reference.columns
    k = np.clip(np.searchsorted(reference.t, t_tr[row] - 1e-7), 0, len(reference.t) - 1)
    lat = np.radians(tr[row, tcol["lat_deg"]])
    lon = np.radians(tr[row, tcol["lon_deg"]])
    h = tr[row, tcol["h_m"]]
    ned = earth.lla_to_ned(lat, lon, h, ref["lat_rad"][k], ref["lon_rad"][k], ref["h_m"][k])
    r_m, r_p = earth.radii(lat)
    s_pos = np.column_stack(
        [
            st[:, scol["sigma_dlat"]] * (r_m + h),
            st[:, scol["sigma_dlon"]] * (r_p + h) * np.cos(lat),
            st[:, scol["sigma_dh"]],
        ]
    )
    vel = tr[row][:, [tcol["vn_mps"], tcol["ve_mps"], tcol["vd_mps"]]]
    e_vel = vel - ref["vel_n_mps"][k]
    s_vel = st[:, [scol["sigma_dVn"], scol["sigma_dVe"], scol["sigma_dVd"]]]
    rpy = np.radians(tr[row][:, [tcol["roll_deg"], tcol["pitch_deg"], tcol["yaw_deg"]]])
    c_est = dcm_from_euler(rpy)
    c_true = dcm_from_euler(ref["rpy_rad"][k])
    e_att = np.asarray(rotvec_from_dcm(np.einsum("nij,nkj->nik", c_true, c_est)))
    s_att = st[:, [scol["sigma_phiN"], scol["sigma_phiE"], scol["sigma_phiD"]]]
    q = {
        "pos": np.sum((ned / s_pos) ** 2, axis=1),
        "vel": np.sum((e_vel / s_vel) ** 2, axis=1),
        "att": np.sum((e_att / s_att) ** 2, axis=1),
    }
    out: dict[str, dict[str, list[np.ndarray]]] = {}
    change = np.flatnonzero(m[1:] != m[:-1]) + 1
    starts = np.r_[0, change]
    ends = np.r_[change, m.size]
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        md = str(m[a])
        if md not in ("NAV", "PRED"):
            continue
        for name, v in q.items():
            out.setdefault(md, {}).setdefault(name, []).append(v[a:b])
    return out
