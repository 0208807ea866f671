"""Allan deviation of static IMU data and the noise figures read off it (the paper's Fig. 6).

The overlapping Allan deviation of a rate signal ``y`` sampled every ``tau0``::

    theta_k = tau0 * sum_{i < k} y_i
    sigma^2(tau) = sum_k (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2 / (2 tau^2 (N - 2m + 1)),
    tau = m tau0

is computed with one cumulative sum and one vectorised pass per cluster size.
Read-offs (IEEE Std 952 / 1293 conventions):

* white noise ``N`` (ARW, VRW): the -1/2 slope, ``sigma(tau) = N / sqrt(tau)``, i.e. the
  value of that line at ``tau = 1 s``;
* bias instability ``B``: the flat minimum, ``sigma_min / 0.664``;
* rate random walk ``K``: the +1/2 slope, ``sigma(tau) = K sqrt(tau / 3)``, i.e. its value
  at ``tau = 3 s``;
* a first-order Gauss-Markov drift with the same minimum (the ``gyro_gm_*`` fields):
  its Allan deviation peaks at ``0.618 A`` near ``tau = 1.89 T``.

Results are given in the units of the :class:`fusionkit.nav.sensors.ImuSpec` fields, so
``fusionkit allan imu.csv --json`` prints a ``spec`` block to paste under ``sensors.imu``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.constants import G0
from fusionkit.errors import InputError

__all__ = [
    "allan_deviation",
    "cluster_sizes",
    "NoiseReadout",
    "read_off",
    "analyse_imu",
    "load_imu",
    "cmd_allan",
]

_DEG = math.pi / 180.0
_G0 = G0


def cluster_sizes(n: int, per_decade: int = 10) -> np.ndarray:
    """Log-spaced cluster sizes ``m`` from 1 to ``(n - 1) // 2`` (unique integers)."""
    m_max = max((n - 1) // 2, 1)
    k = int(math.floor(math.log10(m_max) * per_decade)) + 1
    m = np.unique(np.round(np.logspace(0.0, math.log10(m_max), max(k, 1))).astype(np.int64))
    return m[(m >= 1) & (m <= m_max)]


def allan_deviation(
    y: np.ndarray, tau0: float, m: np.ndarray | None = None, per_decade: int = 10
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Overlapping Allan deviation.

    Parameters
    ----------
    y : ndarray, shape (N,) or (N, k)
        Rate samples (averages over each interval), k channels.
    tau0 : float
        Sample interval [s].
    m : ndarray of int, optional
        Cluster sizes; default :func:`cluster_sizes`.
    per_decade : int
        Points per decade of ``tau`` for the default sizes.

    Returns
    -------
    tau : ndarray (M,)      averaging times [s]
    adev : ndarray (M,) or (M, k)   Allan deviation, units of ``y``
    n_clusters : ndarray (M,)  independent (non-overlapping) clusters ``N // m`` behind each
        point: its relative uncertainty is roughly ``1 / sqrt(2 (n_clusters - 1))``
    """
    x = np.asarray(y, dtype=np.float64)
    one = x.ndim == 1
    if one:
        x = x[:, None]
    n = x.shape[0]
    if n < 3:
        raise InputError(f"allan_deviation: {n} samples, expected at least 3")
    if m is None:
        m = cluster_sizes(n, per_decade)
    x = x - x.mean(axis=0)
    theta = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)]) * tau0
    out = np.empty((m.shape[0], x.shape[1]))
    terms = np.empty(m.shape[0], dtype=np.int64)
    for i, mi in enumerate(m):
        mi = int(mi)
        d = theta[2 * mi :] - 2.0 * theta[mi:-mi] + theta[: -2 * mi]
        cnt = d.shape[0]
        tau = mi * tau0
        out[i] = np.sqrt(np.einsum("ij,ij->j", d, d) / (2.0 * tau * tau * cnt))
        terms[i] = n // mi
    tau_arr = m * tau0
    return tau_arr, (out[:, 0] if one else out), terms


@dataclass
class NoiseReadout:
    """Noise figures of one channel (SI: rate units of the input).

    Attributes
    ----------
    white : float | None      N [unit * sqrt(s)] (the -1/2 line at tau = 1 s)
    bias_instability : float | None   B = sigma_min / 0.664 [unit]
    tau_min_s : float         tau of the minimum [s]
    min_is_interior : bool    False when sigma still falls at the longest tau (B: an upper bound)
    rrw : float | None        K [unit / sqrt(s)] (the +1/2 line at tau = 3 s)
    sigma_min : float         the minimum Allan deviation [unit]
    """

    white: float | None
    bias_instability: float | None
    tau_min_s: float
    min_is_interior: bool
    rrw: float | None
    sigma_min: float


def _slopes(tau: np.ndarray, s: np.ndarray, half: int = 2) -> np.ndarray:
    lt, ls = np.log10(tau), np.log10(np.maximum(s, 1e-300))
    out = np.full(tau.shape[0], np.nan)
    for i in range(tau.shape[0]):
        lo, hi = max(0, i - half), min(tau.shape[0], i + half + 1)
        if hi - lo >= 2:
            out[i] = np.polyfit(lt[lo:hi], ls[lo:hi], 1)[0]
    return out


def read_off(
    tau: np.ndarray,
    adev: np.ndarray,
    n_clusters: np.ndarray,
    min_clusters: int = 9,
    tol: float = 0.15,
) -> NoiseReadout:
    """Read the white noise, bias instability and rate random walk off one Allan curve.

    Points backed by fewer than ``min_clusters`` independent clusters are ignored (their
    scatter is large). ``tol`` is the accepted slope error around -1/2 and +1/2.
    """
    ok = n_clusters >= min_clusters
    if np.count_nonzero(ok) < 3:
        ok = np.ones_like(ok)
    t, s = tau[ok], adev[ok]
    slope = _slopes(t, s)
    i_min = int(np.argmin(s))
    white = None
    sel = (np.abs(slope + 0.5) < tol) & (np.arange(t.shape[0]) <= i_min)
    if np.any(sel):
        white = float(np.median(s[sel] * np.sqrt(t[sel])))
    rrw = None
    sel = (np.abs(slope - 0.5) < tol) & (np.arange(t.shape[0]) >= i_min)
    if np.any(sel):
        rrw = float(np.median(s[sel] * np.sqrt(3.0 / t[sel])))
    interior = 0 < i_min < t.shape[0] - 1
    return NoiseReadout(
        white, float(s[i_min] / 0.664), float(t[i_min]), bool(interior), rrw, float(s[i_min])
    )


def load_imu(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a native ``imu.csv`` (header line): ``(t (N,), gyro (N, 3), acc (N, 3))``."""
    from fusionkit.io.csvio import read_header, read_numeric_csv

    header = read_header(path, expected="the imu.csv header t,gx_radps,...")
    want = ["t", "gx_radps", "gy_radps", "gz_radps", "ax_mps2", "ay_mps2", "az_mps2"]
    if header[:7] != want:
        raise InputError(f"{path}:1: header {','.join(header)!r}, expected {','.join(want)}")
    data, _ = read_numeric_csv(
        path, len(header), skip_header=1, usecols=list(range(7)), names=header, time_col=0
    )
    if data.shape[0] < 10:
        raise InputError(
            f"{path}: {data.shape[0]} samples, expected at least 10 for an Allan analysis"
        )
    return data[:, 0], data[:, 1:4], data[:, 4:7]


def _conv(v: float | None, k: float) -> float | None:
    return None if v is None else v * k


def analyse_imu(
    t: np.ndarray, gyro: np.ndarray, acc: np.ndarray, per_decade: int = 10
) -> dict[str, Any]:
    """Allan curves and read-offs of a static recording, in datasheet units.

    Returns a JSON-able dict: ``rate_hz``, ``duration_s``, per sensor and axis the curve
    (``tau_s``, ``adev``: rad/s or m/s^2) and the read-offs, and ``spec``: the
    :class:`~fusionkit.nav.sensors.ImuSpec` fields (lists per axis; ``null`` = not seen).
    """
    dt = np.diff(t)
    tau0 = float(np.median(dt))
    if not np.all(np.abs(dt - tau0) <= 1e-3 * tau0 + 1e-9):
        gaps = int(np.count_nonzero(np.abs(dt - tau0) > 1e-3 * tau0 + 1e-9))
        raise InputError(f"allan: {gaps} irregular sample intervals, expected a uniform rate")
    out: dict[str, Any] = {
        "rate_hz": 1.0 / tau0,
        "duration_s": float(t[-1] - t[0] + tau0),
        "samples": int(t.shape[0]),
    }
    spec: dict[str, list[float | None]] = {
        k: []
        for k in (
            "arw_deg_per_sqrt_h",
            "gyro_bias_instability_deg_per_h",
            "gyro_rw_deg_per_h_per_sqrt_h",
            "gyro_gm_std_deg_per_h",
            "gyro_gm_corr_time_s",
            "vrw_mps_per_sqrt_h",
            "acc_bias_instability_mg",
            "acc_rw_mg_per_sqrt_h",
        )
    }
    for name, data in (("gyro", gyro), ("acc", acc)):
        tau, adev, terms = allan_deviation(data, tau0, per_decade=per_decade)
        axes = {}
        for i, ax in enumerate("xyz"):
            r = read_off(tau, adev[:, i], terms)
            if name == "gyro":
                f = {
                    "arw_deg_per_sqrt_h": _conv(r.white, 60.0 / _DEG),
                    "bias_instability_deg_per_h": _conv(r.bias_instability, 3600.0 / _DEG),
                    "rrw_deg_per_h_per_sqrt_h": _conv(r.rrw, 3600.0 * 60.0 / _DEG),
                }
                spec["arw_deg_per_sqrt_h"].append(f["arw_deg_per_sqrt_h"])
                spec["gyro_bias_instability_deg_per_h"].append(f["bias_instability_deg_per_h"])
                spec["gyro_rw_deg_per_h_per_sqrt_h"].append(f["rrw_deg_per_h_per_sqrt_h"])
                gm_ok = r.min_is_interior
                spec["gyro_gm_std_deg_per_h"].append(
                    r.sigma_min / 0.618 * 3600.0 / _DEG if gm_ok else None
                )
                spec["gyro_gm_corr_time_s"].append(r.tau_min_s / 1.89 if gm_ok else None)
            else:
                f = {
                    "vrw_mps_per_sqrt_h": _conv(r.white, 60.0),
                    "bias_instability_mg": _conv(r.bias_instability, 1000.0 / _G0),
                    "rw_mg_per_sqrt_h": _conv(r.rrw, 1000.0 / _G0 * 60.0),
                }
                spec["vrw_mps_per_sqrt_h"].append(f["vrw_mps_per_sqrt_h"])
                spec["acc_bias_instability_mg"].append(f["bias_instability_mg"])
                spec["acc_rw_mg_per_sqrt_h"].append(f["rw_mg_per_sqrt_h"])
            f.update(
                {
                    "tau_min_s": r.tau_min_s,
                    "min_is_interior": r.min_is_interior,
                    "sigma_min": r.sigma_min,
                }
            )
            axes[ax] = f
        out[name] = {
            "tau_s": tau.tolist(),
            "adev": adev.tolist(),
            "n_clusters": terms.tolist(),
            "axes": axes,
        }
    out["spec"] = spec
    return out


def _fmt(v: float | None, w: int = 11) -> str:
    return f"{'-':>{w}}" if v is None else f"{v:{w}.4g}"


def _plot(res: dict[str, Any], path: Path, title: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("allan --plot needs matplotlib: pip install fusionkit[plot]") from None
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5))
    for axp, name, unit, k in (
        (axs[0], "gyro", "deg/h", 3600.0 / _DEG),
        (axs[1], "acc", "mg", 1000.0 / _G0),
    ):
        tau = np.asarray(res[name]["tau_s"])
        adev = np.asarray(res[name]["adev"])
        for i, ax in enumerate("xyz"):
            axp.loglog(tau, adev[:, i] * k, label=ax)
        axp.set_xlabel("tau [s]")
        axp.set_ylabel(f"Allan deviation [{unit}]")
        axp.set_title(f"{name}")
        axp.grid(True, which="both", alpha=0.3)
        axp.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cmd_allan(path: Path, json_out: bool, plot: Path | None) -> int:
    """``fusionkit allan FILE [--json] [--plot PNG]``: Allan analysis of a static ``imu.csv``.

    Prints a table of the read-offs (or, with ``json_out``, the whole analysis as JSON)
    and returns the exit code.
    """
    path = Path(path)
    t, gyro, acc = load_imu(path)
    res = analyse_imu(t, gyro, acc)
    res["file"] = str(path)
    if plot is not None:
        _plot(res, Path(plot), path.name)
    if json_out:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{path}: {res['samples']} samples at {res['rate_hz']:.6g} Hz, {res['duration_s']:.1f} s")
    print(f"{'':6}{'ARW':>11}{'bias inst.':>11}{'RRW':>11}{'tau_min':>11}")
    print(f"{'gyro':6}{'deg/rt-h':>11}{'deg/h':>11}{'deg/h/rt-h':>11}{'s':>11}")
    for ax, f in res["gyro"]["axes"].items():
        bi = f["bias_instability_deg_per_h"]
        mark = "" if f["min_is_interior"] else " (upper bound: no minimum yet)"
        print(
            f"  {ax:4}{_fmt(f['arw_deg_per_sqrt_h'])}{_fmt(bi)}"
            f"{_fmt(f['rrw_deg_per_h_per_sqrt_h'])}"
            f"{_fmt(f['tau_min_s'])}{mark}"
        )
    print(f"{'acc':6}{'m/s/rt-h':>11}{'mg':>11}{'mg/rt-h':>11}{'s':>11}")
    for ax, f in res["acc"]["axes"].items():
        mark = "" if f["min_is_interior"] else " (upper bound: no minimum yet)"
        print(
            f"  {ax:4}{_fmt(f['vrw_mps_per_sqrt_h'])}{_fmt(f['bias_instability_mg'])}"
            f"{_fmt(f['rw_mg_per_sqrt_h'])}{_fmt(f['tau_min_s'])}{mark}"
        )
    if plot is not None:
        print(f"plot: {plot}")
    return 0
