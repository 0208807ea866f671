"""The ablation engine: planning, caching, resume after a kill, failures, Dask, summaries.

The runs use fake run functions (tests/eval/fk_eval_fakes.py) so that the engine is
tested in seconds; they score synthetic trajectories with the real metrics.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import fk_eval_fakes
import pytest
import yaml

from fusionkit.errors import InputError
from fusionkit.study.ablate import (
    _yaml_value,
    cmd_ablate,
    config_digest,
    load_ablation,
    plan_runs,
    run_hash,
)

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
FAKE = "fk_eval_fakes:fake_runner"


def make_ablation(tmp: Path, seeds=(1, 2, 3), fail_seeds=(), die_seeds=(), variants=None) -> Path:
    """A base config and an ablation over two variants x seeds in ``tmp``."""
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "imu.csv").write_text("t,gx_radps\n0,0\n")
    (tmp / "scen.yaml").write_text("duration_s: 60\n")
    base = {
        "seed": 0,
        "fake": {
            "scale": 1.0,
            "control_dir": str(tmp / "ctl"),
            "fail_seeds": list(fail_seeds),
            "die_seeds": list(die_seeds),
        },
        "outages": [[10, 20], [40, 50]],
        "inputs": {"imu": {"path": "imu.csv"}, "simulate": {"scenario": "scen.yaml"}},
    }
    (tmp / "base.yaml").write_text(yaml.safe_dump(base))
    abl = {
        "name": "fake",
        "base": "base.yaml",
        "seeds": list(seeds),
        "variants": variants
        or [
            {"label": "small", "set": ["fake.scale=0.5"]},
            {"label": "big", "set": [{"fake.scale": 2.0}]},
        ],
    }
    (tmp / "abl.yaml").write_text(yaml.safe_dump(abl, sort_keys=False))
    return tmp / "abl.yaml"


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def run_jsons(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")}


@pytest.fixture(autouse=True)
def _pinned_code_digest(monkeypatch):
    """Other people may edit fusionkit while these tests run: pin the code part of the hashes."""
    monkeypatch.setenv("FUSIONKIT_ABLATE_CODE_DIGEST", "tests-eval")


# ------------------------------------------------------------------------------ the file


@pytest.mark.parametrize(
    "value",
    [
        12.35e-6,
        1e-5,
        0.0205,
        3,
        -2.5,
        True,
        None,
        "adaptive",
        [[285, 305], [418, 438]],
        {"name": "fixed", "params": {"k1_per_s": 0.0205, "k2_per_m": 1e-5}},
    ],
)
def test_override_values_round_trip_through_yaml(value):
    assert yaml.safe_load(_yaml_value(value)) == value


def test_grid_variants_labels_and_seed_forms(tmp_path):
    (tmp_path / "base.yaml").write_text("seed: 0\n")
    (tmp_path / "a.yaml").write_text(
        "base: base.yaml\n"
        "seeds: {start: 5, count: 3}\n"
        "variants: [{label: fixed, set: [x=1]}, {label: adaptive}]\n"
        "grid:\n"
        "  - {axis: k2, path: pipeline.damping.params.k2_per_m, values: [12.35e-6, 10.35e-6]}\n"
        "  - axis: odo\n"
        "    values: [{label: 'on'}, {label: 'off', set: ['odo.role=none']}]\n"
    )
    abl = load_ablation(tmp_path / "a.yaml")
    assert abl.seeds == [5, 6, 7]
    labels = [v.label for v in abl.variants]
    assert len(labels) == 2 * 2 * 2
    assert labels[0] == "fixed/k2=1.235e-05/odo=on"
    assert labels[-1] == "adaptive/k2=1.035e-05/odo=off"
    first = abl.variants[0].overrides
    assert first[0] == "x=1" and yaml.safe_load(first[1].split("=", 1)[1]) == 12.35e-6
    assert abl.variants[-1].overrides[-1] == "odo.role=none"
    # seeds as {start, stop}, a count, and ablation.* overrides from the command line
    assert load_ablation(tmp_path / "a.yaml", ["ablation.seeds=3"]).seeds == [0, 1, 2]
    assert load_ablation(tmp_path / "a.yaml", ["ablation.seeds={start: 1, stop: 3}"]).seeds == [
        1,
        2,
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("base: base.yaml\nseed: [1]\n", r"a.yaml:2: seed: unknown key, expected one of name"),
        ("seeds: [1]\n", r"a.yaml:1: base: required"),
        ("base: nothere.yaml\n", r"base: file not found"),
        ("base: base.yaml\nseeds: [1, 1]\n", r"a.yaml:2: seeds: duplicate seeds"),
        (
            "base: base.yaml\nvariants: [{label: a}, {label: a}]\n",
            r"variant label 'a' is used twice",
        ),
        (
            "base: base.yaml\nvariants: [{label: a, set: [novalue]}]\n",
            r"a.yaml:2: variants\[0\].set\[0\]: expected 'dotted.path=value'",
        ),
        (
            "base: base.yaml\ngrid: [{axis: k, values: [1, 2]}]\n",
            r"grid\[0\].values\[0\]: expected \{label",
        ),
    ],
)
def test_ablation_file_errors_name_file_and_line(tmp_path, text, message):
    (tmp_path / "base.yaml").write_text("seed: 0\n")
    (tmp_path / "a.yaml").write_text(text)
    with pytest.raises(InputError, match=message) as info:
        load_ablation(tmp_path / "a.yaml")
    assert "\n" not in str(info.value)


def test_plan_pairs_seeds_and_hashes_configs_and_inputs(tmp_path):
    path = make_ablation(tmp_path, seeds=(1, 2))
    abl = load_ablation(path)
    runs = plan_runs(abl)
    assert [(r.variant, r.seed) for r in runs] == [
        ("small", 1),
        ("small", 2),
        ("big", 1),
        ("big", 2),
    ]
    for r in runs:  # --set seed=N and inputs.simulate.seed=N, the same list for every variant
        assert r.data["seed"] == r.seed and r.data["inputs"]["simulate"]["seed"] == r.seed
    assert len({r.hash for r in runs}) == 4
    assert set(runs[0].inputs) == {"imu.path", "simulate.scenario"}
    # same config -> same hash; a changed input file -> a new hash
    again = plan_runs(load_ablation(path))
    assert [r.hash for r in again] == [r.hash for r in runs]
    (tmp_path / "imu.csv").write_text("t,gx_radps\n0,1\n")
    changed = plan_runs(load_ablation(path))
    assert all(a.hash != b.hash for a, b in zip(runs, changed))
    assert run_hash(runs[0].data, runs[0].base_dir)[0] != runs[0].hash


def test_hash_changes_with_the_code(tmp_path, monkeypatch):
    import fusionkit.study.ablate as ablate

    path = make_ablation(tmp_path, seeds=(1,))
    before = [r.hash for r in plan_runs(load_ablation(path))]
    monkeypatch.setenv("FUSIONKIT_ABLATE_CODE_DIGEST", "edited")
    after = [r.hash for r in plan_runs(load_ablation(path))]
    assert all(a != b for a, b in zip(before, after))
    monkeypatch.delenv("FUSIONKIT_ABLATE_CODE_DIGEST")
    digest = ablate.code_digest()  # the real one: sha256 of the sources, computed once
    assert len(digest) == 64 and ablate.code_digest() == digest
    monkeypatch.setattr(ablate, "_CODE_DIGEST", ["edited source"])
    assert ablate.code_digest() == "edited source"


def test_bad_override_fails_before_running(tmp_path):
    path = make_ablation(tmp_path)
    with pytest.raises(
        InputError, match=r"variant 'small': --set nodots: expected dotted.path=value"
    ):
        cmd_ablate(path, tmp_path / "out", overrides=["nodots"], runner=FAKE, progress=False)


def test_option_errors(tmp_path):
    path = make_ablation(tmp_path)
    with pytest.raises(InputError, match=r"--backend ray: expected pool or dask"):
        cmd_ablate(path, tmp_path / "o", backend="ray", runner=FAKE, progress=False)
    with pytest.raises(InputError, match=r"--scheduler: needs --backend dask"):
        cmd_ablate(path, tmp_path / "o", scheduler="tcp://x:1", runner=FAKE, progress=False)
    with pytest.raises(InputError, match=r"--workers 0"):
        cmd_ablate(path, tmp_path / "o", workers=0, runner=FAKE, progress=False)


# ------------------------------------------------------------------------------ running


def test_pool_runs_cache_and_a_repeat_costs_nothing(tmp_path):
    path = make_ablation(tmp_path)
    out = tmp_path / "out"
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 0
    n_calls = fk_eval_fakes.calls(tmp_path / "ctl")
    assert sum(n_calls.values()) == 6 and set(n_calls.values()) == {1}
    first = (out / "results.csv").read_bytes(), (out / "summary.json").read_bytes()
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 0
    assert fk_eval_fakes.calls(tmp_path / "ctl") == n_calls  # nothing ran again
    assert ((out / "results.csv").read_bytes(), (out / "summary.json").read_bytes()) == first
    session = json.loads((out / "session.json").read_text())
    assert session["cached"] == 6 and session["new"] == 0
    # the run JSONs are keyed by the config digest the runner saw
    recs = run_jsons(out)
    assert len(recs) == 6 and all(r["status"] == "ok" for r in recs.values())
    assert {config_digest(r.data) for r in plan_runs(load_ablation(path))} == set(n_calls)


def test_results_rows_and_summary_equal_the_per_run_results(tmp_path):
    path = make_ablation(tmp_path, seeds=(1, 2, 3, 4))
    out = tmp_path / "out"
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 0
    recs = run_jsons(out)
    rows = read_csv(out / "results.csv")
    assert list(rows[0]) == ["variant", "seed", "run_hash", "window", "t0", "t1", "metric", "value"]
    # every row is exactly the value in its run's report
    for row in rows:
        rep = recs[row["run_hash"]]["report"]["metrics"]
        if row["window"] == "all":
            want = (
                rep["whole"][row["metric"]]
                if not row["metric"].startswith("counts.")
                else recs[row["run_hash"]]["report"]["counts"][row["metric"][7:]]
            )
        elif row["window"] == "pooled":
            want = rep["pooled"][row["metric"]]
        else:
            w = rep["windows"][int(row["window"])]
            assert float(row["t0"]) == w["t0"] and float(row["t1"]) == w["t1"]
            want = w[row["metric"]]
        got = float(row["value"])
        assert (want is None and math.isnan(got)) or got == want
    # 2 variants x 4 seeds x (2 windows + pooled + all)
    assert {(r["variant"], r["seed"]) for r in rows} == {
        (v, str(s)) for v in ("small", "big") for s in (1, 2, 3, 4)
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_runs"] == 8 and summary["n_failed"] == 0
    by_key = {(s["variant"], s["window"], s["metric"]): s for s in summary["summary"]}
    for variant in ("small", "big"):
        hashes = [r.hash for r in plan_runs(load_ablation(path)) if r.variant == variant]
        for window in ("0", "1"):
            for metric in ("rms_n_m", "rms_vn_mps", "end_h_m", "drift_pct"):
                vals = [
                    recs[h]["report"]["metrics"]["windows"][int(window)][metric] for h in hashes
                ]
                s = by_key[(variant, window, metric)]
                mean = sum(vals) / len(vals)
                std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1))
                assert s["n"] == 4
                assert s["mean"] == pytest.approx(mean, rel=1e-12)
                assert s["std"] == pytest.approx(std, rel=1e-9)
                assert s["min"] == min(vals) and s["max"] == max(vals)
        vals = [recs[h]["report"]["metrics"]["whole"]["rms_h_m"] for h in hashes]
        assert by_key[(variant, "all", "rms_h_m")]["mean"] == pytest.approx(
            sum(vals) / 4, rel=1e-12
        )
    md = (out / "summary.md").read_text()
    s = by_key[("big", "0", "rms_n_m")]
    assert f"| big | 0 | 10–20 | 4 | {s['mean']:.4g} ± {s['std']:.2g} |" in md


def test_a_failing_run_is_recorded_and_the_others_finish(tmp_path):
    path = make_ablation(tmp_path, seeds=(1, 2, 3), fail_seeds=(2,))
    out = tmp_path / "out"
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 1
    recs = run_jsons(out)
    bad = [r for r in recs.values() if r["status"] == "error"]
    assert len(bad) == 2 and {r["seed"] for r in bad} == {2}
    assert bad[0]["error"] == "RuntimeError: injected failure for seed 2"  # one line
    assert sum(r["status"] == "ok" for r in recs.values()) == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_failed"] == 2 and {f["variant"] for f in summary["failed"]} == {
        "small",
        "big",
    }
    assert "## Failed runs" in (out / "summary.md").read_text()
    assert {r["seed"] for r in read_csv(out / "results.csv")} == {"1", "3"}
    # a repeat does not retry failures, unless asked to
    before = sum(fk_eval_fakes.calls(tmp_path / "ctl").values())
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 1
    assert sum(fk_eval_fakes.calls(tmp_path / "ctl").values()) == before
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False, retry_failed=True) == 1
    assert sum(fk_eval_fakes.calls(tmp_path / "ctl").values()) == before + 2


def test_a_run_that_kills_its_worker_is_isolated(tmp_path):
    path = make_ablation(tmp_path, seeds=(1, 2, 3), die_seeds=(2,))
    out = tmp_path / "out"
    assert (
        cmd_ablate(path, out, workers=2, runner="fk_eval_fakes:dying_runner", progress=False) == 1
    )
    recs = run_jsons(out)
    bad = [r for r in recs.values() if r["status"] == "error"]
    assert {r["seed"] for r in bad} == {2} and len(bad) == 2
    assert "worker process died" in bad[0]["error"]
    assert sum(r["status"] == "ok" for r in recs.values()) == 4
    assert not list((out / "runs").glob(".*"))  # no markers or temporary files left


def _spawn(path: Path, out: Path, workers: int = 2) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT)]))
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fusionkit.study.ablate",
            str(path),
            "--out",
            str(out),
            "--runner",
            FAKE,
            "--workers",
            str(workers),
            "--quiet",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        text=True,
    )


def _wait_for_runs(out: Path, n: int, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    t0 = time.monotonic()
    while len(list((out / "runs").glob("*.json"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.02)


def _alive_in_group(pgid: int) -> list[int]:
    """Processes of a process group that are neither gone nor zombies."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d.name))
    return out


