"""Smoothing after the forward pass: the epoch history on disk, the smoother, the smoothed outputs.

With ``pipeline.smoother`` set, the forward pass records at every filter epoch what a smoother
needs (:class:`EpochStore`, a :class:`~fusionkit.plugin.FilterHistory` on disk, written in blocks)
and every trajectory row it produced (the nominal, before thinning). After the pass, the smoother
plugin reads the history backwards and yields smoothed error states; :class:`SmoothingRun` writes
them to a results file, applies them to the stored rows (interpolated between epochs) and writes
``trajectory_smoothed.csv`` and ``states_smoothed.csv`` through the forward writers' own code, so
that both files have exactly the rows of their forward twins. Memory stays constant: the history,
the rows and the results live in the store directory, read and written in blocks.

The forward pass is not changed: the navigator calls :meth:`EpochStore.updated` and
:meth:`EpochStore.finished` once each per epoch, and they only copy. See ``docs/smoother.md``.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit._jit import njit
from fusionkit._jit.kalman import correct_nav
from fusionkit.engine.recorder import TrajectoryWriter
from fusionkit.errors import PluginError
from fusionkit.plugin import NAV_STATE_NAMES, FilterEpochs, FilterHistory, Smoother

__all__ = ["EpochStore", "SmoothingRun", "correct_rows"]

#: Epochs buffered in memory before a block is appended to the store.
BLOCK_EPOCHS = 1024
#: Trajectory rows per block of the output pass.
BLOCK_ROWS = 1 << 16


class EpochStore(FilterHistory):
    """The forward pass's epoch history in block files (float64, fixed-width records).

    ``epochs.f64``: per epoch ``t, linked, extra, x_post (n), x_final (n), phi (n*n), qd (upper
    triangle), P_post (upper triangle)``. ``extra.f64``: for the epochs where the damping loop ran
    (or the feedback changed ``P``): ``index, loop (n*n), P_final (upper triangle)``; elsewhere
    ``loop = I`` and ``P_final = P_post``. ``rows.f64``: every trajectory row of the forward pass,
    ``t, nav (10), mode``.

    Parameters
    ----------
    directory : where the files go (created)
    n : the error model's number of states
    state_names : its state names
    """

    def __init__(self, directory: Path, n: int, state_names: tuple[str, ...]):
        self.dir = directory
        directory.mkdir(parents=True, exist_ok=True)
        self.n_states = n
        self.state_names = tuple(state_names)
        self.n_epochs = 0
        self._iu = np.triu_indices(n)
        s = len(self._iu[0])
        self._o_xp = 3
        self._o_xf = 3 + n
        self._o_phi = 3 + 2 * n
        self._o_qd = self._o_phi + n * n
        self._o_pp = self._o_qd + s
        self.width = self._o_pp + s
        self.extra_width = 1 + n * n + s
        self._buf = np.zeros((BLOCK_EPOCHS, self.width))
        self._nb = 0
        self._fh = open(directory / "epochs.f64", "wb")
        self._fx = open(directory / "extra.f64", "wb")
        self._fr = open(directory / "rows.f64", "wb")
        self.n_extra = 0
        self.n_rows = 0
        self._eye = np.eye(n)
        self._zero = np.zeros((n, n))
        self._P_post = self._eye
        self._heading_pending = True

    # -- the forward pass --------------------------------------------------------------------------
    def rows(self, t: np.ndarray, nav: np.ndarray, mode: np.ndarray) -> None:
        """A block of trajectory rows of the forward pass (every row, before any thinning)."""
        if len(t):
            block = np.empty((len(t), 12))
            block[:, 0] = t
            block[:, 1:11] = nav
            block[:, 11] = mode
            self._fr.write(block.tobytes())
            self.n_rows += len(t)

    def updated(self, ekf: Any) -> None:
        """After the epoch's measurement updates, before the feedback: ``x_post``, ``P_post`` and the
        transition that produced the prior (``ekf.consumed``: the prediction the epoch applied)."""
        rec = self._buf[self._nb]
        n = self.n_states
        pend = ekf.consumed
        ekf.consumed = None
        linked = self.n_epochs > 0 and not self._heading_pending
        widened = ekf.widened  # a gate recovery scaled the prior: e^- <- D e^-, part of the transition
        ekf.widened = None
        rec[1] = 1.0 if linked else 0.0
        rec[2] = 0.0
        rec[self._o_xp : self._o_xf] = ekf.x
        phi, qd = (self._eye, self._zero) if pend is None else (np.asarray(pend[0]), np.asarray(pend[1]))
        if widened is not None:
            phi = widened[:, None] * phi
            qd = widened[:, None] * qd * widened[None, :]
        rec[self._o_phi : self._o_qd] = phi.ravel()
        rec[self._o_qd : self._o_pp] = qd[self._iu]
        P = ekf.P
        rec[self._o_pp :] = P[self._iu]
        self._P_post = P.copy() if P.shape == (n, n) else P

    def finished(self, t: float, ekf: Any, loop: np.ndarray | None, heading_pending: bool) -> None:
        """At the end of the epoch (after feedback and damping): ``x_final``, ``P_final``."""
        rec = self._buf[self._nb]
        rec[0] = t
        rec[self._o_xf : self._o_phi] = ekf.x
        if loop is not None or not np.array_equal(ekf.P, self._P_post):
            ex = np.empty(self.extra_width)
            ex[0] = self.n_epochs
            ex[1 : 1 + self.n_states**2] = (self._eye if loop is None else loop).ravel()
            ex[1 + self.n_states**2 :] = ekf.P[self._iu]
            self._fx.write(ex.tobytes())
            self.n_extra += 1
            rec[2] = 1.0
        self._heading_pending = bool(heading_pending)
        self.n_epochs += 1
        self._nb += 1
        if self._nb == BLOCK_EPOCHS:
            self._flush()

    def _flush(self) -> None:
        if self._nb:
            self._fh.write(self._buf[: self._nb].tobytes())
            self._nb = 0

    def close_forward(self) -> None:
        """The forward pass is over: flush and close the files."""
        for fh in (self._fh, self._fx, self._fr):
            if not fh.closed:
                if fh is self._fh:
                    self._flush()
                fh.close()

    # -- reading (FilterHistory) -------------------------------------------------------------------
    def _read(self, name: str, width: int, a: int, b: int) -> np.ndarray:
        """Records ``a..b-1`` of a block file, read (not memory-mapped: mapped pages would count in
        the process's resident memory as the whole file is swept)."""
        b = max(a, b)
        with open(self.dir / name, "rb") as fh:
            fh.seek(a * width * 8)
            out = np.fromfile(fh, dtype=np.float64, count=(b - a) * width)
        return out.reshape(b - a, width)

    def epochs(self, a: int, b: int) -> np.ndarray:
        """Epoch records ``a..b-1`` (b - a, width)."""
        return self._read("epochs.f64", self.width, a, min(b, self.n_epochs))

    def epoch_columns(self, cols: list[int]) -> np.ndarray:
        """Columns of every epoch record (N, len(cols)), read in blocks."""
        out = np.empty((self.n_epochs, len(cols)))
        for a in range(0, self.n_epochs, 8192):
            out[a : a + 8192] = self.epochs(a, a + 8192)[:, cols]
        return out

    def _unpack(self, v: np.ndarray) -> np.ndarray:
        n = self.n_states
        M = np.empty((v.shape[0], n, n))
        M[:, self._iu[0], self._iu[1]] = v
        M[:, self._iu[1], self._iu[0]] = v
        return M

    def blocks(self, reverse: bool = False, size: int = 2048) -> Iterator[FilterEpochs]:
        n = self.n_states
        extra = self._read("extra.f64", self.extra_width, 0, self.n_extra)  # damping epochs only
        ex_idx = extra[:, 0].astype(np.int64)
        starts = list(range(0, self.n_epochs, size))
        if reverse:
            starts.reverse()
        for a in starts:
            b = min(a + size, self.n_epochs)
            r = self.epochs(a, b)
            m = b - a
            P_post = self._unpack(r[:, self._o_pp :])
            loop = np.broadcast_to(self._eye, (m, n, n)).copy()
            P_final = P_post.copy()
            i0, i1 = np.searchsorted(ex_idx, [a, b])
            if i1 > i0:
                ex = extra[i0:i1]
                rel = ex_idx[i0:i1] - a
                loop[rel] = ex[:, 1 : 1 + n * n].reshape(-1, n, n)
                P_final[rel] = self._unpack(ex[:, 1 + n * n :])
            yield FilterEpochs(
                index=np.arange(a, b, dtype=np.int64),
                t=r[:, 0].copy(),
                linked=r[:, 1] > 0.5,
                phi=r[:, self._o_phi : self._o_qd].reshape(m, n, n).copy(),
                qd=self._unpack(r[:, self._o_qd : self._o_pp]),
                x_post=r[:, self._o_xp : self._o_xf].copy(),
                P_post=P_post,
                loop=loop,
                x_final=r[:, self._o_xf : self._o_phi].copy(),
                P_final=P_final,
            )

    def size_bytes(self) -> int:
        return sum(p.stat().st_size for p in self.dir.iterdir() if p.is_file())


@njit
def _correct_kernel(nav: np.ndarray, corr: np.ndarray, out: np.ndarray) -> None:
    x = np.zeros(15)
    for r in range(nav.shape[0]):
        for i in range(6):
            x[i] = corr[r, i]
        for i in range(3):
            x[9 + i] = corr[r, 6 + i]
        out[r] = correct_nav(nav[r], x)


def correct_rows(nav: np.ndarray, corr: np.ndarray) -> np.ndarray:
    """Rows ``nav`` (N, 10) corrected by the navigation errors ``corr`` (N, 9), in the order of
    :data:`~fusionkit.plugin.NAV_STATE_NAMES` (``delta = computed - true``: position and velocity
    minus their errors, ``q_nb <- q(phi) q_nb``), the convention every error model's ``correct``
    follows."""
    out = np.empty_like(nav)
    _correct_kernel(np.ascontiguousarray(nav), np.ascontiguousarray(corr), out)
    return out


class SmoothingRun:
    """One run's smoothing: the store during the forward pass, then the smoother and the outputs.

    Parameters
    ----------
    smoother : the ``pipeline.smoother`` component
    model : the error model (state names, the navigation states by name)
    out_dir : the run directory, or None (metrics only: the store goes to a temporary directory)
    """

    def __init__(self, smoother: Smoother, model: Any, out_dir: Path | None):
        self.smoother = smoother
        self.out_dir = out_dir
        self.keep = bool(getattr(smoother, "keep_store", False)) and out_dir is not None
        if out_dir is not None:
            root = out_dir / "smoother_store"
            if root.exists():
                shutil.rmtree(root)
        else:
            root = Path(tempfile.mkdtemp(prefix="fusionkit-smoother-"))
        self.root = root
        self.n = int(model.n_states)
        self.nav_idx = np.array([model.index(nm) for nm in NAV_STATE_NAMES])
        self.store = EpochStore(root, self.n, tuple(model.state_names))

    def attach(self, out: TrajectoryWriter, rec: Any) -> None:
        """Record the forward pass: the writer's rows and the navigator's epochs."""
        out.tap = self.store.rows
        rec.smoothing = self.store

    def cleanup(self) -> None:
        self.store.close_forward()
        if not self.keep:
            shutil.rmtree(self.root, ignore_errors=True)

    # -- after the forward pass --------------------------------------------------------------------
    def run(
        self,
        cfg: Any,
        windows: list[tuple[float, float]],
        state_names: tuple[str, ...],
        metrics_rate_hz: float | None = 10.0,
    ) -> TrajectoryWriter:
        """Smooth, then write the smoothed outputs; returns the smoothed trajectory's writer (its
        thinned copy is what ``metrics_smoothed`` scores)."""
        t0 = time.perf_counter()
        store = self.store
        store.close_forward()
        N, n = store.n_epochs, self.n
        self.info: dict[str, Any] = {"name": "", "epochs": N, "rows": store.n_rows}
        res = (
            np.memmap(self.root / "smoothed.f64", dtype=np.float64, mode="w+", shape=(N, 3 * n))
            if N
            else np.zeros((0, 3 * n))
        )
        seen = np.zeros(N, bool)
        for blk in self.smoother.smooth(store):
            idx = np.asarray(blk.index, dtype=np.int64)
            xs, xf, Pf = np.asarray(blk.x_pre), np.asarray(blk.x_final), np.asarray(blk.P_final)
            if xs.shape != (len(idx), n) or xf.shape != (len(idx), n) or Pf.shape != (len(idx), n, n):
                raise PluginError(
                    f"pipeline.smoother: {type(self.smoother).__name__}.smooth yielded a block of shapes "
                    f"{xs.shape}, {xf.shape}, {Pf.shape} for {len(idx)} epochs of {n} states"
                )
            res[idx, :n] = xs
            res[idx, n : 2 * n] = xf
            res[idx, 2 * n :] = np.sqrt(np.clip(np.diagonal(Pf, axis1=1, axis2=2), 0.0, None))
            seen[idx] = True
        if not seen.all():
            missing = int(np.flatnonzero(~seen)[0])
            raise PluginError(
                f"pipeline.smoother: {type(self.smoother).__name__}.smooth yielded no estimate for "
                f"epoch {missing} of {N}"
            )
        t_smooth = time.perf_counter() - t0
        writer = TrajectoryWriter(
            self.out_dir, cfg, metrics_rate_hz, windows=windows, name="trajectory_smoothed.csv"
        )
        try:
            self._write_rows(res, writer)
        finally:
            writer.close()
        if self.out_dir is not None and cfg.output.states:
            self._write_states(res, state_names)
        self.info.update(
            {
                "backward_s": round(t_smooth, 3),
                "runtime_s": round(time.perf_counter() - t0, 3),
                "store_mb": round(store.size_bytes() / 1e6, 1),
                "store_kept": str(self.root) if self.keep else None,
            }
        )
        if isinstance(res, np.memmap):
            del res
        return writer

    def _write_rows(self, res: np.ndarray, writer: TrajectoryWriter) -> None:
        """Apply the smoothed corrections to the forward rows and write them (in blocks).

        A row at ``t`` in ``(t_k, t_k+1]`` was propagated from the final state of epoch ``k`` (the
        last epoch before it) towards the prior of epoch ``k+1`` (the first at or after it): its
        smoothed error is interpolated linearly in time between ``x_final[k]`` and ``x_pre[k+1]``,
        less what the forward row already holds (``x_final`` of the forward pass: zero in the
        navigation states with reset feedback, the output correction with output feedback). After
        the last epoch the correction is held; across an unlinked epoch it is held too; rows before
        the first epoch (COARSE, alignment) are not changed.
        """
        store = self.store
        n = self.n
        N = store.n_epochs
        nav_idx = self.nav_idx
        cols = store.epoch_columns([0, 1])
        t_ep = cols[:, 0].copy()
        linked = cols[:, 1] > 0.5
        for a in range(0, store.n_rows, BLOCK_ROWS):
            blk = store._read("rows.f64", 12, a, min(a + BLOCK_ROWS, store.n_rows))
            t = blk[:, 0]
            nav = blk[:, 1:11]
            mode = blk[:, 11].astype(np.int8)
            if N == 0:
                writer.write(t, nav, mode)
                continue
            e = np.searchsorted(t_ep, t, side="left")  # first epoch at or after the row
            k = e - 1  # the last epoch before it
            use = k >= 0
            corr = np.zeros((len(t), len(nav_idx)))
            if use.any():
                ku = k[use]
                eu = e[use]
                lo, hi = int(ku.min()), int(min(eu.max(), N - 1))
                r_fin = np.asarray(res[lo : hi + 1, n : 2 * n])[:, nav_idx]
                r_pre = np.asarray(res[lo : hi + 1, :n])[:, nav_idx]
                f_fin = store.epochs(lo, hi + 1)[:, store._o_xf : store._o_phi][:, nav_idx]
                start = r_fin[ku - lo]
                has_next = (eu < N) & linked[np.minimum(eu, N - 1)]
                end = start.copy()
                en = eu[has_next]
                end[has_next] = r_pre[en - lo]
                tk = t_ep[ku]
                te = t_ep[np.minimum(eu, N - 1)]
                span = te - tk
                w = np.where(has_next & (span > 0), (t[use] - tk) / np.where(span > 0, span, 1.0), 0.0)
                corr[use] = start + w[:, None] * (end - start) - f_fin[ku - lo]
            writer.write(t, correct_rows(nav, corr), mode)

    def _write_states(self, res: np.ndarray, names: tuple[str, ...]) -> None:
        """states_smoothed.csv: like states.csv (one row per epoch, its final state): the smoothed
        error estimate of the forward nominal and the smoothed 1-sigma of every state."""
        store = self.store
        n = self.n
        with open(self.out_dir / "states_smoothed.csv", "w") as fh:  # type: ignore[operator]
            fh.write(",".join(["t", *names, *(f"sigma_{nm}" for nm in names)]) + "\n")
            for a in range(0, store.n_epochs, 4096):
                r = np.asarray(res[a : a + 4096])
                rows = np.column_stack([store.epochs(a, a + 4096)[:, 0], r[:, n:]])
                np.savetxt(fh, rows, delimiter=",", fmt=["%.6f"] + ["%.9g"] * (rows.shape[1] - 1))


def start(asm: Any, out_dir: Path | None) -> SmoothingRun | None:
    """The run's smoothing, if ``pipeline.smoother`` names one (not ``none``)."""
    smoother = getattr(asm, "smoother", None)
    if smoother is None:
        return None
    return SmoothingRun(smoother, asm.error_model, out_dir)
