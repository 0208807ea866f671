"""Parquet / Feather in (``format: parquet``) and out (``output.format: parquet``): the same numbers
as the native CSV, the same checks with FILE:ROW messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
import pyarrow.feather as feather  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from fusionkit_builtins.readers import ColumnarReader, CsvParams, FusionkitCsvReader  # noqa: E402

from fusionkit.errors import InputError  # noqa: E402
from fusionkit.io.csvio import NATIVE_COLUMNS  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _imu_csv(path: Path, n: int = 5000) -> np.ndarray:
    rng = np.random.default_rng(1)
    t = np.arange(1, n + 1) * 0.01
    a = np.column_stack([t, rng.normal(0, 0.01, (n, 3)), rng.normal(0, 0.1, (n, 3)) + [0, 0, -9.81]])
    with open(path, "w") as fh:
        fh.write(",".join(NATIVE_COLUMNS["imu"][0]) + "\n")
        for row in a:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    return a


def _to_columnar(a: np.ndarray, names: tuple[str, ...], path: Path, order: list[int] | None = None) -> None:
    idx = order or list(range(len(names)))
    table = pa.table({names[j]: a[:, j] for j in idx})
    if path.suffix == ".feather":
        feather.write_feather(table, str(path), chunksize=1024)
    else:
        pq.write_table(table, str(path), row_group_size=1024)


@pytest.mark.parametrize("suffix", [".parquet", ".feather"])
def test_columnar_imu_equals_the_native_csv(tmp_path, suffix):
    a = _imu_csv(tmp_path / "imu.csv")
    names = NATIVE_COLUMNS["imu"][0]
    # columns in another order: found by name
    _to_columnar(a, names, tmp_path / f"imu{suffix}", order=[3, 0, 2, 1, 6, 5, 4])
    ref = list(FusionkitCsvReader(CsvParams()).iter_blocks(tmp_path / "imu.csv", "imu", 2048))
    got = list(ColumnarReader(CsvParams()).iter_blocks(tmp_path / f"imu{suffix}", "imu", 2048))
    for key in ("gyro_radps", "acc_mps2"):
        r = np.concatenate([b.columns[key] for b in ref])
        g = np.concatenate([b.columns[key] for b in got])
        assert np.array_equal(r, g)
    assert np.array_equal(np.concatenate([b.t for b in ref]), np.concatenate([b.t for b in got]))


def test_columnar_gps_keeps_nan_std_and_converts_degrees(tmp_path):
    names = (*NATIVE_COLUMNS["gps"][0], *NATIVE_COLUMNS["gps"][1])
    n = 50
    a = np.column_stack(
        [np.arange(n) * 1.0, np.full(n, 44.8), np.full(n, 20.4), np.full(n, 100.0), np.zeros((n, 3)),
         np.full(n, 9.0), np.full(n, 1.2), np.full((n, 3), 0.02), np.full(n, np.nan)]
    )  # fmt: skip
    _to_columnar(a, names, tmp_path / "gps.parquet")
    d = ColumnarReader(CsvParams()).read(tmp_path / "gps.parquet", "gps")
    assert np.allclose(np.degrees(d.columns["lat_rad"]), 44.8) and np.isnan(d.columns["vel_std_mps"]).all()
    assert np.allclose(d.columns["pos_std_m"], 0.02)


def test_columnar_time_error_names_file_and_row(tmp_path):
    a = _imu_csv(tmp_path / "imu.csv", 3000)
    a[2500, 0] = a[2499, 0]  # a repeated time stamp, row 2501
    path = tmp_path / "imu.parquet"
    _to_columnar(a, NATIVE_COLUMNS["imu"][0], path)
    with pytest.raises(InputError) as err:
        ColumnarReader(CsvParams()).read(path, "imu")
    msg = str(err.value)
    assert msg.startswith(f"{path}:2501: time t=") and "repeats line 2500" in msg, msg


def test_columnar_missing_column_is_named(tmp_path):
    a = _imu_csv(tmp_path / "imu.csv", 100)
    names = NATIVE_COLUMNS["imu"][0]
    pq.write_table(
        pa.table({n: a[:, j] for j, n in enumerate(names) if n != "az_mps2"}), str(tmp_path / "i.parquet")
    )
    with pytest.raises(InputError, match="az_mps2"):
        ColumnarReader(CsvParams()).read(tmp_path / "i.parquet", "imu")


def test_parquet_trajectory_holds_the_csv_numbers(tmp_path):
    from fusionkit.engine.recorder import _DECIMALS
    from fusionkit.engine.run import run_config
    from fusionkit.io.textout import format_fixed

    sets = [
        "inputs.simulate.duration_s=200",
        "output.states=false",
        "output.events=false",
        "output.gains=false",
    ]
    cfg = ROOT / "configs" / "bench.yaml"
    run_config(cfg, sets, tmp_path / "csv")
    run_config(cfg, [*sets, "output.format=parquet"], tmp_path / "pq")
    assert not (tmp_path / "pq" / "trajectory.csv").exists()
    table = pq.read_table(str(tmp_path / "pq" / "trajectory.parquet"))
    names = table.column_names
    text = (tmp_path / "csv" / "trajectory.csv").read_bytes()
    assert text.split(b"\n", 1)[0].decode() == ",".join(names)
    nums = np.column_stack([table[c].to_numpy() for c in names[:-1]])
    modes = table["mode"].to_pylist()
    mode_names = sorted(set(modes))
    codes = np.array([mode_names.index(m) for m in modes])
    assert format_fixed(nums, _DECIMALS, codes, mode_names) == text.split(b"\n", 1)[1]