@pytest.mark.parametrize(
    ("sig", "group"),
    [(signal.SIGKILL, True), (signal.SIGINT, True), (signal.SIGKILL, False)],
    ids=["SIGKILL-group", "SIGINT-group", "SIGKILL-main-only"],
)
def test_killed_ablation_resumes_and_matches_an_uninterrupted_one(tmp_path, sig, group):
    seeds = tuple(range(1, 9))  # 2 variants x 8 seeds = 16 runs
    path = make_ablation(tmp_path, seeds=seeds)
    ctl = tmp_path / "ctl"
    ctl.mkdir()
    (ctl / "sleep_s").write_text("0.25")
    out = tmp_path / "out"
    proc = _spawn(path, out)
    try:
        _wait_for_runs(out, 4, proc)
    finally:
        if group:
            os.killpg(proc.pid, sig)  # the whole group, as Ctrl-C or a kill -9 of the job would
        else:
            os.kill(proc.pid, sig)  # only the ablation process: its workers must notice and exit
    _, err = proc.communicate(timeout=30)
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        assert "interrupted" in err and "run the same command again to resume" in err
    else:
        assert proc.returncode == -signal.SIGKILL
    t_kill = time.monotonic()
    while sys.platform.startswith("linux") and _alive_in_group(proc.pid):
        assert time.monotonic() - t_kill < 10.0, "orphaned workers did not exit"
        time.sleep(0.05)
    finished = {p.stem for p in (out / "runs").glob("*.json")}
    assert 4 <= len(finished) < 16
    assert not (out / "results.csv").exists()
    digest = {r.hash: config_digest(r.data) for r in plan_runs(load_ablation(path))}
    calls_before = fk_eval_fakes.calls(ctl)
    (ctl / "sleep_s").unlink()
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 0
    calls_after = fk_eval_fakes.calls(ctl)
    for h in finished:  # finished runs were not redone
        assert calls_after[digest[h]] == calls_before[digest[h]] == 1
    # every unfinished run ran exactly once more
    for h in set(digest) - finished:
        assert calls_after[digest[h]] == calls_before.get(digest[h], 0) + 1
    # identical to an uninterrupted ablation of the same configs
    fresh = tmp_path / "fresh"
    assert cmd_ablate(path, fresh, workers=2, runner=FAKE, progress=False) == 0
    for name in ("results.csv", "summary.json", "summary.md"):
        assert (out / name).read_bytes() == (fresh / name).read_bytes(), name


