"""Fixed-point CSV text (:mod:`fusionkit.io.textout`) against Python's ``%`` and exact decimals.

Two independent references: Python's ``'%.{d}f' % x`` (what ``trajectory.csv``
used to be written with) and the exact decimal expansion of every double
(``decimal.Decimal(x)``) rounded half-to-even, which also checks that ``%``
itself is correctly rounded on the values used.
"""

from __future__ import annotations

import decimal
import doctest
import math

import numpy as np
import pytest

from fusionkit._jit import JIT_ENABLED
from fusionkit._jit.textout import format_fixed_kernel
from fusionkit.io import textout
from fusionkit.io.textout import format_fixed

#: Columns of trajectory.csv (after t): value range and decimals.
TRAJ_COLUMNS = [
    ("t", 0.0, 86400.0, 3),
    ("lat_deg", -90.0, 90.0, 9),
    ("lon_deg", -180.0, 180.0, 9),
    ("h_m", -500.0, 9000.0, 3),
    ("vn_mps", -100.0, 100.0, 4),
    ("ve_mps", -100.0, 100.0, 4),
    ("vd_mps", -20.0, 20.0, 4),
    ("roll_deg", -180.0, 180.0, 4),
    ("pitch_deg", -90.0, 90.0, 4),
    ("yaw_deg", -180.0, 180.0, 4),
]
MODES = ("INIT", "COARSE", "FINE", "NAV", "PRED")

#: Sample sizes: the plain-Python kernel (FUSIONKIT_JIT=0) is ~10 us a value.
N_TRAJ = 1_000_000 if JIT_ENABLED else 2_000
N_WIDE = 100_000 if JIT_ENABLED else 500
N_EDGE = 20_000 if JIT_ENABLED else 200


def python_text(
    table: np.ndarray, decimals: list[int], tail: np.ndarray | None = None, names: tuple = ()
) -> bytes:
    """Reference: Python's % operator, row by row."""
    fmt = ",".join(f"%.{d}f" for d in decimals)
    rows = [fmt % tuple(r) for r in np.asarray(table).tolist()]
    if tail is not None:
        sep = "," if np.shape(table)[1] else ""
        rows = [r + sep + names[int(m)] for r, m in zip(rows, np.asarray(tail).tolist())]
    return ("\n".join(rows) + "\n").encode() if rows else b""


def decimal_text(x: float, d: int) -> str:
    """Reference: the exact binary value of ``x`` rounded to ``d`` decimals, ties to even."""
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    with decimal.localcontext() as ctx:
        ctx.prec = 400
        q = abs(decimal.Decimal(x)).quantize(
            decimal.Decimal(1).scaleb(-d), rounding=decimal.ROUND_HALF_EVEN
        )
    return ("-" if math.copysign(1.0, x) < 0 else "") + f"{q:f}"


def assert_same_text(got: bytes, want: bytes) -> None:
    """Equal bytes, or a message naming the first differing row."""
    if got == want:
        return
    g, w = got.split(b"\n"), want.split(b"\n")
    for i, (a, b) in enumerate(zip(g, w)):
        if a != b:
            pytest.fail(f"row {i}: got {a!r}, want {b!r}")
    pytest.fail(f"{len(g)} rows, want {len(w)}")


def column(values: np.ndarray) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1, 1)


def exact_ties(rng: np.random.Generator, d: int, n: int) -> np.ndarray:
    """Doubles that are exact ties at ``d`` decimals: ``I + odd / 2**(d+1)``, any sign."""
    ip = rng.integers(0, 10**7, n).astype(np.float64)
    odd = 2 * rng.integers(0, 2**d, n) + 1
    x = ip + odd / 2.0 ** (d + 1)
    return np.where(rng.random(n) < 0.5, -x, x)


def decimal_near_ties(rng: np.random.Generator, d: int, n: int) -> np.ndarray:
    """Doubles nearest to decimal ties ``I.ddd5`` (not exact in binary; either side)."""
    ip = rng.integers(0, 10**7, n)
    frac = rng.integers(0, 10**d, n)
    x = np.array([float(f"{a}.{b:0{d}d}5") for a, b in zip(ip.tolist(), frac.tolist())])
    return np.where(rng.random(n) < 0.5, -x, x)


# ----------------------------------------------------------------- trajectory


