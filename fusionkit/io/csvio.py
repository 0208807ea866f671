"""Fast numeric CSV input, in constant memory, and block CSV output.

Input
-----
:func:`iter_numeric_csv` reads a delimited text file of numbers in chunks of bytes
(``chunk_bytes``, split at the last newline) and parses each chunk with numpy's C
parser (:func:`numpy.loadtxt` on the chunk), so that multi-hour IMU files stream at
more than a million lines per second with memory independent of the file length. A
chunk that is not clean (comment or blank lines, a bad line) falls back to a per-line
path that finds the offending line. Every fault becomes
:class:`fusionkit.errors.InputError` with ``FILE:LINE: what is wrong, what was
expected``, or, with ``on_bad_line="skip"``, the line is dropped and counted (up to
``max_bad_lines``).

Checks: column count per line, numbers only (binary garbage, stray text), finite
values (per column), strictly increasing time (one column), empty files.

Output
------
:func:`write_csv` writes (or appends) a block of rows with fixed ``%`` formats: one
C-level string formatting per block, no per-row Python loop.

Line numbers are 1-based physical lines of the file (header lines included).
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np

from fusionkit.errors import InputError
from fusionkit.io.fastcsv import parse_numeric

__all__ = [
    "OnBadLine",
    "BadLines",
    "CsvBlock",
    "read_header",
    "header_columns",
    "iter_numeric_csv",
    "read_numeric_csv",
    "check_increasing",
    "check_finite",
    "concat_blocks",
    "write_csv",
]

#: What to do with a line that cannot be used: raise, or drop it and count it.
OnBadLine = Literal["error", "skip"]

#: Default size of the byte chunks read at a time.
CHUNK_BYTES: int = 4 << 20

#: A line longer than this (no newline) is taken for binary data.
MAX_LINE_BYTES: int = 1 << 20

_BOM = b"\xef\xbb\xbf"


_SKIP_HINT = " (on_bad_line: skip drops such lines)"


def _fmt_num(x: float) -> str:
    return format(float(x), ".15g")


class BadLines:
    """The bad-line policy of one file: raise, or skip and count by kind.

    Parameters
    ----------
    source : str
        File name used in messages.
    on_bad_line : ``"error"`` or ``"skip"``
    max_bad_lines : int
        With ``skip``, more bad lines than this is an error (faults must be isolated).

    Attributes
    ----------
    counts : dict of str to int
        Skipped lines by kind (``bad_columns``, ``bad_numbers``, ``non_finite``,
        ``non_monotonic``, ...) plus ``skipped_lines``, their total.
    """

    def __init__(self, source: str, on_bad_line: OnBadLine = "error", max_bad_lines: int = 1000):
        if on_bad_line not in ("error", "skip"):
            raise ValueError(f"on_bad_line must be 'error' or 'skip', not {on_bad_line!r}")
        self.source = source
        self.on_bad_line = on_bad_line
        self.max_bad_lines = int(max_bad_lines)
        self.counts: dict[str, int] = {}

    @property
    def skipped(self) -> int:
        """Total lines skipped so far."""
        return self.counts.get("skipped_lines", 0)

    def error(self, line: int | str, message: str) -> InputError:
        """An :class:`InputError` ``SOURCE:LINE: message``."""
        return InputError(f"{self.source}:{line}: {message}")

    def fault(self, line: int, message: str, kind: str) -> None:
        """Report a bad line: raise (policy ``error``) or count it under ``kind``."""
        if self.on_bad_line == "error":
            raise self.error(line, message + _SKIP_HINT)
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.counts["skipped_lines"] = self.counts.get("skipped_lines", 0) + 1
        if self.counts["skipped_lines"] > self.max_bad_lines:
            raise self.error(
                line,
                f"{message}; more than {self.max_bad_lines} bad lines, expected isolated faults "
                "(raise max_bad_lines if the file is known to be this bad)",
            )


@dataclass
class CsvBlock:
    """Consecutive good rows of a numeric CSV file.

    Unpacks as ``(first_line, data, n_skipped)``.

    Attributes
    ----------
    data : ndarray (k, m) float64
        The selected columns of ``k`` good rows.
    lines : ndarray (k,) int64
        1-based file line of each row.
    n_skipped : int
        Bad lines skipped since the previous block.
    """

    data: np.ndarray
    lines: np.ndarray
    n_skipped: int = 0

    @property
    def first_line(self) -> int:
        """File line of the first row (0 for an empty block)."""
        return int(self.lines[0]) if self.lines.size else 0

    def __len__(self) -> int:
        return int(self.data.shape[0])

    def __iter__(self) -> Iterator[Any]:
        return iter((self.first_line, self.data, self.n_skipped))

    def __getitem__(self, i: int) -> Any:
        return (self.first_line, self.data, self.n_skipped)[i]


def _display(path: str | os.PathLike[str]) -> str:
    return str(path)


def _split_fields(line: str, delimiter: str | None) -> list[str]:
    return [f.strip() for f in line.split(delimiter)] if delimiter else line.split()


def read_header(
    path: str | os.PathLike[str],
    *,
    delimiter: str | None = ",",
    expected: str = "a header line",
    source: str | None = None,
) -> list[str]:
    """The field names on the first line of ``path``.

    Raises
    ------
    InputError
        ``FILE:1: empty file, expected <expected>`` when the file has no text.
    """
    name = source or _display(path)
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    if head.startswith(_BOM):
        head = head[len(_BOM) :]
    if not head.strip():
        raise InputError(f"{name}:1: empty file, expected {expected}")
    first = head.split(b"\n", 1)[0].rstrip(b"\r")
    try:
        text = first.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{name}:1: binary data, expected {expected}") from None
    return _split_fields(text, delimiter)


def header_columns(
    names: Sequence[str],
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    source: str,
    all_optional: bool = False,
) -> dict[str, int]:
    """Map column names of a header to their indices, checking them.

    Parameters
    ----------
    names : the header's fields.
    required : names that must be present (in any order).
    optional : names that may be present.
    source : file name for messages.
    all_optional : if true, optional columns come as a group: all or none.

    Raises
    ------
    InputError
        ``FILE:1: ...`` naming the missing, unknown or repeated column.
    """
    expect = ",".join(list(required) + ([f"[{','.join(optional)}]"] if optional else []))
    if names and all(_is_number(n) for n in names):
        raise InputError(
            f"{source}:1: no header line (the first line is numbers), expected {expect}"
        )
    index: dict[str, int] = {}
    allowed = set(required) | set(optional)
    for i, n in enumerate(names):
        if n not in allowed:
            raise InputError(f"{source}:1: unknown column {n!r} in the header, expected {expect}")
        if n in index:
            raise InputError(
                f"{source}:1: column {n!r} appears twice in the header, expected {expect}"
            )
        index[n] = i
    missing = [n for n in required if n not in index]
    if missing:
        raise InputError(f"{source}:1: header lacks column {missing[0]!r}, expected {expect}")
    if all_optional and optional:
        have = [n for n in optional if n in index]
        if have and len(have) != len(optional):
            lack = [n for n in optional if n not in index]
            raise InputError(
                f"{source}:1: header has {have[0]!r} but lacks {lack[0]!r}, "
                f"expected all or none of {','.join(optional)}"
            )
    return index


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _is_text(raw: bytes) -> bool:
    # printable ASCII plus tab/CR; anything else is taken for binary garbage
    return not raw.translate(None, _PRINTABLE)


_PRINTABLE = bytes(range(32, 127)) + b"\t\r"


class _Parser:
    """Chunk parser for one file (fast C path, per-line fallback)."""

    def __init__(
        self,
        bad: BadLines,
        n_cols: int,
        usecols: Sequence[int] | None,
        delimiter: str | None,
        comment: str | None,
        names: Sequence[str] | None,
    ):
        self.bad = bad
        self.n_cols = n_cols
        self.usecols = tuple(usecols) if usecols is not None else None
        # all columns in another order: parse them all (the C parser then checks the
        # column count itself) and reorder
        self.perm: list[int] | None = None
        if self.usecols is not None and sorted(self.usecols) == list(range(n_cols)):
            if list(self.usecols) != list(range(n_cols)):
                self.perm = list(self.usecols)
            self.usecols = None
        self.delimiter = delimiter
        self.comment = comment.encode() if comment else None
        self.names = list(names) if names is not None else None
        self.delim_b = delimiter.encode() if delimiter else None
        self._expect_cols = f"{n_cols} ({','.join(self.names)})" if self.names else f"{n_cols}"
        sep = repr(delimiter) if delimiter else "white space"
        self._expect_line = f"{n_cols} numbers separated by {sep}"

    def _col_name(self, j: int) -> str:
        if self.names and j < len(self.names):
            return f"column {j + 1} ({self.names[j]})"
        return f"column {j + 1}"

    def parse(self, buf: bytes, first_line: int, n_nl: int) -> tuple[np.ndarray, np.ndarray]:
        """Parse ``buf`` (``n_nl`` whole lines, ending with a newline) from ``first_line``."""
        arr, lines = self._parse(buf, first_line, n_nl)
        if self.perm is not None:
            arr = arr[:, self.perm]
        return arr, lines

    def _loadtxt(self, data: bytes) -> np.ndarray | None:
        """The C-speed parse of well-formed lines, or None (the caller then locates the bad line)."""
        fast = parse_numeric(data, self.n_cols, self.delimiter, self.usecols)  # the `fast` extra
        if fast is not None:
            return fast
        try:
            return np.loadtxt(
                io.BytesIO(data),
                delimiter=self.delimiter,
                comments=None,
                ndmin=2,
                usecols=self.usecols,
                dtype=np.float64,
            )
        except ValueError:
            return None

    def _parse(self, buf: bytes, first_line: int, n_nl: int) -> tuple[np.ndarray, np.ndarray]:
        clean = (
            (self.comment is None or self.comment not in buf)
            and b"\n\n" not in buf
            and not (buf.startswith(b"\n"))
        )
        if clean:
            arr = self._loadtxt(buf)
            if arr is not None and arr.shape[0] == n_nl:
                if self.usecols is None:
                    if arr.shape[1] == self.n_cols:
                        return arr, np.arange(first_line, first_line + n_nl, dtype=np.int64)
                elif self._columns_ok(buf, n_nl):
                    return arr, np.arange(first_line, first_line + n_nl, dtype=np.int64)
        return self._parse_lines(buf, first_line)

    def _columns_ok(self, buf: bytes, n_nl: int) -> bool:
        """Every line of ``buf`` has ``n_cols`` fields (vectorised separator count)."""
        b = np.frombuffer(buf, dtype=np.uint8)
        if self.delim_b is not None:
            if len(self.delim_b) != 1:
                return False  # multi-byte separators: per-line path
            is_sep = (b == self.delim_b[0]) | (b == 10)
            pos = np.flatnonzero(is_sep)
            if pos.size != n_nl * self.n_cols:
                return False
            return bool(np.all(b[pos[self.n_cols - 1 :: self.n_cols]] == 10))
        # white space: count field starts per line
        ws = (b == 32) | (b == 9) | (b == 13) | (b == 10)
        start = ~ws
        start[1:] &= ws[:-1]
        tok = np.flatnonzero(start)
        nl = np.flatnonzero(b == 10)
        per_line = np.diff(np.concatenate([[0], np.searchsorted(tok, nl)]))
        return bool(np.all(per_line == self.n_cols))

    def _parse_lines(self, buf: bytes, first_line: int) -> tuple[np.ndarray, np.ndarray]:
        raw_lines = buf.split(b"\n")
        if raw_lines and raw_lines[-1] == b"":
            raw_lines.pop()
        # comment and blank lines only: parse the others at C speed
        cm = self.comment
        idx = [
            i
            for i, r in enumerate(raw_lines)
            if (s := r.strip()) and not (cm is not None and s.startswith(cm))
        ]
        if len(idx) < len(raw_lines):
            sub = b"\n".join([raw_lines[i] for i in idx]) + b"\n" if idx else b""
            if idx:
                arr = self._loadtxt(sub)
                ok_cols = arr is not None and (
                    arr.shape[1] == self.n_cols
                    if self.usecols is None
                    else self._columns_ok(sub, len(idx))
                )
                if arr is not None and arr.shape[0] == len(idx) and ok_cols:
                    return arr, first_line + np.array(idx, dtype=np.int64)
        keep_lines: list[int] = []
        keep_rows: list[list[float]] = []
        use = self.usecols if self.usecols is not None else tuple(range(self.n_cols))
        # (a permutation is applied by parse(), after this)
        for i, raw in enumerate(raw_lines):
            line_no = first_line + i
            s = raw.strip()
            if not s or (self.comment is not None and s.startswith(self.comment)):
                continue
            if not _is_text(s):
                bad_byte = next(c for c in s if c not in _PRINTABLE)
                self.bad.fault(
                    line_no,
                    f"binary data (byte 0x{bad_byte:02x}), "
                    f"expected a text line of {self._expect_line}",
                    "bad_numbers",
                )
                continue
            text = s.decode("ascii")
            fields = _split_fields(text, self.delimiter)
            if len(fields) != self.n_cols:
                self.bad.fault(
                    line_no, f"{len(fields)} columns, expected {self._expect_cols}", "bad_columns"
                )
                continue
            row: list[float] = []
            for j in use:
                f = fields[j]
                try:
                    if "_" in f:
                        raise ValueError
                    row.append(float(f))
                except ValueError:
                    shown = f if len(f) <= 24 else f[:21] + "..."
                    self.bad.fault(
                        line_no,
                        f"{self._col_name(j)} is {shown!r}, expected a number",
                        "bad_numbers",
                    )
                    break
            else:
                keep_rows.append(row)
                keep_lines.append(line_no)
        arr = np.array(keep_rows, dtype=np.float64).reshape(len(keep_rows), len(use))
        return arr, np.array(keep_lines, dtype=np.int64)


def check_finite(
    data: np.ndarray,
    lines: np.ndarray,
    bad: BadLines,
    columns: Sequence[int] | None = None,
    names: Sequence[str] | None = None,
) -> np.ndarray:
    """Rows whose ``columns`` are all finite; others raise or are counted (``non_finite``).

    Returns
    -------
    ndarray (k,) bool
        Keep mask.
    """
    sub = data if columns is None else data[:, list(columns)]
    ok = np.isfinite(sub).all(axis=1)
    if ok.all():
        return ok
    for i in np.flatnonzero(~ok):
        j = int(np.flatnonzero(~np.isfinite(sub[i]))[0])
        col = j if columns is None else list(columns)[j]
        label = f"column {col + 1}" + (f" ({names[col]})" if names and col < len(names) else "")
        bad.fault(
            int(lines[i]),
            f"{_fmt_num(sub[i, j])} in {label}, expected a finite number",
            "non_finite",
        )
    return ok


def check_increasing(
    t: np.ndarray,
    lines: np.ndarray,
    bad: BadLines,
    *,
    name: str = "t",
    prev: float | None = None,
    prev_line: int | None = None,
) -> np.ndarray:
    """Keep mask making ``t`` strictly increasing (and after ``prev``, the last kept value).

    With policy ``error`` the first violation raises ``FILE:LINE: time t=... repeats
    line N`` or ``... is before t=... on line N``. With ``skip`` isolated faults are
    dropped and counted as ``non_monotonic``: of two rows out of order, the earlier one
    is dropped when it is a forward spike (the later row follows the one before it and
    is followed by a larger value), otherwise the later one (a duplicate or a step back).
    A reset of the clock thus drops every following row and soon exceeds
    ``max_bad_lines``.

    Parameters
    ----------
    t : ndarray (k,)   time values
    lines : ndarray (k,)   their file lines
    bad : BadLines
    name : column name for messages
    prev, prev_line : the last kept value before this block and its line

    Returns
    -------
    ndarray (k,) bool
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    keep = np.ones(n, dtype=bool)
    if n == 0:
        return keep
    first_ok = prev is None or t[0] > prev
    d_ok = np.diff(t) > 0
    if first_ok and bool(d_ok.all()):
        return keep
    if bad.on_bad_line == "error":
        if not first_ok:
            i, ref, ref_line = 0, float(prev), prev_line  # type: ignore[arg-type]
        else:
            i = int(np.argmin(d_ok)) + 1
            ref, ref_line = float(t[i - 1]), int(lines[i - 1])
        v = float(t[i])
        if v == ref:
            msg = f"time {name}={_fmt_num(v)} repeats line {ref_line}"
        else:
            msg = f"time {name}={_fmt_num(v)} is before {name}={_fmt_num(ref)} on line {ref_line}"
        raise bad.error(int(lines[i]), msg + f", expected strictly increasing {name}" + _SKIP_HINT)
    last = prev
    last_line = prev_line
    last_idx = -1
    before_last: float | None = None
    for i in range(n):
        v = float(t[i])
        if last is None or v > last:
            before_last, last, last_line, last_idx = last, v, int(lines[i]), i
            continue
        nxt_ok = i + 1 >= n or float(t[i + 1]) > v
        if last_idx >= 0 and (before_last is None or v > before_last) and nxt_ok:
            keep[last_idx] = False
            bad.fault(
                int(lines[last_idx]),
                f"time {name}={_fmt_num(last)} out of order (next {name}={_fmt_num(v)}), "
                f"expected strictly increasing {name}",
                "non_monotonic",
            )
            last, last_line, last_idx = v, int(lines[i]), i
        else:
            keep[i] = False
            bad.fault(
                int(lines[i]),
                f"time {name}={_fmt_num(v)} is not after {name}={_fmt_num(last)} "
                f"on line {last_line}, expected strictly increasing {name}",
                "non_monotonic",
            )
    return keep


