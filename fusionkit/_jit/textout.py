"""Compiled fixed-point CSV writer; the public API is :mod:`fusionkit.io.textout`.

:func:`format_fixed_kernel` writes the rows of a float64 table as ASCII text
into a preallocated ``uint8`` buffer, each column in fixed point with its own
number of decimals, byte-identical to Python's ``'%.{d}f' % x``.

Exact rounding
--------------
Python rounds the *exact* binary value of the double to ``d`` decimals, ties
to even (``0.125 -> '0.12'``; ``0.0005`` is stored as ``0.00050000000000000001``
and gives ``'0.001'``). For ``ax = |x|`` the kernel takes the first path that
applies:

1. **One product.** ``y = fl(ax * 10**d)`` is within ``2**-53 y`` of the exact
   product (one rounding; ``10**d`` is exact). If ``y < 2**44`` and its fraction
   is farther than ``2**-50 y`` from one half, no half-integer lies between
   ``y`` and the exact value, so ``n = floor(y) + (frac(y) > 1/2)`` is the
   correctly rounded ``ax * 10**d``; its digits are printed with the point
   ``d`` places from the right.
2. **Split.** ``ax = I + f`` with ``I = floor(ax)`` and ``f = ax - I`` (exact:
   Sterbenz's lemma for ``ax >= 1``, trivial below). ``y = fl(f * 10**d) <
   10**9`` is within ``2**-23`` of the exact value, so if its fraction is
   farther than ``2**-20`` from one half, ``q = floor(y) + (frac(y) > 1/2)``;
   ``q == 10**d`` carries into ``I``.
3. **Exact integers** (near a tie). ``f = mf * 2**-k`` with the 53-bit
   significand ``mf`` (``math.frexp``) and ``k >= 53``; ``f * 10**d = T / 2**s``
   with ``T = mf * 5**d < 2**74`` (``5**d < 2**21`` for ``d <= 9``), held as
   ``hi2 * 2**32 + lo32`` in two int64 that never overflow, and ``s = k - d``.
   ``q = T >> s``; the remainder against ``2**(s-1)`` decides down, up, or an
   exact tie, which goes to the even ``I * 10**d + q``.

The sign is the sign bit (so ``-0.0001`` at 3 decimals is ``-0.000``, as in
Python); NaN of either sign is ``nan``, infinities ``inf``/``-inf``. Finite
``|x| >= MAX_ABS`` are reported to the caller (which then uses Python).

Speed
-----
The text is written backwards (last row first, every number from its last
digit), so no digit counting is needed; digits go two at a time from a
``"00".."99"`` table; integer arithmetic on digits is unsigned (numba's signed
floor division by a constant is several times slower) and so is the buffer
index (no negative-index wraparound); the sign and a one-digit integer part are
written branch-free. About 10 M rows/s for the 10 trajectory columns.

With ``FUSIONKIT_JIT=0`` (or through ``format_fixed_kernel.py_func``) the same
source runs as plain Python: the reference path the tests compare against.
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit import njit

#: Largest number of decimals the kernel supports (``5**d`` must stay below 2**21).
MAX_DECIMALS = 9

#: Finite values must satisfy ``|x| < MAX_ABS`` (the integer part, with carry, fits int64).
MAX_ABS = 1e18

#: ``2**53`` as a float: scales the ``frexp`` fraction to the integer significand.
TWO53 = 9007199254740992.0

# uint64 constants: numba types a mix of int64 and uint64 as float64.
U1 = np.uint64(1)
U2 = np.uint64(2)
U3 = np.uint64(3)
U4 = np.uint64(4)
U10 = np.uint64(10)
U48 = np.uint64(48)  # ord("0")
U100 = np.uint64(100)

#: Low 32 bits.
MASK32 = 0xFFFFFFFF

#: Path 1 bound: ``y = fl(|x| * 10**d) < TWO44`` is rounded directly (``ulp(y) <= 2**-8``) ...
TWO44 = 2.0**44

#: ... unless ``y`` is within ``REL_BAND * y`` of a tie (8x the product's rounding error).
REL_BAND = 2.0**-50

#: Path 2: ``y = fl(f * 10**d)`` is within ``2**-53 * 10**9 < 2**-23`` of the exact
#: product; it is rounded directly unless its fraction is within ``TIE_BAND`` (8x) of 1/2.
TIE_BAND = 2.0**-20

#: "00" "01" ... "99" as ASCII bytes (two digits per step).
DIGITS2 = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode("ascii"), np.uint8).copy()

#: :func:`format_fixed_kernel` status: all rows written.
STATUS_DONE = 0
#: :func:`format_fixed_kernel` status: the buffer may not hold the next row.
STATUS_FULL = 1
#: :func:`format_fixed_kernel` status: a finite value has ``|x| >= MAX_ABS``.
STATUS_RANGE = 2


@njit
def put_pair(buf: np.ndarray, pos: np.uint64, v: np.uint64) -> None:
    """Write the two digits of ``v`` (0..99, unsigned) into ``buf[pos - 2:pos]``."""
    u = U2 * v
    buf[pos - U2] = DIGITS2[u]
    buf[pos - U1] = DIGITS2[u + U1]


@njit
def format_fixed_kernel(  # noqa: C901, PLR0912, PLR0915 - one flat loop on purpose (speed)
    table: np.ndarray,
    decimals: np.ndarray,
    tail: np.ndarray,
    has_tail: bool,
    names: np.ndarray,
    name_off: np.ndarray,
    buf: np.ndarray,
    row_end: int,
    pos_end: int,
) -> tuple[int, int, int]:
    """Write rows ``:row_end`` of ``table`` (and the tail names) as CSV text into ``buf``.

    The text is written backwards, last row first, so that every number is
    produced from its last digit without counting its digits first: rows
    ``row:row_end`` end up in ``buf[pos:pos_end]``.

    Parameters
    ----------
    table : ndarray, shape (N, k), float64
    decimals : ndarray, shape (k,), int64
        Decimals of each column, ``0 .. MAX_DECIMALS``.
    tail : ndarray, shape (N,), int64
        Index into the names of the last field of every row (ignored unless
        ``has_tail``); each in ``0 .. len(name_off) - 2``.
    has_tail : bool
        Append ``,NAME`` (or ``NAME`` when ``k == 0``) to every row.
    names : ndarray, shape (L,), uint8
        The ASCII names, concatenated.
    name_off : ndarray, shape (M + 1,), int64
        Name ``j`` is ``names[name_off[j]:name_off[j + 1]]``.
    buf : ndarray, shape (cap,), uint8
        Output buffer; ``buf[pos_end:]`` is kept.
    row_end, pos_end : int
        Rows ``:row_end`` are written, the last one ending just before ``buf[pos_end]``.

    Returns
    -------
    pos : int
        Start of the text written (every row ends with ``b"\\n"``).
    row : int
        Rows ``row:row_end`` were written, in ``buf[pos:pos_end]``.
    status : int
        ``STATUS_DONE`` (``row == 0``), ``STATUS_FULL`` (row ``row - 1`` might not
        fit below ``pos``: move the text up into a larger buffer and call again
        with ``row_end=row``) or ``STATUS_RANGE`` (row ``row - 1`` holds a finite
        ``|x| >= MAX_ABS``).
    """
    k = table.shape[1]
    p5 = np.empty(k, dtype=np.int64)
    p10 = np.empty(k, dtype=np.int64)
    p10f = np.empty(k, dtype=np.float64)
    row_max = 1
    for c in range(k):
        d = int(decimals[c])
        p5[c] = 5**d
        p10[c] = 10**d
        p10f[c] = float(10**d)
        row_max += 23 + d  # ",", sign, 19 digits, carry, ".", decimals
    if has_tail:
        name_w = 0
        for j in range(name_off.shape[0] - 1):
            name_w = max(name_w, name_off[j + 1] - name_off[j])
        row_max += 1 + name_w
    pos = np.uint64(pos_end)  # unsigned: numba then skips the negative-index wraparound
    row_max_u = np.uint64(row_max)
    for i in range(row_end - 1, -1, -1):
        if pos < row_max_u:
            return int(pos), i + 1, STATUS_FULL
        row_pos = pos
        pos -= U1
        buf[pos] = 10  # "\n"
        if has_tail:
            m = int(tail[i])
            for j in range(name_off[m + 1] - 1, name_off[m] - 1, -1):
                pos -= U1
                buf[pos] = names[j]
            if k > 0:
                pos -= U1
                buf[pos] = 44  # ","
        for c in range(k - 1, -1, -1):
            x = table[i, c]
            ax = abs(x)
            if not ax < MAX_ABS:  # NaN, inf or out of range
                if x != x:
                    buf[pos - U3] = 110  # "nan"
                    buf[pos - U2] = 97
                    buf[pos - U1] = 110
                    pos -= U3
                elif ax == math.inf:
                    buf[pos - U4] = 45  # "-inf" or "inf"
                    buf[pos - U3] = 105
                    buf[pos - U2] = 110
                    buf[pos - U1] = 102
                    pos -= U3 + np.uint64(x < 0.0)
                else:
                    return int(row_pos), i + 1, STATUS_RANGE
            else:
                d = int(decimals[c])
                # 1. fast path: n = round(|x| * 10**d) from one float product, when that
                #    is below 2**44 and not within 2**-50 (relative) of a tie
                combined = False
                y = ax * p10f[c]
                if y < TWO44:
                    fy = int(y)
                    r = y - fy  # exact
                    if abs(r - 0.5) > y * REL_BAND:
                        combined = True
                        uq = np.uint64(fy + (r > 0.5))
                if not combined:
                    # 2. split |x| = ip + f exactly, round f * 10**d to q (carry into ip)
                    fl = math.floor(ax)
                    ip = int(fl)
                    f = ax - fl  # exact
                    y = f * p10f[c]  # within 2**-23 of the exact f * 10**d
                    fy = int(y)
                    r = y - fy
                    q = fy + (r > 0.5)
                    if abs(r - 0.5) <= TIE_BAND:
                        # 3. exact: integer arithmetic on the significand
                        q = 0
                        mm, ex = math.frexp(f)
                        mf = int(mm * TWO53)  # 2**52 <= mf < 2**53, f = mf * 2**(ex - 53)
                        sh = 53 - ex - d - 32  # s - 32, s = k - d the right shift of T
                        if sh < 44:  # else T < 2**75 <= 2**(s-1): rounds to 0
                            p = p5[c]
                            lo = (mf & MASK32) * p  # < 2**53
                            hi2 = (mf >> 32) * p + (lo >> 32)  # < 2**43
                            lo32 = lo & MASK32
                            q = hi2 >> sh
                            rem = hi2 & ((1 << sh) - 1)
                            half = 1 << (sh - 1)
                            if rem > half or (rem == half and lo32 != 0):
                                q += 1
                            elif rem == half:  # exact tie: to even
                                q += (q & 1) if d > 0 else ((ip + q) & 1)
                    if q >= p10[c]:  # rounding carried into the integer part
                        q -= p10[c]
                        ip += 1
                    uq = np.uint64(q)
                    ui = np.uint64(ip)
                # digits from the right, two at a time; unsigned, because numba's
                # signed floor division by a constant is several times slower
                if d > 0:
                    for _ in range(d >> 1):
                        t = uq // U100
                        put_pair(buf, pos, uq - t * U100)
                        uq = t
                        pos -= U2
                    if d & 1:
                        t = uq // U10
                        buf[pos - U1] = U48 + (uq - t * U10)
                        uq = t
                        pos -= U1
                    buf[pos - U1] = 46  # "."
                    pos -= U1
                if combined:
                    ui = uq
                while ui >= U100:
                    t = ui // U100
                    put_pair(buf, pos, ui - t * U100)
                    ui = t
                    pos -= U2
                # last one or two digits (the pair "0d" then drops its "0")
                put_pair(buf, pos, ui)
                pos -= U2 - np.uint64(ui < U10)
                # sign bit (also of -0.0 and of values that round to zero), branch-free
                buf[pos - U1] = 45  # "-"
                pos -= np.uint64(math.copysign(1.0, x) < 0.0)
            if c > 0:
                pos -= U1
                buf[pos] = 44  # ","
    return int(pos), 0, STATUS_DONE
