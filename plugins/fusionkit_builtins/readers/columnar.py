"""``parquet``: the native streams as columnar files, Parquet or Arrow IPC / Feather (the ``fast`` extra).

The columns are the native CSV's (``docs/readers.md``: ``imu.csv``'s ``t,gx_radps,...``,
``gps.csv``'s ``t,lat_deg,...`` and its optional std columns), in any order, numeric; the
file is read in record batches, so an IMU of any length streams in constant memory. What
the native reader checks is checked here, by the same code (finite values, strictly
increasing ``t``, latitude and longitude ranges, units); a message names ``FILE:ROW`` with
the 1-based row number. A ``.feather``, ``.arrow`` or ``.ipc`` file is read as Arrow IPC,
anything else as Parquet. Needs pyarrow (``pip install 'fusionkit[fast]'``).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.errors import InputError
from fusionkit.io.csvio import BadLines, CsvBlock, check_finite, check_increasing
from fusionkit_builtins.readers.fusionkit_csv import FusionkitCsvReader

IPC_SUFFIXES = (".feather", ".arrow", ".ipc")


def _pyarrow(src: str) -> Any:
    try:
        import pyarrow as pa
    except ImportError:
        raise InputError(
            f"{src}: format parquet needs pyarrow, expected it installed (pip install 'fusionkit[fast]')"
        ) from None
    return pa


class ColumnarReader(FusionkitCsvReader):
    """Native streams from Parquet or Feather files (``format: parquet``); options as ``fusionkit_csv``."""

    format_name = "parquet"

    def _open(self, path: Path) -> tuple[list[str], Any]:
        """Column names and a function ``batches(columns, rows) -> iterator of record batches``."""
        src = str(path)
        pa = _pyarrow(src)
        try:
            if path.suffix.lower() in IPC_SUFFIXES:
                import pyarrow.ipc as ipc

                reader = ipc.open_file(pa.memory_map(str(path), "r"))
                names = list(reader.schema.names)

                def batches(cols: list[str], rows: int) -> Iterator[Any]:
                    for i in range(reader.num_record_batches):
                        yield reader.get_batch(i).select(cols)

                return names, batches
            import pyarrow.parquet as pq

            pf = pq.ParquetFile(str(path))
            names = list(pf.schema_arrow.names)

            def batches_pq(cols: list[str], rows: int) -> Iterator[Any]:
                yield from pf.iter_batches(batch_size=rows, columns=cols)

            return names, batches_pq
        except (pa.ArrowException, OSError) as exc:
            raise InputError(
                f"{src}:1: not a readable Parquet/Feather file ({exc}), expected native columns"
            ) from None

    def _header(self, path: Path, expect: str) -> list[str]:
        return self._open(path)[0]

    def _blocks(
        self,
        path: Path,
        header: list[str],
        usecols: list[int],
        finite: list[int] | bool,
        bad: BadLines,
        block_rows: int,
        src: str,
    ) -> Iterator[CsvBlock]:
        pa = _pyarrow(src)
        _, batches = self._open(path)
        cols = [header[j] for j in usecols]
        finite_cols = list(range(len(cols))) if finite is True else (list(finite) if finite else None)
        row0 = 1
        prev_t: float | None = None
        prev_line: int | None = None
        total = 0
        for batch in batches(cols, block_rows):
            n = batch.num_rows
            if n == 0:
                continue
            data = np.empty((n, len(cols)))
            for j, col in enumerate(batch.columns):
                try:
                    arr = col.cast(pa.float64())
                except pa.ArrowException:
                    raise InputError(
                        f"{src}:{row0}: column {cols[j]} is {col.type}, expected numbers"
                    ) from None
                data[:, j] = arr.to_numpy(zero_copy_only=False)  # nulls become NaN
            lines = np.arange(row0, row0 + n, dtype=np.int64)
            row0 += n
            if finite_cols:
                ok = check_finite(data, lines, bad, finite_cols, cols)
                if not ok.all():
                    data, lines = data[ok], lines[ok]
            ok = check_increasing(data[:, 0], lines, bad, name=cols[0], prev=prev_t, prev_line=prev_line)
            if not ok.all():
                data, lines = data[ok], lines[ok]
            if len(lines):
                prev_t, prev_line = float(data[-1, 0]), int(lines[-1])
                total += len(lines)
                yield CsvBlock(data, lines, 0)
        if total == 0:
            raise InputError(f"{src}:{row0}: no data rows, expected rows of {','.join(cols)}")
