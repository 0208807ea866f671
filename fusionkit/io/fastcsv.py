"""Fast parse of well-formed numeric CSV chunks with pyarrow (the ``fast`` extra).

:func:`parse_numeric` is the first try of :mod:`fusionkit.io.csvio`'s chunk parser: it
returns the chunk's numbers as a float64 array, or ``None`` whenever it cannot vouch for
the result (pyarrow not installed, white-space separators, any field pyarrow will not
convert, a row of another length). On ``None`` the caller runs its own parser (numpy's
loader, then the per-line path that names ``FILE:LINE``), so the messages about bad
lines are the same with and without the extra.

The numbers are the same bits as numpy's: both round the decimal text correctly to the
nearest double. Quotes are not special (as in numpy's loader), empty fields and words
such as ``NA`` or ``null`` are not read as missing (they make the chunk fall back), and
``nan``/``inf`` are read as numpy reads them. ``FUSIONKIT_FASTCSV=0`` in the
environment turns the fast path off.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["available", "parse_numeric"]

_STATE: dict[str, Any] = {}

#: Spellings of non-finite numbers numpy's loader accepts that pyarrow's might read
#: differently (or not at all): a chunk that holds any letter other than e/E goes to numpy.
_LETTERS = bytes(c for c in range(65, 123) if chr(c).isalpha() and chr(c) not in "eE")


def _arrow() -> Any:
    """The pyarrow modules, or None (not installed, or turned off)."""
    if "mods" not in _STATE:
        mods = None
        if os.environ.get("FUSIONKIT_FASTCSV", "1") not in ("0", "false", "no"):
            try:
                import pyarrow as pa
                import pyarrow.csv as pc

                mods = (pa, pc)
            except ImportError:  # the extra is not installed: numpy's loader only
                mods = None
        _STATE["mods"] = mods
    return _STATE["mods"]


def available() -> bool:
    """True when the fast path is used (pyarrow importable and not turned off)."""
    return _arrow() is not None


def parse_numeric(
    data: bytes, n_cols: int, delimiter: str | None, usecols: Sequence[int] | None = None
) -> np.ndarray | None:
    """The ``(rows, len(usecols) or n_cols)`` float64 table of ``data``, or None.

    ``data`` holds whole lines (each ending with a newline), ``n_cols`` fields each,
    separated by the one-character ``delimiter``. None means "not vouched for": the caller
    parses the chunk itself.
    """
    mods = _arrow()
    if mods is None or delimiter is None or len(delimiter) != 1 or not data:
        return None
    if delimiter in '"\r\n' or delimiter.isalnum() or delimiter in ".+-":
        return None
    # nan / inf / words: numpy's loader decides (pyarrow spells some of them differently)
    if data.translate(None, _LETTERS) != data:
        return None
    if data.count(b"\r") != data.count(b"\r\n"):  # pyarrow also ends a line at a lone CR
        return None
    pa, pc = mods
    names = [f"c{j}" for j in range(n_cols)]
    use = list(range(n_cols)) if usecols is None else list(usecols)
    try:
        table = pc.read_csv(
            pa.py_buffer(data),
            read_options=pc.ReadOptions(
                column_names=names, use_threads=False, block_size=max(1 << 20, len(data) + 1)
            ),
            parse_options=pc.ParseOptions(
                delimiter=delimiter,
                quote_char=False,
                double_quote=False,
                escape_char=False,
                newlines_in_values=False,
                ignore_empty_lines=False,
            ),
            convert_options=pc.ConvertOptions(
                column_types={names[j]: pa.float64() for j in range(n_cols)},
                include_columns=[names[j] for j in use],
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
            memory_pool=pa.system_memory_pool(),  # malloc: freed chunks leave the process's RSS
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, ValueError):
        return None
    if table.num_rows == 0:
        return None
    out = np.empty((table.num_rows, len(use)), dtype=np.float64)
    for j, col in enumerate(table.columns):
        if col.null_count:
            return None
        out[:, j] = col.to_numpy()
    return out
