"""Benchmarks of the hot kernels (wired into ``fusionkit bench`` by :mod:`fusionkit.cli.bench`)."""

from __future__ import annotations

import resource
import time
from typing import Any

import numpy as np

__all__ = ["bench_mechanization"]


def bench_mechanization(
    n_samples: int = 2_000_000, block: int = 100, repeat: int = 3
) -> dict[str, Any]:
    """Time :func:`fusionkit.nav.strapdown.propagate` on a synthetic 100 Hz drive.

    Two figures, best of ``repeat`` runs each, compilation excluded (a warm-up call
    compiles or loads the cached kernel first):

    - one big call over all ``n_samples`` samples into a preallocated (and already
      touched) ``(n_samples, 10)`` output;
    - navigator-like use: consecutive calls of ``block`` samples each, carrying the
      state, into one reused ``(block, 10)`` output.

    Default configuration (4-sample coning, low-rate ratio 4, free height). On the
    plain-Python path (``FUSIONKIT_JIT=0``) the drive is cut to 20 000 samples and one
    run, since each sample costs ~10 us there.

    Parameters
    ----------
    n_samples : int
        IMU samples in the drive.
    block : int
        Samples per call in the block figure.
    repeat : int
        Runs per figure; the fastest counts.

    Returns
    -------
    dict
        ``path`` ("numba"/"numpy"), ``n_samples``, ``samples_per_s`` (big call),
        ``wall_s``, ``block``, ``samples_per_s_blocks``, ``us_per_call_blocks``,
        ``compile_s`` (first call, including compilation or cache load) and
        ``peak_rss_mb`` (``getrusage`` maximum resident set of this process).
    """
    from fusionkit._jit import path_name
    from fusionkit.nav import earth, strapdown

    path = path_name()
    if path == "numpy":
        n_samples = min(n_samples, 20_000)
        repeat = 1
    n = int(n_samples)
    block = max(1, int(block))
    rng = np.random.default_rng(0)
    hs = 0.01
    lat = np.radians(45.0)
    # A gently manoeuvring vehicle: yaw rate and accelerations as smooth random walks,
    # plus vibration-sized noise, on top of Earth rate and gravity.
    dt = np.full(n, hs)
    dth = np.empty((n, 3))
    dvb = np.empty((n, 3))
    chunk = 1 << 18
    w_ie = earth.omega_ie_n(lat)
    g = earth.gravity(lat, 0.0)
    for i in range(0, n, chunk):
        k = min(chunk, n - i)
        dth[i : i + k] = (w_ie + rng.normal(0.0, 0.01, (k, 3)) + [0.0, 0.0, 0.05]) * hs
        dvb[i : i + k] = (rng.normal(0.0, 0.2, (k, 3)) + [0.5, 0.0, -g]) * hs
    nav0 = np.array([lat, 0.35, 100.0, 10.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    cfg = strapdown.StrapdownConfig()

    t0 = time.perf_counter()
    strapdown.propagate(nav0, dt[:16], dth[:16], dvb[:16], cfg=cfg)
    compile_s = time.perf_counter() - t0

    out = np.zeros((n, 10))  # touched: page faults are not the kernel's
    best = np.inf
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        strapdown.propagate(nav0, dt, dth, dvb, out=out, cfg=cfg)
        best = min(best, time.perf_counter() - t0)

    out_b = np.zeros((block, 10))
    best_b = np.inf
    n_calls = 0
    for _ in range(max(1, repeat)):
        nav = nav0
        carry = strapdown.new_carry()
        n_calls = 0
        t0 = time.perf_counter()
        for i in range(0, n - block + 1, block):
            nav, carry = strapdown.propagate(
                nav, dt[i : i + block], dth[i : i + block], dvb[i : i + block], out_b, carry, cfg
            )
            n_calls += 1
        best_b = min(best_b, time.perf_counter() - t0)
    n_b = n_calls * block
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "path": path,
        "n_samples": n,
        "samples_per_s": round(n / best),
        "wall_s": round(best, 4),
        "block": block,
        "samples_per_s_blocks": round(n_b / best_b) if n_b else 0,
        "us_per_call_blocks": round(best_b / max(n_calls, 1) * 1e6, 2),
        "compile_s": round(compile_s, 3),
        "peak_rss_mb": round(rss, 1),
    }
