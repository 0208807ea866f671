"""``fusionkit ablate``: many runs of one config, varied by ``--set`` overrides and seeds.

An ablation file (reference: ``docs/ablations.md``)::

    name: paper_table3
    base: ../paper_adaptive.yaml           # run config, relative to this file
    set: ["outages=[[285, 305], [418, 438]]"]   # applied to every run
    seeds: {start: 1, count: 20}           # or [1, 2, 3] or {start: 1, stop: 21} or 20 (= 0..19)
    variants:                              # list of labelled override sets
      - {label: adaptive}
      - label: undamped
        set: [pipeline.damping.name=none]
    grid:                                  # cartesian product, crossed with the variants
      - axis: k2
        path: pipeline.damping.params.k2_per_m
        values: [12.35e-6, 10.35e-6]
      - axis: odometer
        values: [{label: "on"}, {label: "off", set: [...]}]

Every run is one ``(variant, seed)``: the base config resolved with the ablation's
``set``, the command line's ``--set``, the variant's and grid's sets and
``seed=N`` (plus ``inputs.simulate.seed=N`` when the inputs are simulated), so
the seeds are paired across variants. Runs execute in a process pool
(persistent workers, all cores by default) or on Dask, and each run's result
is cached as ``DIR/runs/<hash>.json``, where the hash is the sha256 of the
resolved config, of the input files it names and of the fusionkit version: a
killed ablation resumes where it stopped and a repeated one costs nothing.
Results: ``DIR/results.csv`` (tidy, a row per run x window x metric),
``DIR/summary.md`` and ``DIR/summary.json`` (mean/std over seeds).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import itertools
import json
import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from fusionkit import __version__
from fusionkit.errors import InputError
from fusionkit.io.jsonio import jsonable

__all__ = [
    "AblationError",
    "Variant",
    "Ablation",
    "Run",
    "load_ablation",
    "plan_runs",
    "config_digest",
    "code_digest",
    "run_hash",
    "execute_runs",
    "collect_results",
    "summarize",
    "write_outputs",
    "cmd_ablate",
    "main",
]

Runner = Callable[..., Mapping[str, Any]]
#: A runner: a callable ``(data, base_dir, out_dir=None) -> report``, a ``"module:function"``
#: string, or ``None`` for :func:`fusionkit.engine.run.run_data`.
RunnerSpec = Runner | str | None

#: Keys of an ablation file.
ABLATION_KEYS = (
    "name",
    "description",
    "base",
    "set",
    "seeds",
    "variants",
    "grid",
    "summary",
    "splits",
    "baseline",
)
#: Up to this many outage windows per run, the paired table has a row per window.
MAX_PAIRED_WINDOWS = 4
#: Metrics of the paired-difference table (summary.md), per outage window.
PAIRED_METRICS = (("max_h_m", "max horiz [m]"), ("rms_h_m", "horiz RMS [m]"))
#: How many times a broken process pool (a worker died) is restarted before the rest fail.
MAX_POOL_RESTARTS = 3
#: Default metric columns of summary.md (all metrics are in results.csv and summary.json).
SUMMARY_WINDOW_METRICS = (
    ("rms_n_m", "N RMS [m]"),
    ("rms_e_m", "E RMS [m]"),
    ("rms_vn_mps", "VN RMS [m/s]"),
    ("rms_ve_mps", "VE RMS [m/s]"),
    ("max_h_m", "max horiz [m]"),
    ("end_h_m", "end horiz [m]"),
    ("drift_pct", "drift [%]"),
)
SUMMARY_RUN_METRICS = (
    ("rms_h_m", "horiz RMS [m]"),
    ("rms_v_m", "vert RMS [m]"),
    ("rms_vn_mps", "VN RMS [m/s]"),
    ("rms_ve_mps", "VE RMS [m/s]"),
    ("rms_roll_deg", "roll RMS [deg]"),
    ("rms_pitch_deg", "pitch RMS [deg]"),
    ("rms_yaw_deg", "yaw RMS [deg]"),
)
RESULT_COLUMNS = ("variant", "seed", "run_hash", "window", "t0", "t1", "metric", "value")


# ============================================================================ the ablation file


@dataclass(frozen=True)
class Variant:
    """One labelled set of overrides (a variant crossed with one point of the grid)."""

    label: str
    overrides: tuple[str, ...] = ()
    base: Path | None = None  #: a different base config for this variant (default: the ablation's)


@dataclass(frozen=True)
class Split:
    """One protocol split (``splits.tune``, ``splits.score``): its seeds and its overrides."""

    name: str
    seeds: tuple[int | None, ...]
    overrides: tuple[str, ...] = ()


@dataclass
class Ablation:
    """A parsed ablation file."""

    path: Path
    name: str
    base: Path
    common: list[str]
    variants: list[Variant]
    seeds: list[int | None]
    description: str = ""
    window_metrics: list[tuple[str, str]] = field(
        default_factory=lambda: list(SUMMARY_WINDOW_METRICS)
    )
    run_metrics: list[tuple[str, str]] = field(default_factory=lambda: list(SUMMARY_RUN_METRICS))
    splits: list[Split] = field(default_factory=list)  #: empty: one split, the top-level seeds
    baseline: str | None = None  #: the variant the paired differences are taken against


@dataclass
class Run:
    """One planned run: a variant at a seed, resolved."""

    variant: str
    seed: int | None
    hash: str
    data: dict[str, Any]
    base_dir: Path
    inputs: dict[str, str]
    split: str = ""  #: the protocol split ("" without splits)


def _yaml_value(v: Any) -> str:
    """A value as YAML flow text that ``yaml.safe_load`` reads back equal (for ``--set``)."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return ".nan"
        if math.isinf(v):
            return ".inf" if v > 0 else "-.inf"
        s = repr(v)
        if "e" in s and "." not in s.split("e")[0]:
            mant, ex = s.split("e")
            s = f"{mant}.0e{ex}"
        if "e" in s and s.split("e")[1][:1] not in "+-":
            mant, ex = s.split("e")
            s = f"{mant}e+{ex}"
        return s
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, Mapping):
        return (
            "{" + ", ".join(f"{json.dumps(str(k))}: {_yaml_value(x)}" for k, x in v.items()) + "}"
        )
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_yaml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as an override value")


def _fmt_label_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple, Mapping)):
        return _yaml_value(v).replace('"', "")
    return str(v)


def _sets(value: Any, where: str) -> list[str]:
    """``set:`` as a list of ``path=value`` strings (strings or one-key mappings) or a mapping."""
    if value is None:
        return []
    if isinstance(value, Mapping):
        return [f"{k}={_yaml_value(v)}" for k, v in value.items()]
    if not isinstance(value, list):
        raise InputError(
            f"{where}: expected a list of 'dotted.path=value' strings, found {value!r}"
        )
    out: list[str] = []
    for i, item in enumerate(value):
        if isinstance(item, str):
            if "=" not in item:
                raise InputError(f"{where}[{i}]: expected 'dotted.path=value', found {item!r}")
            out.append(item)
        elif isinstance(item, Mapping):
            out.extend(f"{k}={_yaml_value(v)}" for k, v in item.items())
        else:
            raise InputError(f"{where}[{i}]: expected 'dotted.path=value', found {item!r}")
    return out


