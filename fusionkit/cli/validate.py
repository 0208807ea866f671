"""``fusionkit validate``: what a file is, and everything that would stop it from running.

A file is one of three kinds, told apart by its top-level keys (after ``extends``):

- an **ablation** (``base:`` with ``variants:``/``grid:``/``seeds:``, :mod:`fusionkit.study.ablate`),
- a **scenario** (``segments:`` / ``start:``, :mod:`fusionkit.sim.trajectory`),
- a **run config** (everything else, :mod:`fusionkit.config.loader`).

Each is validated against its own model. A run config is then checked for what a run needs,
without reading any data: the input files exist, the simulated scenario is valid, and the
assembled pipeline's streams are given (an aiding source's stream, the alignment's
:meth:`~fusionkit.plugin.Alignment.streams_needed`). Every problem is reported, one line each,
not only the first.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fusionkit.config.yamlio import Document, format_path
from fusionkit.errors import InputError

__all__ = ["KINDS", "Checked", "file_kind", "check_file", "check_run_document"]

#: The kinds of file ``validate`` knows, as it names them.
KINDS = ("run config", "scenario", "ablation")

_SCENARIO_KEYS = frozenset(
    {"segments", "start", "prologue", "repeat", "ramp_s", "roll_from_lateral", "stop_s"}
)
_RUN_KEYS = frozenset({"inputs", "pipeline", "filter", "output", "sensors", "outages", "outage_protocol"})


@dataclass
class Checked:
    """The outcome of checking one file: its kind, what was checked, and every problem found."""

    kind: str
    problems: list[str] = field(default_factory=list)
    detail: str = ""  #: e.g. "3 variants"


def file_kind(data: Any) -> str:
    """``"ablation"``, ``"scenario"`` or ``"run config"`` from a document's top-level keys."""
    if not isinstance(data, dict):
        return "run config"
    keys = set(data)
    if keys & _SCENARIO_KEYS and not keys & {"inputs", "pipeline"}:
        return "scenario"  # (a scenario has sensors: too)
    if keys & _RUN_KEYS:
        return "run config"
    from fusionkit.study.ablate import ABLATION_KEYS

    if "base" in keys and keys <= set(ABLATION_KEYS):
        return "ablation"
    if keys & _SCENARIO_KEYS:
        return "scenario"
    if "base" in keys and keys & {"variants", "grid", "seeds"}:
        return "ablation"  # with a misspelt key: the ablation loader names it
    return "run config"


def _lines(exc: InputError) -> list[str]:
    return [line for line in str(exc).splitlines() if line.strip()] or ["bad input"]


def _file_problems(doc: Document) -> list[str]:
    """Every input file a run config names that does not exist (no data is read)."""
    out: list[str] = []
    inputs = doc.data.get("inputs") if isinstance(doc.data, dict) else None
    if not isinstance(inputs, dict):
        return out
    for stream, entry in inputs.items():
        if not isinstance(entry, dict):
            continue
        for key in ("path", "scenario", "tag_path"):
            value = entry.get(key)
            if not isinstance(value, str) or not value:
                continue
            p = Path(value).expanduser()
            p = p if p.is_absolute() else doc.base_dir / p
            loc = ("inputs", stream, key)
            if not p.exists():
                out.append(f"{doc.where(loc)}: {format_path(loc)}: file not found: {p}")
            elif p.is_dir():
                out.append(f"{doc.where(loc)}: {format_path(loc)}: is a directory, expected a file: {p}")
    return out


