"""The process pool and a Dask LocalCluster run the *real* runner (fusionkit's navigator, no fake)
on a small ablation and give byte-identical results and summaries."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fusionkit.study.ablate import cmd_ablate

ROOT = Path(__file__).resolve().parents[2]


def test_pool_and_dask_give_identical_summaries_with_the_real_runner(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason="dask.distributed is not installed (extra: distributed)")
    abl = tmp_path / "small.yaml"
    abl.write_text(
        f"name: small\nbase: {ROOT / 'configs' / 'paper_adaptive.yaml'}\n"
        # 200 s of the paper drive, one outage inside it, 1 Hz output: seconds per run
        "set: [inputs.simulate.duration_s=200, 'outages=[[185, 195]]', output.rate_hz=1]\n"
        "seeds: [1]\n"
        "variants:\n  - label: adaptive\n  - label: undamped\n    set: [pipeline.damping.name=none]\n"
    )
    assert cmd_ablate(abl, tmp_path / "pool", workers=2, progress=False) == 0
    assert cmd_ablate(abl, tmp_path / "dask", backend="dask", workers=2, progress=False) == 0
    for name in ("results.csv", "summary.json"):
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name
    summary = json.loads((tmp_path / "pool" / "summary.json").read_text())
    text = json.dumps(summary)
    # real navigation numbers, not a fake's: the outage errors are there and differ by variant
    rows = (tmp_path / "pool" / "results.csv").read_text().splitlines()
    assert len(rows) > 4 and "adaptive" in text and "undamped" in text
    adaptive = {r.split(",", 3)[3] for r in rows[1:] if r.startswith("adaptive")}
    undamped = {r.split(",", 3)[3] for r in rows[1:] if r.startswith("undamped")}
    assert adaptive and undamped and adaptive != undamped
    assert json.loads((tmp_path / "dask" / "session.json").read_text())["backend"] == "dask"
