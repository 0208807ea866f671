"""Helpers the builtin aiding sources share: error-state indices by name, binning, counting."""

from __future__ import annotations

import numpy as np

from fusionkit.plugin import NAV_STATE_NAMES, ErrorModel

__all__ = ["NavIndex", "skew", "bins", "bin_mean", "count"]


class NavIndex:
    """Indices of :data:`~fusionkit.plugin.NAV_STATE_NAMES` in an error model's state vector,
    looked up once per model (any error model that names these states works)."""

    def __init__(self) -> None:
        self._model: ErrorModel | None = None
        self._idx = np.zeros(0, dtype=np.int64)

    def __call__(self, model: ErrorModel) -> np.ndarray:
        if model is not self._model:
            self._idx = np.array([model.index(n) for n in NAV_STATE_NAMES], dtype=np.int64)
            self._model = model
        return self._idx


def skew(v: np.ndarray) -> np.ndarray:
    """``[v x]`` (3, 3)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def bins(t: np.ndarray, rate_hz: float) -> tuple[int, int, float]:
    """Thinning a stream sampled at ``t`` to ``rate_hz``: samples per bin ``k``, the number of
    samples in whole bins, and the median sample interval [s]."""
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(1.0 / (rate_hz * dt))))
    return k, (len(t) // k) * k, dt


def bin_mean(x: np.ndarray, k: int, n: int) -> np.ndarray:
    """Mean of each bin of ``k`` consecutive rows of ``x[:n]`` (leading axis)."""
    return x[:n].reshape(-1, k, *x.shape[1:]).mean(axis=1)


def count(counts: dict[str, int], key: str) -> None:
    counts[key] = counts.get(key, 0) + 1
