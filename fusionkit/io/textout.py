"""Fast fixed-point CSV text for numeric tables (the ``trajectory.csv`` writer).

:func:`format_fixed` turns an ``(N, k)`` float64 table into CSV rows, each
column in fixed point with its own number of decimals, optionally followed by
a name chosen per row from a short list (the navigation ``mode``). The text is
byte-identical to Python's ``'%.{d}f' % x`` joined by commas: correctly rounded
from the exact binary value of every double, exact ties to even
(``0.125 -> '0.12'``), the sign of negative values that round to zero kept
(``-0.0001 -> '-0.000'``), ``nan``, ``inf`` and ``-inf`` as Python spells them.

The work is done by the compiled kernel :func:`fusionkit._jit.textout.format_fixed_kernel`
(integer-only rounding, described there), about 25x faster than ``%``
formatting; with ``FUSIONKIT_JIT=0`` the same kernel runs as plain Python.

Examples
--------
>>> import numpy as np
>>> from fusionkit.io.textout import format_fixed
>>> table = np.array([[0.125, -0.0001, 2.5], [1e6 / 3, np.nan, -np.inf]])
>>> print(format_fixed(table, [2, 3, 0], np.array([1, 0]), ["NAV", "PRED"]).decode(), end="")
0.12,-0.000,2,PRED
333333.33,nan,-inf,NAV
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fusionkit._jit.textout import (
    MAX_DECIMALS,
    STATUS_DONE,
    STATUS_RANGE,
    format_fixed_kernel,
)

__all__ = ["MAX_DECIMALS", "format_fixed"]


def format_fixed(
    table: np.ndarray,
    decimals: Sequence[int],
    tail: np.ndarray | None = None,
    tail_names: Sequence[str] = (),
) -> bytes:
    """CSV text of a numeric table in fixed point, one column per decimals entry.

    Row ``i`` is ``'%.{d_0}f,%.{d_1}f,...' % tuple(table[i])``, then
    ``',' + tail_names[tail[i]]`` when ``tail`` is given; rows are joined by
    ``b"\\n"`` and the text ends with ``b"\\n"`` (``b""`` for ``N == 0``).

    Parameters
    ----------
    table : array_like, shape (N, k), float64
        The values (any units; each column is printed as it is).
    decimals : sequence of int, length k
        Digits after the point for each column, ``0 .. 9`` (``0``: no point,
        like ``'%.0f'``).
    tail : array_like of int, shape (N,), optional
        Per-row index into ``tail_names`` of a last, textual field.
    tail_names : sequence of str
        ASCII names, indexed by ``tail``.

    Returns
    -------
    bytes
        ASCII text, byte-identical to Python's ``%`` formatting.

    Raises
    ------
    ValueError
        Wrong shapes, decimals outside ``0 .. 9``, a ``tail`` index outside
        ``tail_names``, or a non-ASCII name.

    Notes
    -----
    Values with ``|x| >= 1e18`` (far beyond any trajectory column) are handled
    by falling back to Python formatting for the whole call: same text, slower.
    """
    tab = np.ascontiguousarray(table, dtype=np.float64)
    if tab.ndim != 2:
        raise ValueError(f"format_fixed: table must be 2-D (N, k), got shape {tab.shape}")
    n, k = tab.shape
    dec_in = np.asarray(decimals)
    if dec_in.size and dec_in.dtype.kind not in "iu":
        raise ValueError(f"format_fixed: decimals must be integers, got {dec_in.tolist()}")
    dec = dec_in.astype(np.int64).reshape(-1)
    if dec.shape != (k,):
        raise ValueError(f"format_fixed: {dec.size} decimals given for {k} columns")
    if k and (dec.min() < 0 or dec.max() > MAX_DECIMALS):
        raise ValueError(f"format_fixed: decimals must be in 0..{MAX_DECIMALS}, got {dec.tolist()}")
    names, name_off, codes = _tail_arrays(n, tail, tail_names)
    if n == 0:
        return b""
    has_tail = codes is not None
    name_w = int(np.diff(name_off).max()) if has_tail else 0
    # typical row (3 integer digits a column); the kernel stops if a row might not fit
    guess = int(dec.sum()) + 6 * k + name_w + 1
    row_max = int(dec.sum()) + 23 * k + name_w + 2
    cap = n * guess + row_max
    tail_codes = codes if codes is not None else np.zeros(0, np.int64)
    buf = np.empty(cap, dtype=np.uint8)
    row = n
    pos = cap
    while True:
        pos, row, status = format_fixed_kernel(
            tab, dec, tail_codes, has_tail, names, name_off, buf, row, pos
        )
        if status == STATUS_DONE:
            break
        if status == STATUS_RANGE:
            return _format_python(tab, dec.tolist(), codes, tail_names)
        # buffer full: move the text written so far to the end of a larger one
        used = cap - pos
        cap = int(used / max(n - row, 1) * row * 1.1) + used + row_max
        grown = np.empty(cap, dtype=np.uint8)
        grown[cap - used :] = buf[pos:]
        buf = grown
        pos = cap - used
    return buf[pos:].tobytes()


def _tail_arrays(
    n: int, tail: np.ndarray | None, tail_names: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Concatenated ASCII names, their offsets, and the checked int64 codes (or None)."""
    try:
        encoded = [str(s).encode("ascii") for s in tail_names]
    except UnicodeEncodeError as exc:
        raise ValueError(f"format_fixed: tail_names must be ASCII: {exc}") from None
    name_off = np.zeros(len(encoded) + 1, dtype=np.int64)
    name_off[1:] = np.cumsum([len(b) for b in encoded]) if encoded else []
    names = np.frombuffer(b"".join(encoded) + b" ", dtype=np.uint8)[:-1].copy()
    if tail is None:
        return names, name_off, None
    raw = np.asarray(tail)
    if raw.shape != (n,):
        raise ValueError(f"format_fixed: tail must have shape ({n},), got {raw.shape}")
    codes = raw.astype(np.int64)
    if raw.dtype.kind not in "iu" or (n and (codes.min() < 0 or codes.max() >= len(encoded))):
        raise ValueError(
            f"format_fixed: tail codes must be integers in 0..{len(encoded) - 1} "
            f"(indices into {len(encoded)} tail_names)"
        )
    return names, name_off, codes


def _format_python(
    table: np.ndarray,
    decimals: Sequence[int],
    tail: np.ndarray | None = None,
    tail_names: Sequence[str] = (),
) -> bytes:
    """The same text with Python's ``%`` operator (reference and out-of-range fallback)."""
    if len(table) == 0:
        return b""
    fmt = ",".join(f"%.{int(d)}f" for d in decimals)
    rows = [fmt % tuple(r) for r in table.tolist()]
    if tail is not None:
        sep = "," if table.shape[1] else ""
        rows = [r + sep + tail_names[int(m)] for r, m in zip(rows, tail.tolist())]
    return ("\n".join(rows) + "\n").encode("ascii")
