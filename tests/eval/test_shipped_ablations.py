"""The shipped ablation files plan and validate against the real config model; smoke.yaml runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fusionkit.study.ablate import cmd_ablate, load_ablation, plan_runs

ROOT = Path(__file__).resolve().parents[2]
ABLATIONS = sorted((ROOT / "configs" / "ablations").glob("*.yaml"))


def _bases(path: Path) -> list[Path]:
    import yaml

    data = yaml.safe_load(path.read_text())
    out = [path.parent / data["base"]]
    out += [
        path.parent / v["base"]
        for v in data.get("variants") or []
        if isinstance(v, dict) and v.get("base")
    ]
    return out


def _need_bases(path: Path) -> None:
    missing = [str(p.resolve().relative_to(ROOT)) for p in _bases(path) if not p.exists()]
    assert not missing, f"{path.name}: base config(s) not in the repository: {', '.join(missing)}"


def test_ablation_files_are_shipped():
    assert {p.name for p in ABLATIONS} >= {"paper_table3.yaml", "smoke.yaml"}


@pytest.mark.parametrize("path", ABLATIONS, ids=[p.name for p in ABLATIONS])
def test_shipped_ablation_plans_and_validates(path):
    _need_bases(path)
    from fusionkit.config.loader import load_config_data

    abl = load_ablation(path)
    runs = plan_runs(abl)
    n_seeds = sum(len(sp.seeds) for sp in abl.splits) if abl.splits else len(abl.seeds)
    assert len(runs) == len(abl.variants) * n_seeds
    seeds_by_variant: dict[str, list] = {}
    for r in runs:
        seeds_by_variant.setdefault(r.variant, []).append((r.split, r.seed))
        if r.seed is None:  # a real drive: one run per variant (and split)
            continue
        assert r.data["seed"] == r.seed
        sim = (r.data.get("inputs") or {}).get("simulate")
        if sim is not None:
            assert sim["seed"] == r.seed
    assert len({tuple(s) for s in seeds_by_variant.values()}) == 1  # paired seeds
    for label in seeds_by_variant:  # every variant is a valid config
        r = next(x for x in runs if x.variant == label)
        load_config_data(r.data, r.base_dir, source=f"{path.name}:{label}")


def test_paper_table3_is_table_iii():
    path = ROOT / "configs" / "ablations" / "paper_table3.yaml"
    _need_bases(path)
    abl = load_ablation(path)
    assert abl.seeds == list(range(1, 21))
    labels = [v.label for v in abl.variants]
    assert labels == [
        "fixed k2=12.35e-6",
        "fixed k2=10.35e-6",
        "undamped",
        "adaptive",
        "adaptive odometer=update",
        "adaptive no odometer",
        "conventional loosely coupled (undamped.yaml)",
        "adaptive with Table III gains only",
        "fixed w0=0.06",
        "scheduled",
    ]
    assert abl.common == ["outages=[[285, 305], [418, 438]]"]
    import yaml

    k2 = [
        yaml.safe_load(v.overrides[0].split("=", 1)[1])["params"]["k2_per_m"]
        for v in abl.variants[:2]
    ]
    assert k2 == [12.35e-6, 10.35e-6]


def test_smoke_ablation_runs_the_pipeline(tmp_path):
    path = ROOT / "configs" / "ablations" / "smoke.yaml"
    _need_bases(path)
    rc = cmd_ablate(path, tmp_path / "smoke", workers=2, progress=False)
    summary = json.loads((tmp_path / "smoke" / "summary.json").read_text())
    assert rc == 0, summary["failed"]
    assert summary["n_runs"] == 4 and summary["n_failed"] == 0
    rows = {(s["variant"], s["window"], s["metric"]): s for s in summary["summary"]}
    assert rows[("adaptive", "all", "rms_h_m")]["n"] == 2
    assert rows[("undamped", "all", "rms_h_m")]["n"] == 2