def _seeds(value: Any, where: str) -> list[int | None]:
    if value is None:
        return [None]
    if isinstance(value, str):  # "1-20": 1 to 20 inclusive
        a, sep, b = value.partition("-")
        if not sep or not a.strip().isdigit() or not b.strip().isdigit() or int(b) < int(a):
            raise InputError(f"{where}: expected 'FIRST-LAST' (inclusive), found {value!r}")
        return list(range(int(a), int(b) + 1))
    if isinstance(value, bool):
        raise InputError(
            f"{where}: expected a list of integers or {{start, count|stop}}, found {value!r}"
        )
    if isinstance(value, int):
        if value < 1:
            raise InputError(f"{where}: expected a positive number of seeds, found {value}")
        return list(range(value))
    if isinstance(value, Mapping):
        extra = set(value) - {"start", "stop", "count"}
        if extra:
            raise InputError(
                f"{where}.{sorted(extra)[0]}: unknown key, expected start, stop or count"
            )
        start = value.get("start", 0)
        if ("stop" in value) == ("count" in value):
            raise InputError(f"{where}: give exactly one of stop (exclusive) or count")
        stop = value["stop"] if "stop" in value else start + value["count"]
        if (
            not all(isinstance(x, int) and not isinstance(x, bool) for x in (start, stop))
            or stop <= start
        ):
            raise InputError(f"{where}: expected integers with start < stop, found {dict(value)!r}")
        return list(range(start, stop))
    if isinstance(value, list) and value:
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in value):
            raise InputError(f"{where}: seeds must be integers, found {value!r}")
        if len(set(value)) != len(value):
            raise InputError(f"{where}: duplicate seeds in {value!r}")
        return list(value)
    raise InputError(
        f"{where}: expected a list of integers or {{start, count|stop}}, found {value!r}"
    )


def _metric_cols(
    value: Any, where: str, default: Sequence[tuple[str, str]]
) -> list[tuple[str, str]]:
    if value is None:
        return list(default)
    known = dict(default)
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise InputError(f"{where}: expected a list of metric names, found {value!r}")
    return [(str(m), known.get(str(m), str(m))) for m in value]


def load_ablation(path: Path | str, overrides: Iterable[str] = ()) -> Ablation:
    """Read an ablation file.

    Parameters
    ----------
    path : Path
        The ablation YAML (``extends:`` is followed; ``base`` is relative to the file).
    overrides : iterable of str
        ``ablation.dotted.path=value`` pairs applied to the ablation file itself
        (e.g. ``ablation.seeds=[1,2]``); other overrides are ignored here.

    Raises
    ------
    InputError
        ``FILE:LINE: dotted.path: what is wrong``.
    """
    from fusionkit.config.yamlio import apply_overrides, load_document

    path = Path(path)
    doc = load_document(path)
    own = [o[len("ablation.") :] for o in overrides if o.startswith("ablation.")]
    if own:
        doc = apply_overrides(doc, own)
    data = doc.data
    if not isinstance(data, dict):
        raise InputError(f"{doc.where(())}: expected a mapping at the top level")
    for key in data:
        if key not in ABLATION_KEYS:
            raise InputError(
                f"{doc.where((key,))}: {key}: unknown key, "
                f"expected one of {', '.join(ABLATION_KEYS)}"
            )
    if not isinstance(data.get("base"), str):
        raise InputError(
            f"{doc.where(('base',))}: base: required, the run config (relative to this file)"
        )
    base = Path(data["base"])
    if not base.is_absolute():
        base = (path.resolve().parent / base).resolve()
    if not base.exists():
        raise InputError(f"{doc.where(('base',))}: base: file not found: {base}")
    common = _sets(data.get("set"), f"{doc.where(('set',))}: set")
    seeds = _seeds(data.get("seeds"), f"{doc.where(('seeds',))}: seeds")

    variants: list[Variant] = []
    raw_variants = data.get("variants")
    if raw_variants is not None:
        if not isinstance(raw_variants, list) or not raw_variants:
            raise InputError(f"{doc.where(('variants',))}: variants: expected a non-empty list")
        for i, v in enumerate(raw_variants):
            where = f"{doc.where(('variants', i))}: variants[{i}]"
            if isinstance(v, str):
                v = {"label": v}
            if not isinstance(v, Mapping) or not isinstance(v.get("label"), (str, int, float)):
                raise InputError(f"{where}: expected {{label: NAME, set: [...]}}, found {v!r}")
            extra = set(v) - {"label", "set", "base", "description"}
            if extra:
                raise InputError(
                    f"{where}.{sorted(extra)[0]}: unknown key, expected label, set or base"
                )
            vbase = None
            if v.get("base") is not None:
                if not isinstance(v["base"], str):
                    raise InputError(f"{where}.base: expected a config file name")
                vbase = Path(v["base"])
                if not vbase.is_absolute():
                    vbase = (path.resolve().parent / vbase).resolve()
                if not vbase.exists():
                    raise InputError(f"{where}.base: file not found: {vbase}")
            variants.append(
                Variant(str(v["label"]), tuple(_sets(v.get("set"), f"{where}.set")), vbase)
            )

    axes: list[list[Variant]] = []
    raw_grid = data.get("grid")
    if raw_grid is not None:
        if not isinstance(raw_grid, list) or not raw_grid:
            raise InputError(f"{doc.where(('grid',))}: grid: expected a non-empty list of axes")
        for i, ax in enumerate(raw_grid):
            where = f"{doc.where(('grid', i))}: grid[{i}]"
            if not isinstance(ax, Mapping):
                raise InputError(f"{where}: expected {{axis, path?, values}}, found {ax!r}")
            extra = set(ax) - {"axis", "path", "values"}
            if extra:
                raise InputError(
                    f"{where}.{sorted(extra)[0]}: unknown key, expected axis, path or values"
                )
            name = ax.get("axis")
            values = ax.get("values")
            if not isinstance(name, str) or not name:
                raise InputError(f"{where}.axis: required, the axis name")
            if not isinstance(values, list) or not values:
                raise InputError(f"{where}.values: expected a non-empty list")
            points: list[Variant] = []
            for j, val in enumerate(values):
                wj = f"{doc.where(('grid', i, 'values', j))}: grid[{i}].values[{j}]"
                if isinstance(ax.get("path"), str):
                    points.append(
                        Variant(
                            f"{name}={_fmt_label_value(val)}", (f"{ax['path']}={_yaml_value(val)}",)
                        )
                    )
                elif isinstance(val, Mapping) and "label" in val:
                    extra = set(val) - {"label", "set"}
                    if extra:
                        raise InputError(
                            f"{wj}.{sorted(extra)[0]}: unknown key, expected label or set"
                        )
                    points.append(
                        Variant(f"{name}={val['label']}", tuple(_sets(val.get("set"), f"{wj}.set")))
                    )
                else:
                    raise InputError(
                        f"{wj}: expected {{label, set}} (or give the axis a path), found {val!r}"
                    )
            axes.append(points)

    combos: list[Variant] = []
    heads = variants or [Variant("", ())]
    for head in heads:
        for pts in itertools.product(*axes) if axes else [()]:
            parts = [head.label] + [p.label for p in pts]
            label = "/".join(p for p in parts if p) or "base"
            ovr = head.overrides + tuple(o for p in pts for o in p.overrides)
            combos.append(Variant(label, ovr, head.base))
    seen: set[str] = set()
    for c in combos:
        if c.label in seen:
            raise InputError(f"{doc.where(('variants',))}: variant label {c.label!r} is used twice")
        seen.add(c.label)

    splits = _splits(data.get("splits"), seeds, doc, data)
    baseline = data.get("baseline")
    if baseline is not None:
        if str(baseline) not in seen:
            raise InputError(
                f"{doc.where(('baseline',))}: baseline: {baseline!r} is not a variant label "
                f"(labels: {', '.join(sorted(seen))})"
            )
        baseline = str(baseline)

    summ = data.get("summary") or {}
    if not isinstance(summ, Mapping) or set(summ) - {"window_metrics", "run_metrics"}:
        raise InputError(
            f"{doc.where(('summary',))}: summary: expected {{window_metrics, run_metrics}}"
        )
    return Ablation(
        path=path,
        name=str(data.get("name") or path.stem),
        base=base,
        common=common,
        variants=combos,
        seeds=seeds,
        description=str(data.get("description") or ""),
        window_metrics=_metric_cols(
            summ.get("window_metrics"), "summary.window_metrics", SUMMARY_WINDOW_METRICS
        ),
        run_metrics=_metric_cols(
            summ.get("run_metrics"), "summary.run_metrics", SUMMARY_RUN_METRICS
        ),
        splits=splits,
        baseline=baseline,
    )


