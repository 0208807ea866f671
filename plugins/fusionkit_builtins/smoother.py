"""Smoothers: ``rts`` (fixed-interval Rauch-Tung-Striebel over the whole run) and ``none``.

``rts`` works on the forward pass's epoch history (:class:`fusionkit.plugin.FilterHistory`), read
backwards in blocks, in constant memory. It smooths the error state of the forward *nominal*
trajectory, so the closed-loop corrections need no special case: with reset feedback the
estimate restarts from zero after every epoch and the nominal carries the correction; the damping
loop is part of the transition (``loop``); the augmented states of any error model are just more
rows of ``phi``; rejected and withheld measurements never reached the forward pass. Per epoch
``k`` (``docs/smoother.md`` derives it)::

    P_pred = phi_k+1 P_final_k phi_k+1' + qd_k+1        x_pred = phi_k+1 x_final_k
    C  = P_post_k loop_k' phi_k+1' P_pred^-1             (pre-update state of epoch k)
    J  = P_final_k phi_k+1' P_pred^-1                    (final state of epoch k)
    x_pre_k   = x_post_k  + C (x_pre_k+1 - x_pred)      P_pre_k   = P_post_k  + C (P_pre_k+1 - P_pred) C'
    x_final_k = x_final_k + J (x_pre_k+1 - x_pred)      P_final_k = P_final_k + J (P_pre_k+1 - P_pred) J'

starting from the last epoch (smoothed = filtered) and restarting at every unlinked epoch.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from pydantic import Field

from fusionkit.plugin import (
    BuildContext,
    ComponentSpec,
    FilterHistory,
    Params,
    SmoothedEpochs,
    Smoother,
    hookimpl,
    njit,
)

__all__ = ["RtsParams", "RtsSmoother", "NoSmoother", "rts_backward"]


class RtsParams(Params):
    """Options of the ``rts`` smoother."""

    keep_store: bool = Field(
        False, description="keep the forward history (smoother_store/ in the run directory) after the run"
    )
    block_epochs: int = Field(2048, ge=16, description="epochs read from the history per block")


class NoneParams(Params):
    """``none`` has no options."""


@njit
def _scaled_solve(S: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``S^-1 B`` for a symmetric positive-definite ``S`` of wildly different scales (radians^2
    and (m/s)^2): solved on the unit-diagonal matrix ``D S D``, ``D = diag(S)^-1/2``."""
    n = S.shape[0]
    d = np.empty(n)
    for i in range(n):
        d[i] = 1.0 / math.sqrt(S[i, i]) if S[i, i] > 0.0 else 1.0
    Ss = np.empty((n, n))
    Bs = np.empty(B.shape)
    for i in range(n):
        for j in range(n):
            Ss[i, j] = d[i] * S[i, j] * d[j]
        for j in range(B.shape[1]):
            Bs[i, j] = d[i] * B[i, j]
    X = np.linalg.solve(Ss, Bs)
    for i in range(n):
        for j in range(B.shape[1]):
            X[i, j] *= d[i]
    return X


@njit
def _sym(A: np.ndarray) -> None:
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (A[i, j] + A[j, i])
            A[i, j] = v
            A[j, i] = v