def test_trajectory_table_matches_python_percent() -> None:
    """1e6 rows of the 10 trajectory columns, realistic ranges, plus the mode names."""
    rng = np.random.default_rng(20240601)
    cols = []
    for name, lo, hi, _ in TRAJ_COLUMNS:
        if name == "t":
            cols.append(np.arange(N_TRAJ) * 0.01 + rng.uniform(0, 100))  # 100 Hz clock
        else:
            cols.append(rng.uniform(lo, hi, N_TRAJ))
    table = np.column_stack(cols)
    table[::97, 4:7] *= 1e-6  # near-zero velocities (sign of tiny negatives)
    decimals = [d for *_, d in TRAJ_COLUMNS]
    mode = rng.integers(0, len(MODES), N_TRAJ)
    got = format_fixed(table, decimals, mode, MODES)
    assert got.count(b"\n") == N_TRAJ
    assert_same_text(got, python_text(table, decimals, mode, MODES))


def test_trajectory_writer_format_string() -> None:
    """Same text as pipeline's ``_ROW_FMT % row + mode`` on one block."""
    row_fmt = "%.3f,%.9f,%.9f,%.3f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,"
    rng = np.random.default_rng(7)
    table = np.column_stack([rng.normal(0, 50, 500) for _ in range(10)])
    mode = rng.integers(0, 5, 500)
    want = "\n".join(row_fmt % tuple(r) + MODES[m] for r, m in zip(table.tolist(), mode)) + "\n"
    assert format_fixed(table, [3, 9, 9, 3, 4, 4, 4, 4, 4, 4], mode, MODES) == want.encode()


# ------------------------------------------------------------ all decimals


@pytest.mark.parametrize("d", range(10))
def test_wide_range_matches_python_percent(d: int) -> None:
    """Log-uniform magnitudes 1e-12 .. 1e7, both signs, every supported decimals."""
    rng = np.random.default_rng(1000 + d)
    x = rng.uniform(1.0, 10.0, N_WIDE) * 10.0 ** rng.integers(-12, 7, N_WIDE)
    x = np.where(rng.random(N_WIDE) < 0.5, -x, x)
    assert_same_text(format_fixed(column(x), [d]), python_text(column(x), [d]))


@pytest.mark.parametrize("d", range(10))
def test_exact_binary_ties_round_to_even(d: int) -> None:
    """Exact ties (x * 10**d = n + 1/2 exactly) print an even last digit; neighbours do not tie."""
    rng = np.random.default_rng(2000 + d)
    ties = exact_ties(rng, d, N_EDGE)
    lines = format_fixed(column(ties), [d]).split(b"\n")[:-1]
    last = np.array([int(s[-1:]) for s in lines])
    assert np.all(last % 2 == 0)
    # the neighbouring doubles round away from the tie, each to its side
    up = np.nextafter(np.abs(ties), np.inf) * np.sign(ties)
    down = np.nextafter(np.abs(ties), 0.0) * np.sign(ties)
    for x in (ties, up, down):
        got = format_fixed(column(x), [d]).decode().split("\n")[:-1]
        assert got == [decimal_text(v, d) for v in x.tolist()]
    assert_same_text(format_fixed(column(up), [d]), python_text(column(up), [d]))


@pytest.mark.parametrize("d", range(10))
def test_decimal_near_ties_follow_the_binary_value(d: int) -> None:
    """``I.ddd5`` is not exact in binary: the rounding follows the stored double."""
    rng = np.random.default_rng(3000 + d)
    x = decimal_near_ties(rng, d, N_EDGE)
    got = format_fixed(column(x), [d]).decode().split("\n")[:-1]
    assert got == [decimal_text(v, d) for v in x.tolist()]
    assert got == python_text(column(x), [d]).decode().split("\n")[:-1]