def _splits(value: Any, seeds: list[int | None], doc: Any, data: Mapping[str, Any]) -> list[Split]:
    """``splits: {tune: {seeds, set}, score: {seeds, set}}`` (a split without seeds takes the
    top-level ``seeds``). Seeds of two simulated splits may not overlap."""
    if value is None:
        return []
    where = f"{doc.where(('splits',))}: splits"
    if not isinstance(value, Mapping) or not value:
        raise InputError(f"{where}: expected a mapping {{tune: {{seeds, set}}, score: {{...}}}}")
    out: list[Split] = []
    for name, spec in value.items():
        w = f"{doc.where(('splits', name))}: splits.{name}"
        if spec is None:
            spec = {}
        if not isinstance(spec, Mapping) or set(spec) - {"seeds", "set", "description"}:
            raise InputError(f"{w}: expected {{seeds, set}}, found {spec!r}")
        sd = _seeds(spec["seeds"], f"{w}.seeds") if "seeds" in spec else list(seeds)
        out.append(Split(str(name), tuple(sd), tuple(_sets(spec.get("set"), f"{w}.set"))))
    for i, a in enumerate(out):
        for b in out[i + 1 :]:
            common = sorted(x for x in set(a.seeds) & set(b.seeds) if x is not None)
            if common and not (a.overrides or b.overrides):
                raise InputError(
                    f"{where}: splits {a.name} and {b.name} share seeds {common[:5]} and differ in "
                    "nothing else: a score split must not reuse the tune split's data"
                )
    return out


# ============================================================================ hashing and planning


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str, allow_nan=True)


def config_digest(data: Mapping[str, Any]) -> str:
    """sha256 of a resolved config's data (JSON with sorted keys)."""
    return hashlib.sha256(_canonical(data).encode()).hexdigest()


_FILE_HASHES: dict[tuple[str, float, int], str] = {}