def _needs_problems(loaded: Any) -> list[str]:
    """The streams the assembled pipeline reads that the config does not give."""
    from fusionkit.engine.assembly import assemble

    cfg = loaded.model
    doc = loaded.doc
    if cfg.inputs.simulate is not None:
        return []  # a simulation gives every stream
    fields = type(cfg.inputs).model_fields
    given = {n for n in fields if n != "simulate" and getattr(cfg.inputs, n) is not None}
    try:
        asm = assemble(cfg, loaded.registry, doc.base_dir)
    except InputError as exc:
        return _lines(exc)
    out = []
    for key, src in asm.aiding.items():
        if src.stream and src.stream != "reference" and src.stream not in given:
            loc = ("pipeline", "aiding", key)
            out.append(
                f"{doc.where(loc)}: {format_path(loc)}: plugin {cfg.pipeline.aiding[key].name!r} reads the "
                f"{src.stream} stream, but inputs.{src.stream} is not given"
            )
    for stream in asm.alignment.streams_needed():
        if stream not in given:
            where = ("pipeline", "alignment")
            out.append(
                f"{doc.where(where)}: {format_path(where)}: {cfg.pipeline.alignment.name!r} with these "
                f"params needs the {stream} stream, but inputs.{stream} is not given"
                + (
                    "; give it or choose another heading (pipeline.alignment.params.heading: "
                    "gnss_course | config | gyrocompass)"
                    if stream == "magnetometer"
                    else ""
                )
            )
    return out


def check_run_document(doc: Document, disable: Iterable[str] = ()) -> list[str]:
    """Every problem of a resolved run-config document: the model, the files, the pipeline's needs."""
    from fusionkit.config.loader import LoadedConfig, registry_for, validate_data

    if not isinstance(doc.data, dict):
        return [f"{doc.where(())}: expected a mapping at the top level"]
    problems = _file_problems(doc)
    try:
        registry = registry_for(doc.data, disable)
        loaded = LoadedConfig(validate_data(doc, registry), doc, registry)
    except InputError as exc:
        return _lines(exc) + problems
    sim = loaded.model.inputs.simulate
    if sim is not None and Path(sim.scenario).exists():
        from fusionkit.sim.trajectory import load_scenario

        try:
            load_scenario(sim.scenario, list(sim.set))
        except InputError as exc:
            problems += _lines(exc)
    return problems + _needs_problems(loaded)


def _check_ablation(path: Path, overrides: list[str], disable: Iterable[str]) -> Checked:
    from fusionkit.config.loader import resolve_document
    from fusionkit.study.ablate import load_ablation

    try:
        abl = load_ablation(path, overrides)
    except InputError as exc:
        return Checked("ablation", _lines(exc))
    cli = [o for o in overrides if not o.startswith("ablation.")]
    problems: list[str] = []
    seed = abl.seeds[0] if abl.seeds else None
    for var in abl.variants:
        ovr = [*abl.common, *cli, *var.overrides, *([f"seed={seed}"] if seed is not None else [])]
        try:
            doc = resolve_document(var.base or abl.base, ovr)
            found = check_run_document(doc, disable)
        except InputError as exc:
            found = _lines(exc)
        problems += [f"{path}: variant {var.label!r}: {line}" for line in found]
    n = len(abl.variants)
    return Checked("ablation", problems, f"{n} variant{'s' if n != 1 else ''}")


def check_file(path: Path | str, overrides: Iterable[str] = (), disable: Iterable[str] = ()) -> Checked:
    """Check one file of any kind; never raises :class:`InputError` (its lines are the problems)."""
    from fusionkit.config.yamlio import apply_overrides, load_document

    path = Path(path)
    overrides = list(overrides)
    try:
        raw = load_document(path)
    except InputError as exc:
        return Checked("run config", _lines(exc))
    kind = file_kind(raw.data)
    if kind == "ablation":
        return _check_ablation(path, overrides, disable)
    try:
        doc = apply_overrides(raw, overrides)
    except InputError as exc:
        return Checked(kind, _lines(exc))
    if kind == "scenario":
        from fusionkit.sim.trajectory import load_scenario

        try:
            load_scenario(path, overrides)
        except InputError as exc:
            return Checked(kind, _lines(exc))
        return Checked(kind)
    return Checked(kind, check_run_document(doc, disable))
