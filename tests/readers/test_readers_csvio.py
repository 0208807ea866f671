"""fusionkit.io.csvio: round trips, streaming in blocks, golden errors, skip-and-count."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from fusionkit.errors import InputError
from fusionkit.io.csvio import (
    BadLines,
    check_increasing,
    iter_numeric_csv,
    read_header,
    read_numeric_csv,
    write_csv,
)

IMU = ["t", "gx_radps", "gy_radps", "gz_radps", "ax_mps2", "ay_mps2", "az_mps2"]


def _imu_rows(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = 100.0 + 0.01 * np.arange(1, n + 1)
    return np.column_stack([t, rng.normal(0, 0.01, (n, 3)), rng.normal([0, 0, -9.8], 0.1, (n, 3))])


def _write(tmp_path: Path, text: str | bytes, name: str = "imu.csv") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def _read(p: Path, **kw: object) -> tuple[np.ndarray, dict[str, int]]:
    return read_numeric_csv(p, 7, skip_header=1, names=IMU, time_col=0, **kw)  # type: ignore[arg-type]


HEADER = ",".join(IMU) + "\n"
GOOD = "".join(f"{0.01 * i:.2f},0.1,0.2,0.3,0,0,-9.8\n" for i in range(1, 8))


def test_round_trip_exact_with_17_digits(tmp_path: Path) -> None:
    a = _imu_rows(5000)
    p = tmp_path / "imu.csv"
    write_csv(p, IMU, a, "%.17g")
    b, counts = _read(p)
    assert counts == {}
    assert np.array_equal(a, b)  # %.17g round-trips float64 exactly


def test_round_trip_fixed_formats_within_half_a_digit(tmp_path: Path) -> None:
    a = _imu_rows(3000, seed=1)
    fmts = ["%.6f", "%.9f", "%.9f", "%.9f", "%.7f", "%.7f", "%.7f"]
    p = tmp_path / "imu.csv"
    write_csv(p, IMU, a, fmts)
    b, _ = _read(p)
    tol = np.array([0.5e-6] + [0.5e-9] * 3 + [0.5e-7] * 3) * (1 + 1e-6)
    assert np.all(np.abs(a - b) <= tol + 1e-12 * np.abs(a))


def test_blocks_are_exact_and_match_one_read(tmp_path: Path) -> None:
    a = _imu_rows(10_001, seed=2)
    p = tmp_path / "imu.csv"
    for s in range(0, len(a), 3000):  # written in blocks, appended
        write_csv(p, IMU, a[s : s + 3000], "%.17g", append=True)
    blocks = list(
        iter_numeric_csv(
            p, 7, skip_header=1, names=IMU, time_col=0, block_rows=1000, chunk_bytes=4096
        )
    )
    assert [len(b) for b in blocks] == [1000] * 10 + [1]
    assert np.array_equal(np.concatenate([b.data for b in blocks]), a)
    lines = np.concatenate([b.lines for b in blocks])
    assert np.array_equal(lines, np.arange(2, len(a) + 2))  # line 1 is the header
    first, data, skipped = blocks[3]  # unpacks like (first_line, data, n_skipped)
    assert (first, data.shape, skipped) == (3002, (1000, 7), 0)
    assert blocks[3][1] is blocks[3].data and blocks[3][0] == 3002


def test_writer_appends_without_second_header_and_formats_strings(tmp_path: Path) -> None:
    p = tmp_path / "traj.csv"
    cols = ["t", "x", "mode"]
    write_csv(
        p,
        cols,
        [np.array([0.0, 0.5]), np.array([1.25, -2.5]), np.array(["NAV", "PRED"])],
        ["%.3f", "%.2f", "%s"],
    )
    write_csv(
        p,
        cols,
        [np.array([1.0]), np.array([3.0]), np.array(["FINE"])],
        ["%.3f", "%.2f", "%s"],
        append=True,
    )
    assert p.read_text().splitlines() == [
        "t,x,mode",
        "0.000,1.25,NAV",
        "0.500,-2.50,PRED",
        "1.000,3.00,FINE",
    ]
    buf = io.StringIO()
    assert write_csv(buf, ["a"], np.arange(3.0).reshape(3, 1), ["%d"]) == 3
    assert buf.getvalue() == "a\n0\n1\n2\n"


def test_comments_blank_lines_crlf_bom_and_missing_final_newline(tmp_path: Path) -> None:
    body = GOOD.replace("0.03,", "# a comment\n\n0.03,")
    text = "\ufeff" + HEADER + body
    p = _write(tmp_path, text.replace("\n", "\r\n").rstrip("\r\n"))
    data, counts = _read(p)
    assert data.shape == (7, 7) and counts == {}
    blocks = list(iter_numeric_csv(p, 7, skip_header=1, names=IMU))
    # the comment and blank line shift the later rows by two lines
    assert blocks[0].lines.tolist() == [2, 3, 6, 7, 8, 9, 10]


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (
            GOOD.replace("0.03,0.1,0.2,0.3,0,0,-9.8", "0.03,0.1,0.2,0,0,-9.8"),
            r"^imu\.csv:4: 6 columns, expected 7 "
            r"\(t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\)",
        ),
        (
            GOOD.replace("0.04,0.1,0.2,0.3,0,0,-9.8", "0.04,0.1,0.2,0.3,0,0,-9.8,1"),
            r"^imu\.csv:5: 8 columns, expected 7 \(t,",
        ),
        (
            GOOD.replace("0.03,0.1,0.2", "0.03,0.1,abc"),
            r"^imu\.csv:4: column 3 \(gy_radps\) is 'abc', expected a number",
        ),
        (
            GOOD.replace("0.03,0.1,0.2", "0.03,0.1,0\x00\x13\xff"),
            r"^imu\.csv:4: binary data \(byte 0x00\), expected a text line of 7 numbers",
        ),
        (
            GOOD.replace("0.03,0.1,0.2", "0.03,0.1,nan"),
            r"^imu\.csv:4: nan in column 3 \(gy_radps\), expected a finite number",
        ),
        (
            GOOD.replace("0.05,0.1,0.2,0.3,0,0,-9.8", "0.05,0.1,0.2,0.3,0,0,inf"),
            r"^imu\.csv:6: inf in column 7 \(az_mps2\), expected a finite number",
        ),
        (
            GOOD.replace("0.03,", "0.02,"),
            r"^imu\.csv:4: time t=0\.02 repeats line 3, expected strictly increasing t",
        ),
        (
            GOOD.replace("0.03,", "0.015,"),
            r"^imu\.csv:4: time t=0\.015 is before t=0\.02 on line 3, expected strictly",
        ),
        (
            GOOD.replace("0.03,0.1,0.2", "0.03,0.1,1_0"),
            r"^imu\.csv:4: column 3 \(gy_radps\) is '1_0', expected a number",
        ),
    ],
)
def test_golden_errors(
    tmp_path: Path, body: str, match: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, HEADER + body)
    with pytest.raises(InputError, match=match):
        _read(Path("imu.csv"))


def test_empty_and_header_only_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, "")
    with pytest.raises(
        InputError, match=r"^imu\.csv:1: empty file, expected a header line t,gx_radps,"
    ):
        read_header(Path("imu.csv"), expected="a header line " + ",".join(IMU))
    with pytest.raises(
        InputError, match=r"^imu\.csv:1: empty file, expected a header line t,gx_radps"
    ):
        _read(Path("imu.csv"))
    _write(tmp_path, " \n\n")
    with pytest.raises(InputError, match=r"^imu\.csv:1: empty file"):
        _read(Path("imu.csv"))
    _write(tmp_path, HEADER)
    with pytest.raises(
        InputError, match=r"^imu\.csv:2: no data lines, expected lines of 7 numbers"
    ):
        _read(Path("imu.csv"))
    _write(tmp_path, HEADER + "x" * (3 << 20))
    with pytest.raises(InputError, match=r"^imu\.csv:2: a line of more than .* bytes.*binary file"):
        _read(Path("imu.csv"), chunk_bytes=1 << 20)


def test_skip_counts_each_isolated_fault(tmp_path: Path) -> None:
    rows = [f"{0.01 * i:.2f},0.1,0.2,0.3,0,0,-9.8" for i in range(1, 41)]
    rows[3] = "0.04,0.1,0.2,0.3,0,-9.8"  # columns
    rows[7] = "0.08,0.1,zz,0.3,0,0,-9.8"  # number
    rows[11] = "0.12,0.1,0.2,nan,0,0,-9.8"  # non-finite
    rows[15] = rows[14]  # duplicated time
    rows[20] = "9.99" + rows[20][4:]  # forward time spike: only this line goes
    rows[25] = "0.01" + rows[25][4:]  # backward step
    rows[30] = "\x00\x01\x02garbage"
    p = _write(tmp_path, HEADER + "\n".join(rows) + "\n")
    data, counts = _read(p, on_bad_line="skip")
    assert counts == {
        "bad_columns": 1,
        "bad_numbers": 2,
        "non_finite": 1,
        "non_monotonic": 3,
        "skipped_lines": 7,
    }
    assert data.shape == (33, 7)
    assert np.all(np.diff(data[:, 0]) > 0)
    expect_t = [round(0.01 * i, 2) for i in range(1, 41) if i not in (4, 8, 12, 16, 21, 26, 31)]
    assert np.allclose(data[:, 0], expect_t)


def test_too_many_bad_lines_is_an_error(tmp_path: Path) -> None:
    rows = [f"{0.01 * i:.2f},0.1,0.2,0.3,0,0,-9.8" for i in range(1, 30)]
    rows[5:] = [r.replace(",0,0,", ",0,") for r in rows[5:]]
    p = _write(tmp_path, HEADER + "\n".join(rows) + "\n")
    with pytest.raises(
        InputError, match=r"imu\.csv:10: 6 columns.*more than 3 bad lines, expected isolated faults"
    ):
        _read(p, on_bad_line="skip", max_bad_lines=3)


def test_time_reset_exhausts_the_bad_line_budget() -> None:
    t = np.concatenate([np.arange(1.0, 11.0), np.arange(0.5, 10.5)])
    bad = BadLines("x.csv", "skip", max_bad_lines=5)
    with pytest.raises(InputError, match="more than 5 bad lines"):
        check_increasing(t, np.arange(t.size) + 1, bad)


def test_whitespace_delimiter_usecols_and_strict_column_count(tmp_path: Path) -> None:
    lines = [f"{i}  {i * 0.5}\t{i * 2}   7 8" for i in range(1, 50)]
    p = _write(tmp_path, "\n".join(lines) + "\n", "w.txt")
    data, _ = read_numeric_csv(p, 5, delimiter=None, usecols=[0, 2], time_col=0)
    assert np.array_equal(data, np.column_stack([np.arange(1, 50), 2.0 * np.arange(1, 50)]))
    lines[10] = "11 5.5 22 7"
    p = _write(tmp_path, "\n".join(lines) + "\n", "w.txt")
    with pytest.raises(InputError, match=r"w\.txt:11: 4 columns, expected 5"):
        read_numeric_csv(p, 5, delimiter=None, usecols=[0, 2], time_col=0)
    rows = [f"{i},{i * 0.5},{i * 2},7,8,9,10" for i in range(1, 5)]
    p = _write(tmp_path, "\n".join(rows) + "\n", "c.txt")
    with pytest.raises(InputError, match=r"c\.txt:1: 7 columns, expected 5"):
        read_numeric_csv(p, 5, usecols=[0, 2])


def test_end_byte_leaves_out_the_tail(tmp_path: Path) -> None:
    text = HEADER + GOOD + "0.08,0.1,0.2,0.3,0"  # a partial last line
    p = _write(tmp_path, text)
    data, _ = _read(p, end_byte=len(HEADER + GOOD))
    assert data.shape == (7, 7)
    with pytest.raises(InputError, match=r"imu\.csv:9: 5 columns"):
        _read(p)


def test_periodic_comments_keep_line_numbers_and_find_faults(tmp_path: Path) -> None:
    rows = []
    for i in range(1, 3001):
        if i % 100 == 0:
            rows.append(f"# marker {i}")
        rows.append(f"{0.01 * i:.2f},0.1,0.2,0.3,0,0,-9.8")
    p = _write(tmp_path, HEADER + "\n".join(rows) + "\n")
    blocks = list(iter_numeric_csv(p, 7, skip_header=1, names=IMU, time_col=0, chunk_bytes=8192))
    lines = np.concatenate([b.lines for b in blocks])
    data = np.concatenate([b.data for b in blocks])
    assert data.shape == (3000, 7)
    # line of row i (1-based): 1 header + i rows + the comments before it
    i = np.arange(1, 3001)
    assert np.array_equal(lines, 1 + i + i // 100)
    rows[2020] = rows[2020].replace(",0.2,", ",x,")
    p = _write(tmp_path, HEADER + "\n".join(rows) + "\n")
    with pytest.raises(InputError, match=r"imu\.csv:2022: column 3 \(gy_radps\) is 'x'"):
        _read(p, chunk_bytes=8192)