def _file_sha256(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return "missing"
    key = (str(path), st.st_mtime, st.st_size)
    if key not in _FILE_HASHES:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _FILE_HASHES[key] = h.hexdigest()
    return _FILE_HASHES[key]


def input_files(data: Mapping[str, Any], base_dir: Path) -> dict[str, Path]:
    """The files a config's inputs name (``inputs.<stream>.path``, ``inputs.simulate.scenario``)."""
    out: dict[str, Path] = {}
    inputs = data.get("inputs") if isinstance(data, Mapping) else None
    if not isinstance(inputs, Mapping):
        return out
    for stream, entry in inputs.items():
        if not isinstance(entry, Mapping):
            continue
        for key in ("path", "scenario", "tag_path"):
            v = entry.get(key)
            if isinstance(v, str) and v:
                p = Path(v).expanduser()
                out[f"{stream}.{key}"] = p if p.is_absolute() else base_dir / p
    return out


_CODE_DIGEST: list[str] = []


def _package_dirs() -> list[Path]:
    """fusionkit's package directory and those of every ``fusionkit`` entry-point plugin."""
    import importlib.util
    from importlib.metadata import entry_points

    import fusionkit

    dirs = {Path(fusionkit.__file__).resolve().parent}
    for ep in entry_points(group="fusionkit"):
        top = ep.value.split(":")[0].split(".")[0]
        try:
            spec = importlib.util.find_spec(top)
        except (ImportError, ValueError):
            continue
        if spec is None:
            continue
        if spec.submodule_search_locations:
            dirs.update(Path(d).resolve() for d in spec.submodule_search_locations)
        elif spec.origin:
            dirs.add(Path(spec.origin).resolve())
    return sorted(dirs)


def code_digest() -> str:
    """sha256 of the Python source of fusionkit and of its entry-point plugins.

    Part of every run's cache key, so that editing the code (not only bumping the
    version) invalidates cached results instead of silently mixing old and new.
    The environment variable ``FUSIONKIT_ABLATE_CODE_DIGEST``, when set, replaces it
    (to keep a cache across edits known not to change results: at your own risk).
    """
    pinned = os.environ.get("FUSIONKIT_ABLATE_CODE_DIGEST")
    if pinned:
        return pinned
    if not _CODE_DIGEST:
        h = hashlib.sha256()
        for d in _package_dirs():
            files = sorted(d.rglob("*.py")) if d.is_dir() else [d]
            for f in files:
                if "__pycache__" in f.parts:
                    continue
                h.update(str(f.relative_to(d.parent)).encode())
                h.update(b"\0")
                h.update(f.read_bytes())
                h.update(b"\0")
        _CODE_DIGEST.append(h.hexdigest())
    return _CODE_DIGEST[0]


def run_hash(data: Mapping[str, Any], base_dir: Path) -> tuple[str, dict[str, str]]:
    """Cache key of one run and the sha256 of each input file.

    The key is the sha256 of ``{"config": data, "inputs": {name: sha256},
    "fusionkit": version, "code": code_digest()}`` as JSON with sorted keys.
    """
    files = {k: _file_sha256(p) for k, p in sorted(input_files(data, base_dir).items())}
    key = _canonical(
        {"config": data, "inputs": files, "fusionkit": __version__, "code": code_digest()}
    )
    return hashlib.sha256(key.encode()).hexdigest(), files


def plan_runs(
    abl: Ablation,
    overrides: Sequence[str] = (),
    resolver: Callable[[Path, list[str]], tuple[dict[str, Any], Path]] | None = None,
) -> list[Run]:
    """Resolve every ``(variant, seed)`` of an ablation, in order (variants outer, seeds inner).

    Override order: the ablation's ``set``, then ``overrides`` (the command
    line's ``--set``, except ``ablation.*``), then the variant's, then
    ``seed=N`` and ``inputs.simulate.seed=N`` (the latter only when the config
    simulates its inputs).
    """
    if resolver is None:
        from fusionkit.config.loader import resolve as resolver_default

        resolver = resolver_default
    cli = [o for o in overrides if not o.startswith("ablation.")]
    runs: list[Run] = []
    splits = abl.splits or [Split("", tuple(abl.seeds))]
    for split in splits:
        for var in abl.variants:
            for seed in split.seeds:
                ovr = [*abl.common, *split.overrides, *cli, *var.overrides]
                if seed is not None:
                    ovr.append(f"seed={seed}")
                try:
                    data, base_dir = resolver(var.base or abl.base, ovr)
                except InputError as exc:
                    raise InputError(f"{abl.path}: variant {var.label!r}: {exc}") from None
                if seed is not None:
                    inp = data.get("inputs") if isinstance(data, dict) else None
                    sim = (inp or {}).get("simulate")
                    if isinstance(sim, dict):
                        sim["seed"] = seed  # == --set inputs.simulate.seed=N
                h, files = run_hash(data, Path(base_dir))
                runs.append(Run(var.label, seed, h, data, Path(base_dir), files, split.name))
    return runs


# ============================================================================ execution


def _get_runner(spec: RunnerSpec) -> Runner:
    if spec is None:
        from fusionkit.engine.run import run_data

        return run_data
    if isinstance(spec, str):
        mod, _, name = spec.partition(":")
        if not name:
            raise InputError(f"--runner {spec}: expected module:function")
        fn: Runner = getattr(importlib.import_module(mod), name)
        return fn
    return spec


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "(no message)"
    line = f"{type(exc).__name__}: {text}"
    return line if len(line) <= 500 else line[:497] + "..."


def _execute(runner_spec: RunnerSpec, data: dict[str, Any], base_dir: str) -> dict[str, Any]:
    """Worker side: run one config, never raise (a failure is a result)."""
    t = time.perf_counter()
    try:
        runner = _get_runner(runner_spec)
        report = runner(data, Path(base_dir), None)
        out = {"status": "ok", "report": jsonable(report)}
    except Exception as exc:  # noqa: BLE001 - a failing run is recorded, it does not stop the others
        out = {"status": "error", "error": _one_line(exc)}
    out["elapsed_s"] = time.perf_counter() - t
    out["worker_pid"] = os.getpid()
    return out


def _warm(runner_spec: RunnerSpec) -> None:
    """Import the runner (and fusionkit's kernels) once per worker."""
    try:
        _get_runner(runner_spec)
        if runner_spec is None:
            import fusionkit.engine.run as engine_run

            warm = getattr(engine_run, "warmup", None)
            if callable(warm):
                warm()
    except Exception:  # noqa: BLE001, S110 - a broken import shows up as each run's error
        pass


def _watch_parent(parent_pid: int, period_s: float = 0.5) -> None:
    """Exit this worker when the ablation process is gone (killed with SIGKILL, say)."""
    while True:
        time.sleep(period_s)
        if os.getppid() != parent_pid:
            os._exit(0)


def _init_worker(runner_spec: RunnerSpec, parent_pid: int | None = None) -> None:
    """Process-pool initializer: the parent handles Ctrl-C, the worker dies with the parent,
    the imports (and numba's cached kernels) are warmed once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_pid is not None:
        import threading

        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    _warm(runner_spec)


class Progress:
    """A plain progress line (``\\r`` updates on a terminal, else a line per 10 %)."""

    def __init__(self, total: int, cached: int, stream: IO[str] | None, workers: int) -> None:
        self.total = total
        self.cached = cached
        self.done = 0
        self.failed = 0
        self.stream = stream
        self.workers = workers
        self.t0 = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._last_decile = -1
        if stream is not None and total:
            self._draw(force=True)

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        self._draw()

    def _draw(self, force: bool = False) -> None:
        if self.stream is None:
            return
        todo = self.total - self.cached
        el = time.perf_counter() - self.t0
        rate = self.done / el * 60.0 if el > 0 and self.done else 0.0
        eta = (todo - self.done) / (rate / 60.0) if rate > 0 else float("nan")
        frac = (self.cached + self.done) / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(round(frac * width))
        line = (
            f"ablate [{bar:<{width}}] {self.cached + self.done}/{self.total} runs"
            f" ({self.cached} cached, {self.failed} failed)  {rate:.1f} runs/min"
            f"  ETA {_dur(eta)}"
        )
        if self.tty:
            self.stream.write("\r" + line)
            self.stream.flush()
        else:
            decile = int(frac * 10)
            if force or decile != self._last_decile:
                self._last_decile = decile
                self.stream.write(line + "\n")
                self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _dur(s: float) -> str:
    if not math.isfinite(s):
        return "--"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _write_json_atomic(path: Path, obj: Any) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(obj, f, allow_nan=False)
    os.replace(tmp, path)


def _read_run(path: Path) -> dict[str, Any] | None:
    try:
        with open(path, encoding="utf-8") as f:
            obj = json.load(f)
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) and obj.get("status") in ("ok", "error") else None


OnResult = Callable[[str, dict[str, Any]], None]


def _terminate_pool(ex: ProcessPoolExecutor) -> None:
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


class AblationError(RuntimeError):
    """The engine itself cannot run (worker processes do not start, ...)."""


_NO_START = (
    "ablate: the worker processes died before running anything (a script that calls "
    "cmd_ablate needs the `if __name__ == '__main__':` guard; or the runner cannot be imported)"
)


def _execute_marked(
    runner_spec: RunnerSpec, data: dict[str, Any], base_dir: str, marker: str
) -> dict[str, Any]:
    """Process-pool side: leave a marker while running, so a run that kills its worker is known."""
    try:
        Path(marker).write_text(str(os.getpid()), encoding="utf-8")
    except OSError:
        pass
    try:
        return _execute(runner_spec, data, base_dir)
    finally:
        Path(marker).unlink(missing_ok=True)


def _marker(runs_dir: Path, h: str) -> Path:
    return runs_dir / f".{h}.running"


def _pool_pass(
    ctx: Any,
    pending: dict[str, tuple[dict[str, Any], str]],
    workers: int,
    runner: RunnerSpec,
    runs_dir: Path,
    on_result: OnResult,
) -> bool:
    """One process pool over ``pending`` (finished runs are popped); True if the pool broke."""
    ex = ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(pending))),
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(runner, os.getpid()),
    )
    broken = False
    try:
        futs = {
            ex.submit(_execute_marked, runner, d, b, str(_marker(runs_dir, h))): h
            for h, (d, b) in pending.items()
        }
        for fut in as_completed(futs):
            h = futs[fut]
            try:
                res = fut.result()
            except BrokenProcessPool:
                broken = True
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable config
                res = {"status": "error", "error": _one_line(exc), "elapsed_s": 0.0}
            pending.pop(h, None)
            on_result(h, res)
    except BaseException:
        _terminate_pool(ex)
        raise
    ex.shutdown(wait=True)
    return broken


def _run_pool(
    tasks: dict[str, tuple[dict[str, Any], str]],
    workers: int,
    runner: RunnerSpec,
    on_result: OnResult,
    runs_dir: Path,
) -> None:
    """Persistent worker processes (spawned); a run that kills its worker is isolated.

    When the pool breaks (a worker died: segfault, out of memory, ``os._exit``), the
    runs that were executing (their marker files remain) are rerun one at a time in
    a pool of their own: one that breaks that pool too is recorded as failed, the
    others continue in a fresh pool.
    """
    ctx = multiprocessing.get_context("spawn")
    pending = dict(tasks)
    passes = 0
    while pending:
        for h in pending:
            _marker(runs_dir, h).unlink(missing_ok=True)
        broken = _pool_pass(ctx, pending, workers, runner, runs_dir, on_result)
        if not broken:
            break
        passes += 1
        suspects = [h for h in pending if _marker(runs_dir, h).exists()]
        if not suspects:
            raise AblationError(_NO_START)
        if passes > MAX_POOL_RESTARTS:
            suspects = list(pending)  # no more parallel retries: each remaining run alone
        for h in suspects:
            _marker(runs_dir, h).unlink(missing_ok=True)
            alone = {h: pending[h]}
            if _pool_pass(ctx, alone, 1, runner, runs_dir, on_result) and h in alone:
                if not _marker(runs_dir, h).exists():
                    raise AblationError(_NO_START)
                _marker(runs_dir, h).unlink(missing_ok=True)
                on_result(
                    h,
                    {
                        "status": "error",
                        "error": "worker process died running this config (BrokenProcessPool)",
                        "elapsed_s": 0.0,
                    },
                )
            pending.pop(h, None)


def _run_dask(
    tasks: dict[str, tuple[dict[str, Any], str]],
    workers: int,
    scheduler: str | None,
    runner: RunnerSpec,
    on_result: OnResult,
) -> None:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError:
        raise InputError(
            "--backend dask: dask.distributed is not installed; "
            "pip install 'fusionkit[distributed]'"
        ) from None
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler)
        else:
            import logging

            import dask

            # dask sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which makes the
            # navigator's many small numpy allocations markedly slower (up to 2x here)
            with dask.config.set(
                {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
            ):
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            client = Client(cluster)
    except OSError as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    try:
        client.run(_warm, runner)
        futs: dict[Any, str] = {}
        submitted = []
        for h, (d, b) in tasks.items():
            f = client.submit(_execute, runner, d, b, key=f"fusionkit-run-{h}", pure=False)
            futs[f.key] = h
            submitted.append(f)
        for fut, res in dask_completed(submitted, with_results=True, raise_errors=False):
            h = futs[fut.key]
            if isinstance(res, BaseException):
                res = {"status": "error", "error": _one_line(res), "elapsed_s": 0.0}
            on_result(h, res)
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@dataclass
class Session:
    """What one call of :func:`execute_runs` did (timing is here, not in the results)."""

    backend: str
    workers: int
    total: int
    cached: int = 0
    new: int = 0
    failed: int = 0
    wall_s: float = 0.0
    run_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["runs_per_min"] = self.new / self.wall_s * 60.0 if self.wall_s > 0 and self.new else None
        d["mean_run_s"] = self.run_s / self.new if self.new else None
        d["overhead_per_run_s"] = (
            (self.wall_s * self.workers - self.run_s) / self.new if self.new else None
        )
        return d


def execute_runs(
    runs: Sequence[Run],
    out: Path,
    backend: str = "pool",
    scheduler: str | None = None,
    workers: int | None = None,
    runner: RunnerSpec = None,
    progress: IO[str] | None = None,
    retry_failed: bool = False,
) -> Session:
    """Run every run not cached in ``out/runs/`` and cache its result there.

    Parameters
    ----------
    runs : sequence of Run
        From :func:`plan_runs`; runs sharing a hash run once.
    out : Path
        The ablation directory.
    backend : {"pool", "dask"}
    scheduler : str, optional
        Dask scheduler address; ``None`` starts a ``LocalCluster``.
    workers : int, optional
        Worker processes; default all cores.
    runner : callable or "module:function", optional
        The run function ``(data, base_dir, out_dir=None) -> report``;
        default :func:`fusionkit.engine.run.run_data`. Must be picklable (module level).
    progress : text stream, optional
        Where the progress line goes (``None``: silent).
    retry_failed : bool
        Run again the runs cached as failed.
    """
    if backend not in ("pool", "dask"):
        raise InputError(f"--backend {backend}: expected pool or dask")
    if scheduler and backend != "dask":
        raise InputError("--scheduler: needs --backend dask")
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}: expected at least 1")
    nworkers = workers or os.cpu_count() or 1
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    for stale in [*runs_dir.glob(".*.tmp"), *runs_dir.glob(".*.running")]:
        stale.unlink(missing_ok=True)
    unique: dict[str, Run] = {}
    for r in runs:
        unique.setdefault(r.hash, r)
    tasks: dict[str, tuple[dict[str, Any], str]] = {}
    for h, r in unique.items():
        cached = _read_run(runs_dir / f"{h}.json")
        if cached is not None and (cached["status"] == "ok" or not retry_failed):
            continue
        tasks[h] = (r.data, str(r.base_dir))
    sess = Session(backend, nworkers, len(unique), cached=len(unique) - len(tasks))
    bar = Progress(len(unique), sess.cached, progress, nworkers)
    t0 = time.perf_counter()

    def on_result(h: str, res: dict[str, Any]) -> None:
        r = unique[h]
        rec = {
            "hash": h,
            "status": res.get("status", "error"),
            "seed": r.seed,
            "fusionkit": __version__,
            "code": code_digest(),
            "inputs": r.inputs,
            "elapsed_s": float(res.get("elapsed_s", 0.0)),
        }
        if rec["status"] == "ok":
            rec["report"] = res.get("report")
        else:
            rec["error"] = str(res.get("error", "unknown error"))
            sess.failed += 1
        _write_json_atomic(runs_dir / f"{h}.json", rec)
        sess.new += 1
        sess.run_s += rec["elapsed_s"]
        bar.update(rec["status"] == "ok")

    try:
        if tasks:
            if backend == "pool":
                _run_pool(tasks, nworkers, runner, on_result, runs_dir)
            else:
                _run_dask(tasks, nworkers, scheduler, runner, on_result)
    finally:
        sess.wall_s = time.perf_counter() - t0
        bar.close()
    return sess


# ============================================================================ results


def _num_or_none(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None


def _flatten_numbers(obj: Any, prefix: str) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            out.extend(_flatten_numbers(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool) or obj is None:
        out.append((prefix, obj))
    return out


def _report_rows(report: Mapping[str, Any]) -> list[tuple[Any, Any, Any, str, Any]]:
    """(window, t0, t1, metric, value) rows of one run's report."""
    rows: list[tuple[Any, Any, Any, str, Any]] = []
    # the forward metrics, then a smoother's as their own set (metric names prefixed "smoothed.")
    for key, pre in (("metrics", ""), ("metrics_smoothed", "smoothed.")):
        metrics = report.get(key) or {}
        for i, w in enumerate(metrics.get("windows") or []):
            idx = w.get("index", i)
            for k, v in w.items():
                if k in ("index", "t0", "t1"):
                    continue
                if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)):
                    rows.append((idx, w.get("t0"), w.get("t1"), pre + k, v))
        for group, label in (("pooled", "pooled"), ("whole", "all")):
            for k, v in _flatten_numbers(metrics.get(group) or {}, ""):
                rows.append((label, None, None, pre + k, v))
    for k, v in _flatten_numbers(report.get("counts") or {}, "counts"):
        rows.append(("all", None, None, k, v))
    return rows