def test_dask_local_cluster_gives_the_pool_results(tmp_path):
    pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (extra: distributed)"
    )
    path = make_ablation(tmp_path, seeds=(1, 2))
    assert cmd_ablate(path, tmp_path / "pool", workers=2, runner=FAKE, progress=False) == 0
    assert (
        cmd_ablate(path, tmp_path / "dask", backend="dask", workers=2, runner=FAKE, progress=False)
        == 0
    )
    for name in ("results.csv", "summary.json"):
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes()
    pids = {r["hash"]: r for r in run_jsons(tmp_path / "dask").values()}
    assert len(pids) == 4
    assert json.loads((tmp_path / "dask" / "session.json").read_text())["backend"] == "dask"


def test_dask_missing_is_one_clear_line(tmp_path, monkeypatch):
    path = make_ablation(tmp_path, seeds=(1,))
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(
        InputError, match=r"^--backend dask: dask.distributed is not installed; pip install"
    ):
        cmd_ablate(path, tmp_path / "o", backend="dask", runner=FAKE, progress=False)


def test_module_command_line(tmp_path):
    path = make_ablation(tmp_path, seeds=(1,))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT)]))
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "fusionkit.study.ablate",
            str(path),
            "--out",
            str(tmp_path / "o"),
            "--runner",
            FAKE,
            "--workers",
            "1",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    assert "2 runs (2 run now, 0 cached, 0 failed)" in res.stderr
    assert "ablate [" in res.stderr  # the progress line
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "fusionkit.study.ablate",
            str(tmp_path / "nope.yaml"),
            "--out",
            str(tmp_path / "o"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "nope.yaml: file not found" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_workers_that_cannot_start_stop_the_ablation_with_a_clear_error(tmp_path, monkeypatch):
    from fusionkit.study.ablate import AblationError

    path = make_ablation(tmp_path / "abl", seeds=(1, 2, 3))
    (tmp_path / "fk_eval_exit_on_import.py").write_text("import os\nos._exit(5)\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # the spawned workers inherit sys.path
    t0 = time.monotonic()
    with pytest.raises(AblationError, match=r"worker processes died before running anything"):
        cmd_ablate(
            path, tmp_path / "out", workers=2, runner="fk_eval_exit_on_import:run", progress=False
        )
    assert time.monotonic() - t0 < 20.0
    assert not list((tmp_path / "out" / "runs").glob("*.json"))


# ------------------------------------------------------------------------------ protocols


def _protocol_ablation(tmp: Path, **extra) -> Path:
    path = make_ablation(
        tmp,
        variants=[
            {"label": "small", "set": ["fake.scale=0.5"]},
            {"label": "big", "set": ["fake.scale=2.0"]},
            {"label": "small again", "set": ["fake.scale=0.5", "fake.unused=1"]},
        ],
    )
    abl = yaml.safe_load(path.read_text())
    abl.pop("seeds")
    abl.update({"splits": {"tune": {"seeds": "1-3"}, "score": {"seeds": "4-6"}}, "baseline": "big"})
    abl.update(extra)
    path.write_text(yaml.safe_dump(abl, sort_keys=False))
    return path


def test_splits_paired_differences_and_identical_variants(tmp_path):
    path = _protocol_ablation(tmp_path)
    out = tmp_path / "out"
    assert cmd_ablate(path, out, workers=2, runner=FAKE, progress=False) == 0
    rows = read_csv(out / "results.csv")
    expected = {("tune", "1"), ("tune", "2"), ("tune", "3"), ("score", "4"), ("score", "5"), ("score", "6")}
    assert {(r["split"], r["seed"]) for r in rows} == expected
    doc = json.loads((out / "summary.json").read_text())
    proto = doc["protocol"]
    assert proto["baseline"] == "big" and [s["name"] for s in proto["splits"]] == ["tune", "score"]
    # the paired difference of window 0's max_h_m on the score split, from results.csv by hand
    val = {(r["variant"], r["seed"]): float(r["value"]) for r in rows
           if r["split"] == "score" and r["window"] == "0" and r["metric"] == "max_h_m"}  # fmt: skip
    d = [val[("small", s)] - val[("big", s)] for s in ("4", "5", "6")]
    p = next(x for x in proto["paired"] if x["split"] == "score" and x["variant"] == "small"
             and x["window"] == "0" and x["metric"] == "max_h_m")  # fmt: skip
    assert p["n"] == 3 and p["mean"] == pytest.approx(sum(d) / 3) and p["wins"] == sum(x < 0 for x in d)
    allw = next(x for x in proto["paired"] if x["split"] == "score" and x["variant"] == "small"
                and x["window"] == "all windows" and x["metric"] == "max_h_m")  # fmt: skip
    assert allw["n"] == 6  # 3 seeds x 2 windows
    # "small again" changes a key the run ignores: flagged identical, per split, with the reason
    groups = [g for g in proto["identical"] if g["split"] == "score"]
    assert [g["variants"] for g in groups] == [["small", "small again"]]
    assert "fake.unused" in groups[0]["why"][0]
    md = (out / "summary.md").read_text()
    assert "## Split `tune`: seeds 1..3 (3)" in md and "## Paired differences against `big`" in md
    assert "## Identical variants" in md and "- `big`: `fake.scale=2.0`" in md


def test_split_and_baseline_errors(tmp_path):
    path = _protocol_ablation(tmp_path / "a", splits={"tune": {"seeds": [1, 2]}, "score": {"seeds": [2, 3]}})
    with pytest.raises(InputError, match=r"splits tune and score share seeds \[2\]"):
        load_ablation(path)
    path = _protocol_ablation(tmp_path / "b", baseline="huge")
    with pytest.raises(InputError, match=r"abl\.yaml:\d+: baseline: 'huge' is not a variant label"):
        load_ablation(path)
    path = _protocol_ablation(tmp_path / "c", splits={"tune": {"seeds": "3-1"}})
    with pytest.raises(InputError, match=r"splits\.tune\.seeds: expected 'FIRST-LAST'"):
        load_ablation(path)


def test_without_a_protocol_summary_json_keeps_its_shape(tmp_path):
    path = make_ablation(tmp_path)
    out = tmp_path / "out"
    assert cmd_ablate(path, out, workers=1, runner=FAKE, progress=False) == 0
    assert "protocol" not in json.loads((out / "summary.json").read_text())
    assert read_csv(out / "results.csv")[0].keys() == {
        "variant", "seed", "run_hash", "window", "t0", "t1", "metric", "value"}  # fmt: skip
    assert "## Variants and their overrides" in (out / "summary.md").read_text()


def test_identical_variants_without_damping_are_explained():
    from fusionkit.study.ablate import Run, _why_identical

    def run(h, damping, odometer):
        aiding = {"gps": {"name": "gps"}, "odometer": odometer}
        return Run("v", 1, h, {"pipeline": {"damping": {"name": damping}, "aiding": aiding}}, Path("."), {})

    odo = {"name": "odometer", "params": {"role": "damping"}}
    undamped = run("a", "none", odo)
    no_odometer = run("b", "maneuver_adaptive", None)
    why = _why_identical(undamped, no_odometer)
    assert why.startswith("neither run damps") and "`pipeline.damping.name`" in why
    damped = _why_identical(run("c", "fixed", odo), run("d", "maneuver_adaptive", odo))
    assert "neither run damps" not in damped
    assert _why_identical(undamped, undamped) == "the same resolved config: the overrides change nothing"
