"""When the filter runs: the aiding epochs of every update source, merged in time order.

GNSS epochs inside an outage window are *withheld*: they stay in the schedule (they make
the regime PRED and count in the report) but never reach their source, whose stream was
bound without them.
"""

from __future__ import annotations

import numpy as np

from fusionkit.engine.regimes import MODES, T_TOL
from fusionkit.plugin import AidingSource

__all__ = ["EpochScheduler", "median_interval"]

_CHUNK = 4096  # epochs turned into Python scalars at a time


class EpochScheduler:
    """The merged epochs of the update sources and a cursor through them.

    Parameters
    ----------
    sources : the update-role sources with epochs, ``[(key, source), ...]`` (bound already)
    withheld : per index into ``sources``, the times [s] of its withheld epochs
    prop_dt : the longest filter step without an aiding epoch [s] (``1 / filter.propagation_hz``)
    """

    def __init__(
        self,
        sources: list[tuple[str, AidingSource]],
        withheld: dict[int, np.ndarray],
        prop_dt: float,
    ):
        self.sources = sources
        self.is_gnss = [bool(src.gnss) for _, src in sources]
        self.modes = [src.active_modes for _, src in sources]
        self.prop_dt = prop_dt
        ev_t, ev_s, ev_k, ev_w = [np.zeros(0)], [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0, bool)]
        for i, (_key, src) in enumerate(sources):
            for t, held in ((np.asarray(src.epochs(), float), False), (withheld.get(i, np.zeros(0)), True)):
                ev_t.append(t)
                ev_s.append(np.full(len(t), i))
                ev_k.append(np.arange(len(t)) if not held else np.full(len(t), -1))
                ev_w.append(np.full(len(t), held))
        t = np.concatenate(ev_t)
        order = np.argsort(t, kind="stable")
        # the merged epochs as arrays (a 24 h drive with a 10 Hz magnetometer has ~10^6 of them);
        # the cursor reads them as Python scalars, one chunk at a time (no numpy scalars per epoch)
        self._t_all = t[order]
        self._s_all = np.concatenate(ev_s)[order]
        self._k_all = np.concatenate(ev_k)[order]
        self._w_all = np.concatenate(ev_w)[order]
        self._n = len(self._t_all)
        self._c0 = 0
        self._ct: list[float] = []
        self._cr: list[tuple[int, int, float, bool]] = []
        self.ptr = 0

    def _chunk(self, p: int) -> int:
        """Make the chunk holding epoch ``p`` current; returns ``p``'s index in it."""
        i = p - self._c0
        if 0 <= i < len(self._ct):
            return i
        self._c0 = c0 = p - p % _CHUNK
        sl = slice(c0, c0 + _CHUNK)
        self._ct = self._t_all[sl].tolist()
        self._cr = list(
            zip(self._s_all[sl].tolist(), self._k_all[sl].tolist(), self._ct, self._w_all[sl].tolist())
        )
        return p - c0

    def skip_until(self, t: float) -> int:
        """Skip the epochs before ``t`` (inside COARSE: they measure no state of the filter);
        returns how many lie before it."""
        n_before = int(np.searchsorted(self._t_all, t - T_TOL, side="left"))
        self.ptr = max(self.ptr, n_before)
        return n_before

    def next_time(self, t_last: float, mode: int) -> float:
        """The next aiding epoch, or a grid epoch where aiding leaves a gap longer than 1.5 prop_dt.

        Epochs of a source that is not active in the current regime are skipped here, so
        they cost no epoch (a magnetometer used only in FINE, say)."""
        t_grid = t_last + self.prop_dt
        name = MODES[mode]
        n = self._n
        while self.ptr < n:
            i = self._chunk(self.ptr)  # (first: it may replace the chunk)
            active = self.modes[self._cr[i][0]]
            if active is None or name in active:
                break
            self.ptr += 1
        if self.ptr < n:
            i = self._chunk(self.ptr)
            t_ev = self._ct[i]
            return t_ev if t_ev <= t_last + 1.5 * self.prop_dt else t_grid
        return t_grid

    def pop_due(self, t_epoch: float) -> tuple[int, int, float, bool] | None:
        """The next epoch at or before ``t_epoch``: ``(source index, k, time, withheld)``, or None."""
        p = self.ptr
        if p < self._n:
            i = self._chunk(p)
            if self._ct[i] <= t_epoch + T_TOL:
                self.ptr = p + 1
                return self._cr[i]
        return None


def median_interval(t: np.ndarray) -> float:
    """Median spacing of ``t`` [s]; 1 s for fewer than two samples."""
    return float(np.median(np.diff(t))) if len(t) > 1 else 1.0

