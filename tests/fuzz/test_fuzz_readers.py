"""Every reader against mutated files: truncations, byte flips, swapped columns, unit mix-ups,
NaN/inf, huge values, non-monotonic and duplicate times, empty and binary files, on small native
files and on heads of the real drive_0708 files.

The property: a read either succeeds with finite, consistent streams (whatever it drops is counted
in ``StreamData.counts``), or raises :class:`~fusionkit.errors.InputError` with one line that starts
with the file (``FILE:LINE: ...`` or ``FILE: ...``). Anything else (a traceback, exit 1) fails.
The examples found failing are kept below as regression cases.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fusionkit_builtins.readers import (
    CsvParams,
    FusionkitCsvReader,
    GenericCsvParams,
    GenericCsvReader,
    KfGinsParams,
    KfGinsReader,
    NmeaParams,
    NmeaReader,
    RtklibImuParams,
    RtklibImuReader,
    RtklibPosParams,
    RtklibPosReader,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionkit.errors import InputError

SPECIAL = ["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e999", "", "abc", "0x10", "1,5", " ", "+", "--1"]


def _reader(key: str) -> Any:
    fmt = key.split(":")[0]
    if fmt == "fusionkit_csv":
        return FusionkitCsvReader(CsvParams())
    if fmt == "kfgins":
        return KfGinsReader(KfGinsParams())
    if fmt == "generic_csv":
        return GenericCsvReader(
            GenericCsvParams(
                delimiter=";",
                columns={"t": "time_ms", "gyro": ["gx", "gy", "gz"], "acc": ["ax", "ay", "az"]},
                time_unit="ms",
                acc_unit="mg",
                gyro_unit="deg/s",
            )
        )
    if fmt == "nmea":
        return NmeaReader(NmeaParams(date="2025-07-08"))
    if fmt == "rtklib_imu":
        return RtklibImuReader(RtklibImuParams(tag_method="fit"))  # as configs/real/drive_0708.yaml
    return RtklibPosReader(RtklibPosParams())


# --- mutations -----------------------------------------------------------------------------------
def _split(line: str) -> tuple[list[str], str]:
    for sep in (",", ";"):
        if sep in line:
            return line.split(sep), sep
    return line.split(" "), " "


def _mutate(data: st.DataObject, raw: bytes) -> bytes:
    op = data.draw(
        st.sampled_from(
            [
                "truncate",
                "flip",
                "field",
                "swap_columns",
                "scale_column",
                "shuffle",
                "duplicate",
                "drop_lines",
                "empty",
                "binary",
                "header",
                "crlf_bom",
            ]
        ),
        label="op",
    )
    lines = raw.decode("latin-1").splitlines(keepends=True)
    body = [i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith(("%", "#", "t,", "time"))]
    if op == "truncate":
        return raw[: data.draw(st.integers(0, len(raw)), label="at")]
    if op == "flip":
        b = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8), label="flips")):
            b[data.draw(st.integers(0, len(b) - 1))] = data.draw(st.integers(0, 255))
        return bytes(b)
    if op == "empty":
        return b""
    if op == "binary":
        return data.draw(st.binary(min_size=1, max_size=2000), label="bytes")
    if op == "crlf_bom":
        return b"\xef\xbb\xbf" + raw.replace(b"\n", b"\r\n")
    if op == "header" and not body or not body:
        i = data.draw(st.integers(0, max(0, len(lines) - 1)))
        lines[i] = data.draw(st.sampled_from(SPECIAL)) + "\n"
        return "".join(lines).encode("latin-1")
    if op == "header":
        first = min(body)
        lines.insert(first, lines[first - 1] if first else "t,x\n")  # a header repeated mid-file
        return "".join(lines).encode("latin-1")
    if op in ("field", "swap_columns", "scale_column"):
        ncols = len(_split(lines[body[0]].rstrip("\r\n"))[0])
        for _ in range(data.draw(st.integers(1, 4)) if op == "field" else 1):
            c = data.draw(st.integers(0, ncols - 1), label="col")
            c2 = data.draw(st.integers(0, ncols - 1), label="col2")
            rows = body if op != "field" else [data.draw(st.sampled_from(body), label="row")]
            value = data.draw(st.sampled_from(SPECIAL)) if op == "field" else ""
            factor = (
                data.draw(st.sampled_from([1000.0, 1e-3, 57.29578, -1.0, 0.0])) if op == "scale_column" else 1
            )
            for r in rows:
                parts, sep = _split(lines[r].rstrip("\r\n"))
                if c >= len(parts) or c2 >= len(parts):
                    continue
                if op == "field":
                    parts[c] = value
                elif op == "swap_columns":
                    parts[c], parts[c2] = parts[c2], parts[c]
                else:
                    try:
                        parts[c] = repr(float(parts[c]) * factor)
                    except ValueError:
                        pass
                lines[r] = sep.join(parts) + "\n"
        return "".join(lines).encode("latin-1")
    if op == "shuffle":  # non-monotonic times
        i, j = data.draw(st.sampled_from(body)), data.draw(st.sampled_from(body))
        lines[i], lines[j] = lines[j], lines[i]
        return "".join(lines).encode("latin-1")
    if op == "duplicate":  # a repeated time
        i = data.draw(st.sampled_from(body))
        lines.insert(i, lines[i])
        return "".join(lines).encode("latin-1")
    # drop_lines: a gap
    i = data.draw(st.sampled_from(body))
    k = data.draw(st.integers(1, 50))
    del lines[i : i + k]
    return "".join(lines).encode("latin-1")


# --- the property --------------------------------------------------------------------------------
def check_read(reader: Any, path: Path, stream: str) -> str:
    """``"error"`` or ``"ok"``; any other outcome fails the test."""
    try:
        if stream == "imu":
            blocks = list(reader.iter_blocks(path, stream, 64))
            parts = [b for b in blocks if len(b)]
        else:
            parts = [reader.read(path, stream)]
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg.strip(), f"more than one line: {msg!r}"
        assert msg.startswith((str(path), path.name)), f"does not name the file: {msg!r}"
        return "error"
    for d in parts:
        assert np.all(np.isfinite(d.t)), "a non-finite time passed silently"
        for name, col in d.columns.items():
            assert len(col) == len(d.t), name
    if stream == "imu" and parts:
        t = np.concatenate([d.t for d in parts])
        assert np.all(np.diff(t) > 0), "IMU times not increasing, not reported"
    return "ok"


def _write(raw: bytes, name: str) -> Path:
    tmp = Path(tempfile.mkdtemp(prefix="fkfuzz"))
    path = tmp / name
    path.write_bytes(raw)
    return path


READERS = [
    "fusionkit_csv:imu",
    "fusionkit_csv:gps",
    "fusionkit_csv:odometer",
    "fusionkit_csv:magnetometer",
    "kfgins:imu",
    "generic_csv:imu",
    "nmea:gps",
    "rtklib_pos:gps",
    "rtklib_imu:imu",
]


@pytest.mark.parametrize("key", READERS)
def test_the_unmutated_base_reads(bases: dict[str, Path], key: str) -> None:
    assert check_read(_reader(key), bases[key], key.split(":")[1]) == "ok"


def _fuzz(bases: dict[str, Path], key: str, data: st.DataObject) -> None:
    base = bases[key]
    path = _write(_mutate(data, base.read_bytes()), base.name)
    if key.startswith("rtklib_imu"):
        (path.parent / (base.name + ".tag")).write_bytes((base.parent / (base.name + ".tag")).read_bytes())
    check_read(_reader(key), path, key.split(":")[1])


@pytest.mark.parametrize("key", [k for k in READERS if k != "rtklib_imu:imu"])
@given(data=st.data())
def test_mutated_files_are_read_or_refused_in_one_line(bases: dict[str, Path], key: str, data) -> None:
    _fuzz(bases, key, data)


@settings(max_examples=max(3, settings().max_examples // 5))  # the whole 2.5 MB file per example
@given(data=st.data())
def test_mutated_real_imu_files_are_read_or_refused_in_one_line(bases: dict[str, Path], data) -> None:
    _fuzz(bases, "rtklib_imu:imu", data)


# --- what the fuzzing found, kept ---------------------------------------------------------------
def test_a_huge_imu_value_in_the_first_second_is_no_overflow(bases: dict[str, Path], tmp_path: Path) -> None:
    """Found: 1e308 in a gyro column of the first second overflowed the unit check's norm
    (RuntimeWarning, a traceback under -W error) in fusionkit_csv and generic_csv."""
    for key in ("fusionkit_csv:imu", "generic_csv:imu"):
        lines = bases[key].read_text().splitlines(keepends=True)
        parts, sep = _split(lines[1].rstrip("\n"))
        parts[1] = "1e308"
        lines[1] = sep.join(parts) + "\n"
        path = tmp_path / bases[key].name
        path.write_text("".join(lines))
        assert check_read(_reader(key), path, "imu") == "ok"  # the navigator counts such rows


@pytest.mark.parametrize("value", ["inf", "1e308", "-1e308"])
def test_a_non_finite_or_huge_std_in_a_pos_file_is_a_line_error(
    bases: dict[str, Path], tmp_path: Path, value: str
) -> None:
    """Found: sdn = inf or 1e308 overflowed the covariance (RuntimeWarning); now FILE:LINE."""
    lines = bases["rtklib_pos:gps"].read_text().splitlines(keepends=True)
    i = next(k for k, ln in enumerate(lines) if not ln.startswith("%"))
    parts = lines[i].split()
    parts[7] = value  # sdn
    lines[i] = " ".join(parts) + "\n"
    path = tmp_path / "v.pos"
    path.write_text("".join(lines))
    with pytest.raises(InputError) as info:
        _reader("rtklib_pos:gps").read(path, "gps")
    assert str(info.value).startswith(f"{path}:{i + 1}: sdn ") and "out of range" in str(info.value)
    skipped = RtklibPosReader(RtklibPosParams(on_bad_line="skip")).read(path, "gps")
    assert skipped.counts.get("bad_values") == 1 and np.all(np.isfinite(skipped.columns["pos_std_m"]))
