"""The pyarrow CSV fast path (the ``fast`` extra) against numpy's loader: the same bits, the same
FILE:LINE messages, and a fallback whenever pyarrow could read a field differently."""

from __future__ import annotations

import io

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from fusionkit.errors import InputError  # noqa: E402
from fusionkit.io import fastcsv  # noqa: E402
from fusionkit.io.csvio import iter_numeric_csv, read_numeric_csv  # noqa: E402

# numbers numpy's loader reads, and text it does not
TOKENS = [
    "1", "1.", ".5", "+1", "-0", "-0.0", "  1.5", "1 ", "\t1", "1e5", "1E5", "1e+5", "0.1e-5", "1e-400",
    "1e400", "4.9e-324", "2.2250738585072014e-308", "0.30000000000000004", "1.7976931348623157e308",
    "1.7976931348623159e308", "123456789012345678901234567890", "1e", "e5", "nan", "NaN", "-nan",
    "inf", "-inf", "Infinity", "", "NA", "null", "1_0", "0x10", '"1"', "1d5", "--1", "+-1", "1.0\r",
]  # fmt: skip


def _loadtxt(data: bytes) -> np.ndarray | None:
    try:
        return np.loadtxt(io.BytesIO(data), delimiter=",", comments=None, ndmin=2, dtype=np.float64)
    except ValueError:
        return None


@pytest.mark.parametrize("tok", TOKENS)
def test_fast_parse_is_numpys_or_declines(tok):
    data = f"{tok},2\n3,{tok}\n".encode()
    fast = fastcsv.parse_numeric(data, 2, ",")
    ref = _loadtxt(data)
    if fast is not None:  # pyarrow vouched: numpy must agree bit for bit
        assert ref is not None
        assert fast.shape == ref.shape and np.array_equal(fast.view(np.int64), ref.view(np.int64))


def test_fast_parse_declines_what_it_cannot_vouch_for():
    assert fastcsv.parse_numeric(b"1,2\n3,4\n", 2, None) is None  # white space separated
    assert fastcsv.parse_numeric(b"1,2,3\n3,4\n", 3, ",") is None  # short row
    assert fastcsv.parse_numeric(b"1,nan\n", 2, ",") is None  # non-finite spellings: numpy decides
    assert fastcsv.parse_numeric(b"1,2\r3,4\n", 2, ",") is None  # a lone CR
    got = fastcsv.parse_numeric(b"1,2,3\n4,5,6\n", 3, ",", usecols=[2, 0])
    assert got is not None and got.tolist() == [[3.0, 1.0], [6.0, 4.0]]


def _random_table(path, n=30_000):
    rng = np.random.default_rng(3)
    a = np.column_stack(
        [np.arange(1, n + 1) * 0.01, rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-9, 9, (n, 3))]
    )
    with open(path, "w") as fh:
        fh.write("t,a,b,c\n")
        for row in a:  # repr: the shortest text that gives the same double
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return a


def _use(monkeypatch, fast: bool) -> None:
    """Select the pyarrow path (fast) or numpy's loader alone."""
    import pyarrow as pa
    import pyarrow.csv as pc

    monkeypatch.setitem(fastcsv._STATE, "mods", (pa, pc) if fast else None)
    assert fastcsv.available() is fast


def _read_all(path, monkeypatch, fast: bool, **kw):
    _use(monkeypatch, fast)
    blocks = list(iter_numeric_csv(path, 4, skip_header=1, chunk_bytes=1 << 16, time_col=0, **kw))
    return np.concatenate([b.data for b in blocks]), np.concatenate([b.lines for b in blocks])


def test_file_read_is_bit_identical_on_both_paths(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    truth = _random_table(path)
    a_fast, l_fast = _read_all(path, monkeypatch, True)
    a_np, l_np = _read_all(path, monkeypatch, False)
    assert np.array_equal(a_fast.view(np.int64), truth.view(np.int64))  # repr round-trips exactly
    assert np.array_equal(a_fast.view(np.int64), a_np.view(np.int64))
    assert np.array_equal(l_fast, l_np) and l_fast[0] == 2 and l_fast[-1] == len(truth) + 1


@pytest.mark.parametrize(
    "bad_line, message",
    [
        ("1.5,2,x,4", "t.csv:20002: column 3 is 'x', expected a number"),
        ("1.5,2,3", "t.csv:20002: 3 columns, expected 4"),
        ("1.5,2,3,4,5", "t.csv:20002: 5 columns, expected 4"),
        ("1.5,2,,4", "t.csv:20002: column 3 is '', expected a number"),
    ],
)
def test_error_messages_are_the_same_on_both_paths(tmp_path, monkeypatch, bad_line, message):
    path = tmp_path / "t.csv"
    lines = [f"{0.01 * i:.2f},1,2,3" for i in range(1, 40_000)]
    lines[20_000] = bad_line
    path.write_text("t,a,b,c\n" + "\n".join(lines) + "\n")
    msgs = []
    for fast in (True, False):
        with pytest.raises(InputError) as err:
            _read_all(path, monkeypatch, fast)
        msgs.append(str(err.value))
    assert msgs[0] == msgs[1]
    assert msgs[0].startswith(f"{path}:20002:") and message.split(": ", 1)[1] in msgs[0], msgs[0]


def test_skipped_lines_are_counted_the_same_on_both_paths(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    lines = [f"{0.01 * i:.2f},1,2,3" for i in range(1, 20_000)]
    lines[5_000] = "oops"
    lines[15_000] = "1,2"
    path.write_text("t,a,b,c\n" + "\n".join(lines) + "\n")
    got = []
    for fast in (True, False):
        _use(monkeypatch, fast)
        data, counts = read_numeric_csv(path, 4, skip_header=1, on_bad_line="skip", chunk_bytes=1 << 15)
        got.append((data, counts))
    assert got[0][1] == got[1][1] and got[0][1]["skipped_lines"] == 2
    assert np.array_equal(got[0][0], got[1][0]) and len(got[0][0]) == len(lines) - 2