def test_known_values() -> None:
    """Hand-checked cases: binary ties, decimal near-ties, carries, zeros, non-finite."""
    cases = [
        (0.125, 2, "0.12"),  # exact tie -> even
        (0.375, 2, "0.38"),
        (0.5, 0, "0"),
        (1.5, 0, "2"),
        (2.5, 0, "2"),
        (-0.5, 0, "-0"),
        (0.0005, 3, "0.001"),  # stored as 0.000500000000000000010...
        (1.0005, 3, "1.000"),  # stored as 1.000499999999999989...
        (0.0015, 3, "0.002"),
        (2.675, 2, "2.67"),  # stored as 2.67499999999999982...
        (9.9995, 3, "9.999"),
        (9.99951, 3, "10.000"),  # carry into the integer part
        (99999.99999, 4, "100000.0000"),
        (0.9999999999, 9, "1.000000000"),
        (-0.0001, 3, "-0.000"),  # negative values that round to zero keep the sign
        (-0.0, 3, "-0.000"),
        (0.0, 0, "0"),
        (-1e-300, 4, "-0.0000"),
        (5e-324, 9, "0.000000000"),
        (1e7 - 1e-9, 9, "9999999.999999998"),  # stored as 9999999.9999999981...
        (99999.9999999996, 9, "100000.000000000"),
        (123456789.123456789, 9, "123456789.123456791"),
        (2.0**53 + 2, 3, "9007199254740994.000"),
        (math.nan, 3, "nan"),
        (-math.nan, 3, "nan"),
        (math.inf, 4, "inf"),
        (-math.inf, 0, "-inf"),
    ]
    for x, d, want in cases:
        assert format_fixed(column([x]), [d]) == (want + "\n").encode(), (x, d)
        assert ("%.*f" % (d, x)) == want, (x, d)  # noqa: UP031 - the claim is about %
        assert decimal_text(x, d) == want, (x, d)


def test_carries_and_large_values() -> None:
    """Just below powers of ten (rounding carries) and values up to 1e17."""
    rng = np.random.default_rng(11)
    p = 10.0 ** rng.integers(0, 8, N_EDGE)
    below = p - rng.uniform(0, 1e-3, N_EDGE) * 10.0 ** -rng.integers(0, 9, N_EDGE)
    big = rng.uniform(1, 10, N_EDGE) * 10.0 ** rng.integers(7, 18, N_EDGE)
    table = np.column_stack([below, -below, big, -big])
    for d in (0, 3, 6, 9):
        decs = [d] * 4
        assert_same_text(format_fixed(table, decs), python_text(table, decs))


def test_out_of_range_values_fall_back_to_python() -> None:
    """|x| >= 1e18 (outside the kernel's integer range) still gives Python's text."""
    table = np.array([[1e18, 1.5], [-3.2e300, 2.5], [np.finfo(float).max, -0.0]])
    assert format_fixed(table, [2, 0]) == python_text(table, [2, 0])


def test_every_byte_is_ascii_csv() -> None:
    """Row and field counts of a mixed table with non-finite values."""
    rng = np.random.default_rng(5)
    table = rng.normal(0, 1e3, (1000, 4))
    table[rng.random((1000, 4)) < 0.05] = np.nan
    table[rng.random((1000, 4)) < 0.05] = -np.inf
    text = format_fixed(table, [0, 1, 5, 9], rng.integers(0, 2, 1000), ["A", "BB"])
    rows = text.decode("ascii").split("\n")
    assert rows[-1] == "" and len(rows) == 1001
    assert all(r.count(",") == 4 for r in rows[:-1])
    back = np.array([[float(v) for v in r.split(",")[:4]] for r in rows[:-1]])
    np.testing.assert_allclose(back, table, rtol=0, atol=0.5, equal_nan=True)


# ------------------------------------------------------- layout and errors


def test_tail_and_degenerate_shapes() -> None:
    assert format_fixed(np.zeros((0, 3)), [1, 2, 3]) == b""
    assert format_fixed(np.zeros((2, 0)), [], np.array([1, 0]), ["X", "YY"]) == b"YY\nX\n"
    assert format_fixed(np.array([[1.0, 2.0]]), [1, 0]) == b"1.0,2\n"
    assert format_fixed([[1.0], [2.0]], [2], [0, 0], ["NAV"]) == b"1.00,NAV\n2.00,NAV\n"
    # a Fortran-ordered or strided table gives the same text
    t = np.arange(12.0).reshape(3, 4) / 7
    assert format_fixed(np.asfortranarray(t), [3] * 4) == format_fixed(t, [3] * 4)
    assert format_fixed(t[:, ::2], [3, 3]) == python_text(t[:, ::2], [3, 3])


