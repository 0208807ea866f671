"""The builtin ``rts`` smoother against a brute-force batch least-squares solution.

A random linear-Gaussian forward pass in the engine's form (:func:`fusionkit.testing.linear_history`:
5 states, the last an augmented state the feedback does not reset, measurement gaps, reset
feedback, damping loops) is smoothed by ``rts``; the batch solution writes every error state as an
affine function of the unknowns ``theta = [e_0, w_1, n_1, ...]`` (the first error, the process
noises, the damping-loop noises), minimises the whole weighted sum of squares at once and maps
the posterior of ``theta`` back. The two must agree to rounding (1e-9): the recursion is exact,
not an approximation, for the filter's closed loop.
"""

from __future__ import annotations

import numpy as np
import pytest
from fusionkit_builtins.smoother import RtsSmoother

from fusionkit.plugin import FilterEpochs
from fusionkit.testing import MemoryHistory, check_smoother, linear_history


def _batch(model: dict, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Smoothed means and covariances of every e_k^- and e_k (final), by batch least squares."""
    N = len(model["phi"])
    # unknowns: e_0 (n), then per epoch k >= 1 a process noise w_k (n), per loop a noise (2)
    sizes = [n] + [n] * (N - 1) + [2 if model["A"][k] is not None else 0 for k in range(N)]
    offs = np.concatenate(([0], np.cumsum(sizes)))
    dim = int(offs[-1])
    w_off = lambda k: offs[k]  # noqa: E731 - w_k for k >= 1, e_0 at k = 0
    u_off = lambda k: offs[N + k]  # noqa: E731
    prior = np.zeros((dim, dim))
    prior[:n, :n] = np.linalg.inv(model["P0"])
    for k in range(1, N):
        a = w_off(k)
        prior[a : a + n, a : a + n] = np.linalg.inv(model["Q"][k])
    for k in range(N):
        if model["A"][k] is not None:
            a = u_off(k)
            prior[a : a + 2, a : a + 2] = np.linalg.inv(model["Ru"][k])
    # e_k^- = T_pre[k] theta + c_pre[k], e_k = T_fin[k] theta + c_fin[k]
    T = np.zeros((n, dim))
    T[:, :n] = np.eye(n)
    c = np.zeros(n)
    T_pre, c_pre, T_fin, c_fin = [], [], [], []
    info = prior.copy()
    b = np.zeros(dim)
    for k in range(N):
        if k > 0:
            T = model["phi"][k] @ T
            T[:, w_off(k) : w_off(k) + n] += np.eye(n)
            c = model["phi"][k] @ c
        T_pre.append(T.copy())
        c_pre.append(c.copy())
        if model["z"][k] is not None:
            H, R, z = model["H"][k], model["R"][k], model["z"][k]
            Ri = np.linalg.inv(R)
            HT = H @ T
            info += HT.T @ Ri @ HT
            b += HT.T @ Ri @ (z - H @ c)
        c = c - model["shift"][k]
        if model["A"][k] is not None:
            A, G = model["A"][k], model["G"][k]
            T = A @ T
            T[:, u_off(k) : u_off(k) + 2] -= G
            c = A @ c
        T_fin.append(T.copy())
        c_fin.append(c.copy())
    cov = np.linalg.inv(info)
    theta = cov @ b
    x_pre = np.array([Tk @ theta + ck for Tk, ck in zip(T_pre, c_pre)])
    x_fin = np.array([Tk @ theta + ck for Tk, ck in zip(T_fin, c_fin)])
    P_pre = np.array([Tk @ cov @ Tk.T for Tk in T_pre])
    P_fin = np.array([Tk @ cov @ Tk.T for Tk in T_fin])
    return x_pre, P_pre, x_fin, P_fin


def _smooth(history: MemoryHistory, block: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sm = RtsSmoother(block_epochs=block)
    n, N = history.n_states, history.n_epochs
    xs, xf, Pf = np.full((N, n), np.nan), np.full((N, n), np.nan), np.full((N, n, n), np.nan)
    for blk in sm.smooth(history):
        xs[blk.index], xf[blk.index], Pf[blk.index] = blk.x_pre, blk.x_final, blk.P_final
    return xs, xf, Pf


@pytest.mark.parametrize("seed", [0, 1])
def test_rts_equals_batch_least_squares(seed: int) -> None:
    n = 5
    history, model = linear_history(n=n, epochs=40, seed=seed)
    xs, xf, Pf = _smooth(history)
    bx_pre, _, bx_fin, bP_fin = _batch(model, n)
    scale = np.sqrt(np.diagonal(bP_fin, axis1=1, axis2=2))
    assert np.max(np.abs(xs - bx_pre) / scale) < 1e-9
    assert np.max(np.abs(xf - bx_fin) / scale) < 1e-9
    assert np.max(np.abs(Pf - bP_fin) / (scale[:, :, None] * scale[:, None, :])) < 1e-9
    # the smoother is not the filter: it moves the estimates, and by more than rounding
    f = history.all
    assert np.max(np.abs(xf - f.x_final) / scale) > 0.1


def test_rts_at_the_last_epoch_is_the_filter_and_block_size_does_not_matter() -> None:
    history, _ = linear_history(n=4, epochs=33, seed=2)
    a = _smooth(history, block=4)
    b = _smooth(history, block=64)
    for u, v in zip(a, b):
        assert np.array_equal(u, v) or np.max(np.abs(u - v)) < 1e-12
    f = history.all
    assert np.allclose(a[1][-1], f.x_final[-1], atol=0) and np.allclose(a[0][-1], f.x_post[-1], atol=0)


def test_an_unlinked_epoch_stops_information_flowing_back() -> None:
    """Before an unlinked epoch the result is that of the history ending there."""
    history, _ = linear_history(n=4, epochs=30, seed=4)
    f = history.all
    linked = f.linked.copy()
    linked[17] = False
    cut = MemoryHistory(FilterEpochs(**{**f.__dict__, "linked": linked}))
    head = MemoryHistory(FilterEpochs(**{k: v[:17] for k, v in f.__dict__.items()}))
    xs, xf, Pf = _smooth(cut)
    hs, hf, hP = _smooth(head)
    assert np.max(np.abs(xf[:17] - hf)) < 1e-12 and np.max(np.abs(Pf[:17] - hP)) < 1e-12
    full = _smooth(history)
    assert np.max(np.abs(full[1][:17] - hf)) > 1e-3  # linked, the later epochs do inform the earlier


def test_rts_passes_the_smoother_contract_check() -> None:
    check_smoother(RtsSmoother())