def iter_numeric_csv(
    path: str | os.PathLike[str],
    n_cols: int,
    *,
    delimiter: str | None = ",",
    skip_header: int = 0,
    comment: str | None = "#",
    block_rows: int = 1 << 16,
    on_bad_line: OnBadLine = "error",
    bad: BadLines | None = None,
    names: Sequence[str] | None = None,
    usecols: Sequence[int] | None = None,
    finite: Sequence[int] | bool = True,
    time_col: int | None = None,
    max_bad_lines: int = 1000,
    min_rows: int = 1,
    chunk_bytes: int = CHUNK_BYTES,
    transform: Callable[[bytes], bytes] | None = None,
    source: str | None = None,
    end_byte: int | None = None,
) -> Iterator[CsvBlock]:
    """Stream a numeric text table in blocks of at most ``block_rows`` rows.

    Parameters
    ----------
    path : file to read.
    n_cols : int
        Number of fields every data line must have.
    delimiter : str or None
        Field separator; ``None`` = runs of white space.
    skip_header : int
        Lines to skip first (headers); data line numbers continue after them.
    comment : str or None
        Lines starting with this (after white space) are ignored, like blank lines.
    block_rows : int
        Largest block yielded (all blocks but the last have exactly this many rows).
    on_bad_line : ``"error"`` | ``"skip"``
        Ignored when ``bad`` is given.
    bad : BadLines, optional
        Shared policy and counters (the caller reads ``bad.counts`` afterwards).
    names : column names (of all ``n_cols`` fields) for messages.
    usecols : indices of the fields to return (default all, in order).
    finite : True (all returned columns), False, or indices *into the returned columns*
        that must be finite; NaN/inf elsewhere is kept.
    time_col : index into the returned columns that must increase strictly.
    max_bad_lines : with ``skip``, more bad lines than this is an error.
    min_rows : fewer good rows than this is an error (``no data``).
    chunk_bytes : size of the chunks read.
    transform : optional ``bytes -> bytes`` applied to each chunk before parsing; it
        must keep every newline (e.g. replacing ``/`` and ``:`` by spaces).
    source : name used in messages (default ``str(path)``).
    end_byte : stop before this byte offset of the file (it must start a line), e.g. to
        leave out a partial last line.

    Yields
    ------
    CsvBlock
        ``data`` (k, len(usecols) or n_cols), ``lines`` (k,), ``n_skipped``.

    Raises
    ------
    InputError
        ``FILE:LINE: what is wrong, what was expected`` for the first fault that the
        policy does not skip, an empty file, or fewer than ``min_rows`` good rows.
    """
    name = source or _display(path)
    if bad is None:
        bad = BadLines(name, on_bad_line, max_bad_lines)
    parser = _Parser(bad, n_cols, usecols, delimiter, comment, names)
    out_names = (
        [names[j] for j in usecols] if (names is not None and usecols is not None) else names
    )
    n_out = len(usecols) if usecols is not None else n_cols
    if finite is True:
        finite_cols: list[int] | None = list(range(n_out))
    elif finite is False:
        finite_cols = None
    else:
        finite_cols = list(finite)
    pending: list[tuple[np.ndarray, np.ndarray]] = []
    n_pending = 0
    skipped_reported = 0
    total_rows = 0
    prev_t: float | None = None
    prev_line: int | None = None
    line_no = 1
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        limit = size if end_byte is None else min(size, max(0, int(end_byte)))
        left = limit

        def read(n: int) -> bytes:
            nonlocal left
            b = f.read(min(n, left)) if left > 0 else b""
            left -= len(b)
            return b

        carry = read(min(chunk_bytes, 1 << 16))
        if carry.startswith(_BOM):
            carry = carry[len(_BOM) :]
        if not carry.strip() and limit <= (1 << 16):
            what = (
                f"a header line {','.join(names)}"
                if (skip_header and names)
                else (f"lines of {parser._expect_line}")
            )
            raise InputError(f"{name}:1: empty file, expected {what}")
        # skip header lines
        skipped_hdr = 0
        while skipped_hdr < skip_header:
            cut = carry.find(b"\n")
            if cut < 0:
                more = read(chunk_bytes)
                if not more:
                    carry = b""
                    break
                carry += more
                continue
            carry = carry[cut + 1 :]
            skipped_hdr += 1
            line_no += 1
        eof = False
        while not eof:
            data = read(chunk_bytes)
            if data:
                buf = carry + data
                cut = buf.rfind(b"\n")
                if cut < 0:
                    if len(buf) > MAX_LINE_BYTES:
                        raise InputError(
                            f"{name}:{line_no}: a line of more than {MAX_LINE_BYTES} bytes, "
                            f"expected text lines of {parser._expect_line} (binary file?)"
                        )
                    carry = buf
                    continue
                chunk, carry = buf[: cut + 1], buf[cut + 1 :]
            else:
                eof = True
                chunk, carry = carry, b""
                if chunk and not chunk.endswith(b"\n"):
                    chunk += b"\n"
                if not chunk:
                    break
            if transform is not None:
                chunk = transform(chunk)
            n_nl = chunk.count(b"\n")
            arr, lines = parser.parse(chunk, line_no, n_nl)
            line_no += n_nl
            if arr.shape[0] and finite_cols:
                ok = check_finite(arr, lines, bad, finite_cols, out_names)
                if not ok.all():
                    arr, lines = arr[ok], lines[ok]
            if arr.shape[0] and time_col is not None:
                ok = check_increasing(
                    arr[:, time_col],
                    lines,
                    bad,
                    name=(out_names[time_col] if out_names else "t"),
                    prev=prev_t,
                    prev_line=prev_line,
                )
                if not ok.all():
                    arr, lines = arr[ok], lines[ok]
                if arr.shape[0]:
                    prev_t, prev_line = float(arr[-1, time_col]), int(lines[-1])
            if arr.shape[0]:
                pending.append((arr, lines))
                n_pending += arr.shape[0]
            while n_pending >= block_rows:
                blk, pending, n_pending = _take(pending, block_rows)
                total_rows += blk.data.shape[0]
                blk.n_skipped = bad.skipped - skipped_reported
                skipped_reported = bad.skipped
                yield blk
    if n_pending or (total_rows == 0 and min_rows <= 0):
        blk, pending, n_pending = _take(pending, n_pending)
        total_rows += blk.data.shape[0]
        blk.n_skipped = bad.skipped - skipped_reported
        if blk.data.shape[0] == 0:
            blk.data = np.empty((0, n_out))
        yield blk
    if total_rows < min_rows:
        what = f"{parser._expect_line}" + (f" ({','.join(names)})" if names else "")
        raise InputError(f"{name}:{line_no}: no data lines, expected lines of {what}")