def test_blocks_concatenate() -> None:
    """Formatting in blocks (as the writer does) equals one call."""
    rng = np.random.default_rng(9)
    table = rng.normal(0, 100, (3000, 3))
    mode = rng.integers(0, 5, 3000)
    whole = format_fixed(table, [3, 9, 4], mode, MODES)
    parts = b"".join(
        format_fixed(table[s : s + 700], [3, 9, 4], mode[s : s + 700], MODES)
        for s in range(0, 3000, 700)
    )
    assert parts == whole


def test_bad_arguments() -> None:
    t = np.zeros((2, 2))
    with pytest.raises(ValueError, match="2-D"):
        format_fixed(np.zeros(3), [1])
    with pytest.raises(ValueError, match="1 decimals given for 2 columns"):
        format_fixed(t, [1])
    with pytest.raises(ValueError, match="decimals must be in 0..9"):
        format_fixed(t, [1, 10])
    with pytest.raises(ValueError, match="tail must have shape"):
        format_fixed(t, [1, 1], np.zeros(3, int), ["A"])
    with pytest.raises(ValueError, match="tail codes must be integers in 0..0"):
        format_fixed(t, [1, 1], np.array([0, 1]), ["A"])
    with pytest.raises(ValueError, match="tail codes must be integers"):
        format_fixed(t, [1, 1], np.array([0.0, 0.0]), ["A"])
    with pytest.raises(ValueError, match="decimals must be integers"):
        format_fixed(t, [1, 2.5])
    with pytest.raises(ValueError, match="ASCII"):
        format_fixed(t, [1, 1], np.array([0, 0]), ["\u00e9"])


# ---------------------------------------------------- compiled == plain path


@pytest.mark.skipif(not JIT_ENABLED, reason="FUSIONKIT_JIT=0: only the plain path exists")
def test_compiled_kernel_equals_plain_python_kernel() -> None:
    """The same source run by numba and by Python writes identical bytes."""
    rng = np.random.default_rng(13)
    n = 300
    table = rng.uniform(1.0, 10.0, (n, 6)) * 10.0 ** rng.integers(-10, 12, (n, 6))
    table[:, 1] = exact_ties(rng, 4, n)
    table[:, 2] = decimal_near_ties(rng, 9, n)
    special = [np.nan, -np.inf, np.inf, -0.0, 5e-324, -1e-300, 0.5, 2.5, 1.5, 0.0, -0.5, 1e-9]
    special += [9.9995, 1e16, 3.0, -7.25, 0.125, 0.375]
    table[::17, 3] = special
    decimals = np.array([0, 4, 9, 3, 2, 1], np.int64)
    tail = rng.integers(0, 3, n).astype(np.int64)
    names = np.frombuffer(b"AABBBC", np.uint8).copy()
    off = np.array([0, 2, 5, 6], np.int64)
    outs = []
    for kernel in (format_fixed_kernel, format_fixed_kernel.py_func):  # type: ignore[attr-defined]
        buf = np.zeros(n * 200, np.uint8)
        pos, row, status = kernel(table, decimals, tail, True, names, off, buf, n, buf.size)
        assert (row, status) == (0, 0)
        outs.append(buf[pos:].tobytes())
    assert outs[0] == outs[1]
    assert outs[0] == python_text(table, decimals.tolist(), tail, ("AA", "BBB", "C"))


def test_kernel_resumes_when_buffer_is_full() -> None:
    """A too-small buffer stops before a row; continuing in a larger one gives the whole text."""
    table = np.array([[1.25, -3.5], [1e15, 2.0], [0.0, 1e-3]])
    decimals = np.array([9, 9], np.int64)
    small = np.zeros(100, np.uint8)
    empty = np.zeros(0, np.int64)
    names, off = np.zeros(0, np.uint8), np.zeros(1, np.int64)
    pos, row, status = format_fixed_kernel(table, decimals, empty, False, names, off, small, 3, 100)
    assert status == 1 and 0 < row < 3
    done = small[pos:].tobytes()
    big = np.zeros(400, np.uint8)
    pos, row, status = format_fixed_kernel(table, decimals, empty, False, names, off, big, row, 400)
    assert (row, status) == (0, 0)
    assert big[pos:].tobytes() + done == python_text(table, [9, 9])


def test_docstring_examples() -> None:
    result = doctest.testmod(textout, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0