def _fmt_value(v: Any) -> str:
    if v is None:
        return "nan"
    if isinstance(v, int) and not isinstance(v, bool):
        return str(v)
    f = float(v)
    return repr(f) if math.isfinite(f) else "nan"


def collect_results(
    runs: Sequence[Run], out: Path
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Tidy result rows of the runs (in plan order) from ``out/runs/``, and the failed runs.

    Returns
    -------
    rows : list of dict
        Keys :data:`RESULT_COLUMNS`; ``value`` a float or None.
    failed : list of dict
        ``variant, seed, run_hash, error`` (a run never finished counts as failed too).
    """
    rows: list[dict[str, Any]] = []
    failed: list[dict[str, Any]] = []
    cache: dict[str, dict[str, Any] | None] = {}
    for r in runs:
        if r.hash not in cache:
            cache[r.hash] = _read_run(out / "runs" / f"{r.hash}.json")
        rec = cache[r.hash]
        if rec is None or rec["status"] != "ok":
            err = "not run" if rec is None else rec.get("error", "unknown error")
            failed.append(
                {
                    **({"split": r.split} if r.split else {}),
                    "variant": r.variant,
                    "seed": r.seed,
                    "run_hash": r.hash,
                    "error": err,
                }
            )
            continue
        for window, t0, t1, metric, value in _report_rows(rec.get("report") or {}):
            rows.append(
                {
                    **({"split": r.split} if r.split else {}),
                    "variant": r.variant,
                    "seed": r.seed,
                    "run_hash": r.hash,
                    "window": window,
                    "t0": t0,
                    "t1": t1,
                    "metric": metric,
                    "value": _num_or_none(value),
                }
            )
    return rows, failed


def _mean_std(vals: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and sample std (n - 1), exact sums, scaled so that huge values do not overflow."""
    n = len(vals)
    if not n:
        return None, None
    big = max(abs(v) for v in vals) > 1e150
    scale = max(abs(v) for v in vals) if big else 1.0
    mean = math.fsum(v / scale for v in vals) / n * scale
    if n < 2:
        return mean, None
    dev = (max(abs(v - mean) for v in vals) or 1.0) if big else 1.0
    var = math.fsum(((v - mean) / dev) ** 2 for v in vals) / (n - 1)
    return mean, math.sqrt(var) * dev


def summarize(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Mean, sample std (n-1), min and max over seeds per (variant, window, metric).

    ``n`` counts the runs with a finite value; ``std`` is None for n < 2.
    ``t0``/``t1`` are given when every run had the same window.
    """
    groups: dict[tuple[str, str, str, str], dict[str, Any]] = {}
    for row in rows:
        key = (row.get("split", ""), row["variant"], str(row["window"]), row["metric"])
        g = groups.setdefault(key, {"values": [], "t0": set(), "t1": set()})
        g["t0"].add(row["t0"])
        g["t1"].add(row["t1"])
        if row["value"] is not None:
            g["values"].append(float(row["value"]))
    out = []
    for (split, variant, window, metric), g in groups.items():
        vals = g["values"]
        n = len(vals)
        mean, std = _mean_std(vals)
        out.append(
            {
                **({"split": split} if split else {}),
                "variant": variant,
                "window": window,
                "t0": next(iter(g["t0"])) if len(g["t0"]) == 1 else None,
                "t1": next(iter(g["t1"])) if len(g["t1"]) == 1 else None,
                "metric": metric,
                "n": n,
                "mean": mean,
                "std": std,
                "min": min(vals) if n else None,
                "max": max(vals) if n else None,
            }
        )
    return out


def _cell(s: Mapping[str, Any] | None, n_row: int) -> str:
    if s is None or s["mean"] is None:
        return "–"
    txt = f"{s['mean']:.4g}"
    if s["std"] is not None:
        txt += f" ± {s['std']:.2g}"
    if s["n"] != n_row:
        txt += f" (n={s['n']})"
    return txt


def _seed_text(seeds: Sequence[int | None]) -> str:
    s = [x for x in seeds if x is not None]
    if not s:
        return "none (one run per variant)"
    if s == list(range(s[0], s[0] + len(s))):
        return f"{s[0]}..{s[-1]} ({len(s)})"
    return ", ".join(map(str, s)) + f" ({len(s)})"


def _window_sort_key(w: str) -> tuple[int, int]:
    return (0, int(w)) if w.lstrip("-").isdigit() else (1, 0 if w == "pooled" else 1)


def render_summary_md(
    abl: Ablation,
    summary: Sequence[Mapping[str, Any]],
    failed: Sequence[Mapping[str, Any]],
    n_runs: int,
    protocol: Mapping[str, Any] | None = None,
) -> str:
    """summary.md: the outage-window table (Table III's columns and more), the whole-run table;
    with ``protocol`` (:func:`protocol_summary`) also the paired differences against the
    baseline, per split, each variant's overrides and the variants that came out identical."""
    variants = [v.label for v in abl.variants]
    lines = [f"# Ablation: {abl.name}", ""]
    if abl.description:
        lines += [abl.description.strip(), ""]
    try:
        base = os.path.relpath(abl.base, abl.path.resolve().parent)
    except ValueError:
        base = str(abl.base)
    lines += [
        f"Base config: `{base}` (relative to the ablation file) · seeds: "
        f"{'per split (below)' if abl.splits else _seed_text(abl.seeds)} · "
        f"runs: {n_runs} ({n_runs - len(failed)} ok, {len(failed)} failed)",
        "",
        "Cells: mean ± sample standard deviation over seeds; n = runs with a value.",
        "",
    ]
    if not abl.splits:
        lines += _tables_md(abl, summary, variants, "##")
    else:
        for sp in abl.splits:
            lines += [f"## Split `{sp.name}`: seeds {_seed_text(list(sp.seeds))}", ""]
            if sp.overrides:
                lines += ["Split overrides: " + ", ".join(f"`{o}`" for o in sp.overrides), ""]
            sub = [x for x in summary if x.get("split") == sp.name]
            lines += _tables_md(abl, sub, variants, "###")
    if protocol is not None:
        lines += _protocol_md(abl, protocol)
    if failed:
        lines += ["## Failed runs", ""]
        for f in failed:
            seed = "" if f["seed"] is None else f" seed {f['seed']}"
            split = f" [{f['split']}]" if f.get("split") else ""
            lines.append(f"- {f['variant']}{split}{seed}: `{f['error']}` (runs/{f['run_hash']}.json)")
        lines.append("")
    lines += [
        "Every metric of every run is in `results.csv` (one row per run x window x metric); "
        "these statistics are in `summary.json`.",
        "",
    ]
    return "\n".join(lines)


def _tables_md(
    abl: Ablation, summary: Sequence[Mapping[str, Any]], variants: list[str], level: str
) -> list[str]:
    index = {(s["variant"], s["window"], s["metric"]): s for s in summary}
    lines: list[str] = []
    wcols = abl.window_metrics
    windows_present = sorted(
        {s["window"] for s in summary if s["window"] != "all"}, key=_window_sort_key
    )
    if windows_present:
        lines += [f"{level} Outage windows", ""]
        head = ["variant", "window", "t0–t1 [s]", "n"] + [c for _, c in wcols]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for v in variants:
            for w in windows_present:
                cells = [index.get((v, w, m)) for m, _ in wcols]
                if all(c is None for c in cells):
                    continue
                first = next(c for c in cells if c is not None)
                n_row = max((c["n"] for c in cells if c is not None), default=0)
                if w == "pooled":
                    span = ""
                elif first["t0"] is not None and first["t1"] is not None:
                    span = f"{first['t0']:g}–{first['t1']:g}"
                else:
                    span = "varies"
                lines.append(
                    "| "
                    + " | ".join([v, w, span, str(n_row)] + [_cell(c, n_row) for c in cells])
                    + " |"
                )
        lines.append("")
    rcols = abl.run_metrics
    if any(s["window"] == "all" for s in summary):
        lines += [f"{level} Whole run", ""]
        head = ["variant", "n"] + [c for _, c in rcols]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for v in variants:
            cells = [index.get((v, "all", m)) for m, _ in rcols]
            if all(c is None for c in cells):
                continue
            n_row = max((c["n"] for c in cells if c is not None), default=0)
            lines.append(
                "| " + " | ".join([v, str(n_row)] + [_cell(c, n_row) for c in cells]) + " |"
            )
        lines.append("")
    return lines


# ---- protocol: paired differences, identical variants, overrides --------------------------------


def _flat_config(obj: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            out.update(_flat_config(v, f"{prefix}.{k}" if prefix else str(k)))
    else:
        out[prefix] = obj
    return out


def _why_identical(a: Run, b: Run) -> str:
    """A reason two variants give the same numbers, from their resolved configs."""
    if a.hash == b.hash:
        return "the same resolved config: the overrides change nothing"
    fa, fb = _flat_config(a.data), _flat_config(b.data)
    diff = sorted(
        k
        for k in set(fa) | set(fb)
        if fa.get(k) != fb.get(k) and k not in ("description", "seed")
    )
    reasons = []

    def damping_inert(f: Mapping[str, Any]) -> bool:
        has_odo = any(  # an odometer slot set to null is no odometer
            v is not None
            for k, v in f.items()
            if k == "pipeline.aiding.odometer" or k.startswith("pipeline.aiding.odometer.")
        )
        odo_role = f.get("pipeline.aiding.odometer.params.role", "damping" if has_odo else None)
        return f.get("pipeline.damping.name") in (None, "none") or odo_role != "damping"

    if damping_inert(fa) and damping_inert(fb):
        reasons.append(
            "neither run damps: damping is off, or there is no odometer in the damping role to "
            "give it its reference velocity, so the damping settings never act"
        )
    shown = ", ".join(f"`{k}`" for k in diff[:6]) + (" ..." if len(diff) > 6 else "")
    text = f"the configs differ in {shown or 'nothing that is compared'}"
    return "; ".join(reasons + [text + " and none of it changes a number"])


def protocol_summary(
    abl: Ablation, runs: Sequence[Run], rows: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """Paired differences of every variant against the baseline (per split, per outage window
    and over all windows), the variants with identical results, and each variant's overrides."""
    from fusionkit.study.paired import paired_difference

    baseline = abl.baseline or abl.variants[0].label
    splits = [sp.name for sp in abl.splits] or [""]
    # value[(split, variant, window, metric)][seed]
    val: dict[tuple[str, str, str, str], dict[Any, float | None]] = {}
    for r in rows:
        key = (r.get("split", ""), r["variant"], str(r["window"]), r["metric"])
        val.setdefault(key, {})[r["seed"]] = r["value"]
    windows = sorted(
        {str(r["window"]) for r in rows if str(r["window"]).lstrip("-").isdigit()}, key=int
    )
    paired: list[dict[str, Any]] = []
    for sp in splits:
        for v in abl.variants:
            if v.label == baseline:
                continue
            for metric, _ in PAIRED_METRICS:
                # each window on its own when there are few (a simulated drive's outages); with
                # many (a real drive's protocol) only all windows together, paired by seed x window
                units: list[tuple[str, list[Any]]] = (
                    [(w, [w]) for w in windows] if len(windows) <= MAX_PAIRED_WINDOWS else []
                )
                if len(windows) > 1:
                    units.append(("all windows", windows))
                for wlabel, wins in units:
                    a: list[Any] = []
                    b: list[Any] = []
                    for w in wins:
                        va = val.get((sp, v.label, w, metric), {})
                        vb = val.get((sp, baseline, w, metric), {})
                        for seed in sorted(set(va) & set(vb), key=lambda x: (x is None, x)):
                            a.append(va[seed])
                            b.append(vb[seed])
                    if not a:
                        continue
                    res = paired_difference(a, b)
                    paired.append(
                        {
                            **({"split": sp} if sp else {}),
                            "variant": v.label,
                            "baseline": baseline,
                            "window": wlabel,
                            "metric": metric,
                            **res,
                        }
                    )
    # identical variants: every value of every row equal, split by split
    by_var: dict[tuple[str, str], list[tuple[Any, ...]]] = {}
    for r in rows:
        if str(r["metric"]).startswith("counts."):
            continue
        by_var.setdefault((r.get("split", ""), r["variant"]), []).append(
            (r["seed"], str(r["window"]), r["metric"], r["value"])
        )
    first_run: dict[tuple[str, str], Run] = {}
    for run in runs:
        first_run.setdefault((run.split, run.variant), run)
    identical: list[dict[str, Any]] = []
    for sp in splits:
        labels = [v.label for v in abl.variants if (sp, v.label) in by_var]
        groups: dict[str, list[str]] = {}
        for lab in labels:
            sig = repr(sorted(by_var[(sp, lab)], key=repr))
            groups.setdefault(sig, []).append(lab)
        for g in groups.values():
            if len(g) < 2:
                continue
            why = [
                f"{other}: {_why_identical(first_run[(sp, g[0])], first_run[(sp, other)])}"
                for other in g[1:]
                if (sp, g[0]) in first_run and (sp, other) in first_run
            ]
            identical.append({**({"split": sp} if sp else {}), "variants": g, "why": why})
    overrides = [
        {
            "label": v.label,
            "set": list(v.overrides),
            "base": None if v.base is None else str(v.base),
        }
        for v in abl.variants
    ]
    return {
        "baseline": baseline,
        "interval": "95 % Student-t interval of the mean paired difference",
        "splits": [
            {"name": sp.name, "seeds": list(sp.seeds), "set": list(sp.overrides)}
            for sp in abl.splits
        ],
        "paired": paired,
        "identical": identical,
        "overrides": overrides,
    }


def _num_txt(x: Any, fmt: str = ".3g") -> str:
    return "–" if x is None else format(float(x), fmt)


def _protocol_md(abl: Ablation, proto: Mapping[str, Any]) -> list[str]:
    base = proto["baseline"]
    lines = [
        f"## Paired differences against `{base}`",
        "",
        "Each cell pairs a variant with the baseline on the same seed (and outage window): "
        "mean of (variant - baseline), negative = the variant's error is lower; "
        "95 % CI: Student-t interval of that mean over the paired units; wins: units where "
        "the variant is strictly lower (ties apart).",
        "",
    ]
    head = ["split", "variant", "window", "metric", "n", "mean diff", "95 % CI", "wins"]
    if not abl.splits:
        head = head[1:]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in proto["paired"]:
        ci = (
            "–"
            if p["ci_low"] is None
            else f"[{_num_txt(p['ci_low'], '+.3f')}, {_num_txt(p['ci_high'], '+.3f')}]"
        )
        wins = f"{p['wins']}/{p['n']}" + (f" ({p['ties']} ties)" if p["ties"] else "")
        cells = [p["variant"], str(p["window"]), p["metric"], str(p["n"]),
                 _num_txt(p["mean"], "+.3f"), ci, wins]  # fmt: skip
        if abl.splits:
            cells = [p.get("split", "")] + cells
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if proto["identical"]:
        lines += ["## Identical variants", ""]
        for g in proto["identical"]:
            where = f" (split `{g['split']}`)" if g.get("split") else ""
            lines.append(
                "- " + ", ".join(f"`{x}`" for x in g["variants"])
                + f"{where}: the same numbers in every run"
            )  # fmt: skip
            for w in g["why"]:
                lines.append(f"  - {w}")
        lines.append("")
    lines += ["## Variants and their overrides", ""]
    for o in proto["overrides"]:
        sets = ", ".join(f"`{x}`" for x in o["set"]) or "none"
        extra = f"; base `{Path(o['base']).name}`" if o["base"] else ""
        lines.append(f"- `{o['label']}`: {sets}{extra}")
    lines.append("")
    return lines


def write_outputs(abl: Ablation, runs: Sequence[Run], out: Path) -> tuple[int, int]:
    """Write results.csv, summary.json and summary.md from the cached runs.

    Returns
    -------
    (n_rows, n_failed)
    """
    import csv

    rows, failed = collect_results(runs, out)
    tmp = out / ".results.csv.tmp"
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(RESULT_COLUMNS + (("split",) if abl.splits else ()))
        for r in rows:
            w.writerow(
                [
                    r["variant"],
                    "" if r["seed"] is None else r["seed"],
                    r["run_hash"],
                    r["window"],
                    "" if r["t0"] is None else repr(float(r["t0"])),
                    "" if r["t1"] is None else repr(float(r["t1"])),
                    r["metric"],
                    _fmt_value(r["value"]),
                    *([r.get("split", "")] if abl.splits else []),
                ]
            )
    os.replace(tmp, out / "results.csv")
    summary = summarize(rows)
    doc = {
        "name": abl.name,
        "ablation": str(abl.path),
        "base": str(abl.base),
        "seeds": abl.seeds,
        "variants": [
            {"label": v.label, "set": list(v.overrides), "base": str(v.base or abl.base)}
            for v in abl.variants
        ],
        "common_set": abl.common,
        "n_runs": len(runs),
        "n_ok": len(runs) - len(failed),
        "n_failed": len(failed),
        "failed": failed,
        "summary": summary,
    }
    proto = protocol_summary(abl, runs, rows) if rows else None
    if proto is not None and (abl.splits or abl.baseline):
        doc["protocol"] = proto  # summary.json of an ablation without a protocol is unchanged
    _write_json_atomic(out / "summary.json", doc)
    md = render_summary_md(abl, summary, failed, len(runs), proto)
    (out / ".summary.md.tmp").write_text(md, encoding="utf-8")
    os.replace(out / ".summary.md.tmp", out / "summary.md")
    return len(rows), len(failed)


# ============================================================================ command


def cmd_ablate(
    path: Path,
    out: Path,
    backend: str = "pool",
    scheduler: str | None = None,
    workers: int | None = None,
    overrides: Sequence[str] = (),
    *,
    runner: RunnerSpec = None,
    progress: bool = True,
    retry_failed: bool = False,
    stream: IO[str] | None = None,
) -> int:
    """``fusionkit ablate PATH --out OUT``: plan, run (or reuse), write results and summary.

    Returns
    -------
    int
        0 when every run succeeded, 1 when some runs failed (their errors are in
        summary.md and runs/<hash>.json), 130 when interrupted (rerun to resume).

    Raises
    ------
    InputError
        A bad ablation file, override or option (the CLI exits 2).
    """
    stream = stream if stream is not None else sys.stderr
    out = Path(out)
    abl = load_ablation(Path(path), overrides)
    runs = plan_runs(abl, overrides)
    out.mkdir(parents=True, exist_ok=True)
    try:
        sess = execute_runs(
            runs,
            out,
            backend,
            scheduler,
            workers,
            runner,
            progress=stream if progress else None,
            retry_failed=retry_failed,
        )
    except KeyboardInterrupt:
        done = sum(1 for r in {r.hash for r in runs} if (out / "runs" / f"{r}.json").exists())
        print(
            f"fusionkit ablate: interrupted; {done} of {len({r.hash for r in runs})} runs are "
            f"cached in {out / 'runs'}; run the same command again to resume",
            file=stream,
        )
        return 130
    _write_json_atomic(out / "session.json", sess.as_dict())
    n_rows, n_failed = write_outputs(abl, runs, out)
    info = sess.as_dict()
    speed = f", {info['runs_per_min']:.1f} runs/min" if info["runs_per_min"] else ""
    print(
        f"fusionkit ablate: {len(runs)} runs ({sess.new} run now, {sess.cached} cached, "
        f"{n_failed} failed) "
        f"in {sess.wall_s:.1f} s with {sess.workers} {backend} workers{speed}; "
        f"{out / 'results.csv'} ({n_rows} rows), {out / 'summary.md'}",
        file=stream,
    )
    return 1 if n_failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fusionkit.study.ablate``: the same as ``fusionkit ablate`` plus test/expert options."""
    p = argparse.ArgumentParser(
        prog="python -m fusionkit.study.ablate", description=__doc__.splitlines()[0]
    )
    p.add_argument("file")
    p.add_argument("--out", required=True)
    p.add_argument("--backend", choices=["pool", "dask"], default="pool")
    p.add_argument("--scheduler", default=None)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[])
    p.add_argument(
        "--runner", default=None, help="module:function used instead of fusionkit.engine.run.run_data"
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="run again the runs cached as failed"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    args = p.parse_args(argv)
    try:
        return cmd_ablate(
            Path(args.file),
            Path(args.out),
            args.backend,
            args.scheduler,
            args.workers,
            args.overrides,
            runner=args.runner,
            progress=not args.quiet,
            retry_failed=args.retry_failed,
        )
    except InputError as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