def _take(
    pending: list[tuple[np.ndarray, np.ndarray]], k: int
) -> tuple[CsvBlock, list[tuple[np.ndarray, np.ndarray]], int]:
    """Split the first ``k`` rows off the pending pieces."""
    datas: list[np.ndarray] = []
    lines: list[np.ndarray] = []
    need = k
    rest: list[tuple[np.ndarray, np.ndarray]] = []
    for i, (a, ln) in enumerate(pending):
        if need <= 0:
            rest = pending[i:]
            break
        if a.shape[0] <= need:
            datas.append(a)
            lines.append(ln)
            need -= a.shape[0]
        else:
            datas.append(a[:need])
            lines.append(ln[:need])
            rest = [(a[need:], ln[need:])] + pending[i + 1 :]
            need = 0
            break
    n_rest = sum(a.shape[0] for a, _ in rest)
    if not datas:
        return CsvBlock(np.empty((0, 0)), np.empty(0, dtype=np.int64)), rest, n_rest
    data = datas[0] if len(datas) == 1 else np.concatenate(datas)
    ln_all = lines[0] if len(lines) == 1 else np.concatenate(lines)
    return CsvBlock(data, ln_all), rest, n_rest


def concat_blocks(blocks: Sequence[CsvBlock], n_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate blocks into ``(data (N, n_cols), lines (N,))``."""
    if not blocks:
        return np.empty((0, n_cols)), np.empty(0, dtype=np.int64)
    return (
        np.concatenate([b.data.reshape(-1, n_cols) for b in blocks]),
        np.concatenate([b.lines for b in blocks]),
    )


def read_numeric_csv(
    path: str | os.PathLike[str], n_cols: int, **kwargs: Any
) -> tuple[np.ndarray, dict[str, int]]:
    """Read a whole numeric table: ``(data (N, m), counts)`` (see :func:`iter_numeric_csv`).

    ``counts`` holds the skipped lines by kind (empty when nothing was skipped).
    """
    src = kwargs.pop("source", None) or _display(path)
    bad = kwargs.pop("bad", None) or BadLines(
        src, kwargs.pop("on_bad_line", "error"), kwargs.pop("max_bad_lines", 1000)
    )
    kwargs.pop("on_bad_line", None)
    kwargs.pop("max_bad_lines", None)
    usecols = kwargs.get("usecols")
    m = len(usecols) if usecols is not None else n_cols
    blocks = list(iter_numeric_csv(path, n_cols, bad=bad, source=src, **kwargs))
    data, _ = concat_blocks(blocks, m)
    return data, dict(bad.counts)


# ---------------------------------------------------------------------------------------
# output


def write_csv(
    dest: str | os.PathLike[str] | IO[str],
    header: Sequence[str] | None,
    data: np.ndarray | Sequence[np.ndarray],
    fmts: Sequence[str] | str,
    *,
    append: bool = False,
    delimiter: str = ",",
    rows_per_call: int = 8192,
) -> int:
    """Write (or append) one block of rows with fixed ``%`` formats. Returns the rows written.

    Parameters
    ----------
    dest : path or text file object
        A path is opened for writing (``append=False``: truncated, header written;
        ``append=True``: appended, header written only if the file is empty).
        A file object is written to as is (header written unless ``header`` is None).
    header : list of str or None
        Column names (one line, joined by ``delimiter``).
    data : 2-D array (N, C) or a sequence of C columns of length N
        Columns may be numeric or strings (with ``%s``).
    fmts : list of str or str
        One ``%`` format per column (``"%.9f"``, ``"%d"``, ``"%s"``), or one for all.

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> write_csv(buf, ["t", "x", "mode"], [np.array([0.0, 0.01]), np.array([1.0, 2.0]),
    ...           np.array(["NAV", "PRED"])], ["%.3f", "%.2f", "%s"])
    2
    >>> buf.getvalue().splitlines()
    ['t,x,mode', '0.000,1.00,NAV', '0.010,2.00,PRED']
    """
    if isinstance(data, np.ndarray):
        if data.ndim != 2:
            raise ValueError(f"expected a 2-D array (N, C), got shape {data.shape}")
        cols = [data[:, j] for j in range(data.shape[1])]
    else:
        cols = [np.asarray(c) for c in data]
        lens = {c.shape[0] for c in cols}
        if len(lens) > 1:
            raise ValueError(f"columns of different lengths {sorted(lens)}")
    if isinstance(fmts, str):
        if header is None:
            raise ValueError("a single format needs a header to know the column count")
        fmt_list = [fmts] * len(header)
    else:
        fmt_list = list(fmts)
        if header is not None and len(fmt_list) != len(header):
            raise ValueError(f"{len(fmt_list)} formats for {len(header)} columns")
    c = len(cols)
    if c != len(fmt_list):
        raise ValueError(f"{c} columns for {len(fmt_list)} formats")
    row_fmt = delimiter.join(fmt_list) + "\n"
    n = cols[0].shape[0] if cols else 0

    def emit(fh: IO[str], write_header: bool) -> None:
        if write_header and header is not None:
            fh.write(delimiter.join(header) + "\n")
        for s in range(0, n, rows_per_call):
            e = min(n, s + rows_per_call)
            vals: list[Any] = [None] * ((e - s) * c)
            for j, col in enumerate(cols):
                vals[j::c] = col[s:e].tolist()
            fh.write((row_fmt * (e - s)) % tuple(vals))

    if isinstance(dest, (str, os.PathLike)):
        p = Path(dest)
        write_header = not (append and p.exists() and p.stat().st_size > 0)
        with open(p, "a" if append else "w", newline="\n", encoding="utf-8") as fh:
            emit(fh, write_header)
    else:
        emit(dest, True)
    return n


# ---- the native formats (docs/readers.md) -------------------------------------------------
#: Native headers: required columns, optional columns.
NATIVE_COLUMNS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "imu": (("t", "gx_radps", "gy_radps", "gz_radps", "ax_mps2", "ay_mps2", "az_mps2"), ()),
    "gps": (
        ("t", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "sats", "pdop"),
        ("pos_std_n_m", "pos_std_e_m", "pos_std_d_m", "vel_std_mps"),
    ),
    "odometer": (("t", "speed_mps"), ()),
    "magnetometer": (("t", "mx_uT", "my_uT", "mz_uT"), ()),
    "reference": (
        (
            "t",
            "lat_deg",
            "lon_deg",
            "h_m",
            "vn_mps",
            "ve_mps",
            "vd_mps",
            "roll_deg",
            "pitch_deg",
            "yaw_deg",
        ),
        (),
    ),
}

#: The columns of a run's trajectory.csv: the reference columns plus the regime.
TRAJECTORY_COLUMNS: tuple[str, ...] = (*NATIVE_COLUMNS["reference"][0], "mode")