@njit
def rts_backward(
    linked: np.ndarray,
    phi: np.ndarray,
    qd: np.ndarray,
    x_post: np.ndarray,
    P_post: np.ndarray,
    loop: np.ndarray,
    x_final: np.ndarray,
    P_final: np.ndarray,
    carry_x: np.ndarray,
    carry_P: np.ndarray,
    carry_phi: np.ndarray,
    carry_qd: np.ndarray,
    carry_ok: np.ndarray,
    out_pre: np.ndarray,
    out_final: np.ndarray,
    out_P: np.ndarray,
) -> None:
    """The RTS recursion over one block of epochs, last to first (compiled).

    ``carry_*`` hold the epoch after the block (its smoothed pre-update ``x``, ``P``, its
    ``phi``, ``qd`` and whether it is linked, ``carry_ok[0]``) and are left holding the block's
    first epoch. Outputs: the smoothed pre-update state ``out_pre`` (m, n), the smoothed final
    state ``out_final`` (m, n) and its covariance ``out_P`` (m, n, n).
    """
    m = x_post.shape[0]
    n = x_post.shape[1]
    B = np.empty((n, 2 * n))
    for i in range(m - 1, -1, -1):
        PF = np.ascontiguousarray(P_final[i])
        PP = np.ascontiguousarray(P_post[i])
        if carry_ok[0]:
            Phi = carry_phi
            A = Phi @ PF
            Ppred = A @ Phi.T + carry_qd
            _sym(Ppred)
            xpred = Phi @ x_final[i]
            A2 = Phi @ (np.ascontiguousarray(loop[i]) @ PP)
            for r in range(n):
                for c in range(n):
                    B[r, c] = A[r, c]
                    B[r, n + c] = A2[r, c]
            X = _scaled_solve(Ppred, B)  # [J', C']
            Jt = np.ascontiguousarray(X[:, :n])
            Ct = np.ascontiguousarray(X[:, n:])
            dx = carry_x - xpred
            dP = carry_P - Ppred
            xs = x_post[i] + Ct.T @ dx
            Ps = PP + Ct.T @ (dP @ Ct)
            xf = x_final[i] + Jt.T @ dx
            Pf = PF + Jt.T @ (dP @ Jt)
            _sym(Ps)
            _sym(Pf)
        else:
            xs = x_post[i].copy()
            Ps = PP.copy()
            xf = x_final[i].copy()
            Pf = PF.copy()
        out_pre[i] = xs
        out_final[i] = xf
        out_P[i] = Pf
        carry_x[:] = xs
        carry_P[:, :] = Ps
        carry_phi[:, :] = phi[i]
        carry_qd[:, :] = qd[i]
        carry_ok[0] = linked[i]


class RtsSmoother(Smoother):
    """Fixed-interval Rauch-Tung-Striebel smoother of the forward nominal's error state."""

    def __init__(self, keep_store: bool = False, block_epochs: int = 2048) -> None:
        self.keep_store = bool(keep_store)
        self.block_epochs = int(block_epochs)

    def smooth(self, history: FilterHistory) -> Iterator[SmoothedEpochs]:
        n = history.n_states
        carry_x = np.zeros(n)
        carry_P = np.eye(n)
        carry_phi = np.eye(n)
        carry_qd = np.zeros((n, n))
        carry_ok = np.zeros(1, dtype=np.bool_)  # the last epoch: smoothed = filtered
        for blk in history.blocks(reverse=True, size=self.block_epochs):
            m = len(blk)
            out_pre = np.empty((m, n))
            out_final = np.empty((m, n))
            out_P = np.empty((m, n, n))
            rts_backward(
                np.ascontiguousarray(blk.linked, dtype=np.bool_),
                np.ascontiguousarray(blk.phi, dtype=np.float64),
                np.ascontiguousarray(blk.qd, dtype=np.float64),
                np.ascontiguousarray(blk.x_post, dtype=np.float64),
                np.ascontiguousarray(blk.P_post, dtype=np.float64),
                np.ascontiguousarray(blk.loop, dtype=np.float64),
                np.ascontiguousarray(blk.x_final, dtype=np.float64),
                np.ascontiguousarray(blk.P_final, dtype=np.float64),
                carry_x, carry_P, carry_phi, carry_qd, carry_ok,
                out_pre, out_final, out_P,
            )  # fmt: skip
            yield SmoothedEpochs(blk.index, out_pre, out_final, out_P)


class NoSmoother(Smoother):
    """No smoothing (``pipeline.smoother: {name: none}``, the same as leaving the slot out)."""

    def smooth(self, history: FilterHistory) -> Iterator[SmoothedEpochs]:
        return iter(())


def make_rts(params: RtsParams, ctx: BuildContext) -> RtsSmoother:
    return RtsSmoother(params.keep_store, params.block_epochs)


def make_none(params: NoneParams, ctx: BuildContext) -> NoSmoother:
    return NoSmoother()


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            "smoother", "rts", RtsParams, make_rts,
            "fixed-interval Rauch-Tung-Striebel smoother over the whole run (constant memory)",
        ),  # fmt: skip
        ComponentSpec("smoother", "none", NoneParams, make_none, "no smoothing (the default)"),
    ]
