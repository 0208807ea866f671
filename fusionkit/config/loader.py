"""The run config: YAML -> plain data -> plugins loaded -> validated pydantic model.

One direction, one step per function:

1. :func:`resolve` reads the file with line numbers, follows ``extends:`` and
   applies ``--set`` overrides (:mod:`fusionkit.config.yamlio`).
2. :func:`registry_for` loads the plugins, honouring ``plugins.disable`` and the
   command line's block-list.
3. :func:`config_model` builds the config model from the registry: every slot is a
   discriminated union over the registered components' params models (tag
   ``name``, ``extra="forbid"``); every input stream a union over the readers
   (tag ``format``).
4. :func:`load_config` validates and returns a :class:`LoadedConfig`.

Validators do no I/O. Field names carry units.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, create_model, field_validator, model_validator

from fusionkit.config.yamlio import Document, apply_overrides, format_path, load_document, validate
from fusionkit.errors import InputError
from fusionkit.manager import Registry, get_registry
from fusionkit.plugin import STREAMS

__all__ = [
    "DEFAULT_FORMAT",
    "LoadedConfig",
    "resolve",
    "resolve_document",
    "registry_for",
    "config_model",
    "load_config",
    "validate_data",
]

#: Reader used when ``inputs.<stream>.format`` is not given.
DEFAULT_FORMAT = "fusionkit_csv"

#: Default component per slot (used when the config leaves the slot out and it is installed).
SLOT_DEFAULTS = {
    "imu_model": "spec",
    "mechanization": "stancic_dual_rate",
    "error_model": "stancic15",
    "damping": "maneuver_adaptive",
    "alignment": "two_stage",
}

_FROZEN = ConfigDict(extra="forbid", frozen=True)


class StreamCommon(BaseModel):
    """Options every input stream has, whatever its reader."""

    model_config = _FROZEN

    path: str = Field(description="the file (relative to the config that names it)")
    mounting_rpy_deg: list[float] | list[list[float]] | None = Field(
        None, description="IMU-to-body rotation(s) [roll, pitch, yaw] in degrees, applied in order"
    )
    lever_arm_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="sensor position relative to the IMU, body FRD [m]"
    )
    time_offset_s: float = Field(0.0, description="true time = file time + offset [s]")
    declination_deg: float = Field(0.0, description="magnetic declination (magnetometer) [deg]")


class SimulateInput(BaseModel):
    """Simulated inputs in memory instead of files: ``inputs.simulate``."""

    model_config = _FROZEN

    scenario: str = Field(description="scenario YAML (see configs/scenarios/)")
    seed: int | None = Field(None, description="sensor-noise seed; default: the run's top-level seed")
    duration_s: float | None = Field(
        None, gt=0, description="stop the drive there (longer repeats the segments)"
    )
    set: list[str] = Field(default_factory=list, description="--set pairs applied to the scenario file")


class FilterSettings(BaseModel):
    """The EKF and navigator settings: ``filter``."""

    model_config = _FROZEN

    gate_probability: float = Field(
        0.9999, gt=0.5, lt=1.0, description="innovation gate: chi-square quantile of dim(z) (eq. 12)"
    )
    recovery_rejections: int = Field(
        5, ge=1, description="after this many consecutive rejections of a source, re-open the filter"
    )
    recovery_bridge_s: float = Field(
        60.0,
        gt=0,
        description="a burst of GNSS fixes that jumped off the track is bridged by the INS (no "
        "recovery) for at most this long [s]",
    )
    feedback: Literal["reset", "output"] = Field(
        "reset", description="reset: corrections fed back into the INS; output: INS runs on, output corrected"
    )
    propagation_hz: float = Field(
        4.0, gt=0, description="rate at which the covariance is propagated between aiding epochs [Hz]"
    )
    min_sats: int = Field(4, ge=0, description="fewer satellites than this counts as GPS absent")
    max_pdop: float = Field(10.0, gt=0, description="larger PDOP counts as GPS absent")
    init_pos_std_m: float = Field(5.0, gt=0)
    init_vel_std_mps: float = Field(0.1, gt=0)


class OutputSettings(BaseModel):
    """What a run writes: ``output``."""

    model_config = _FROZEN

    rate_hz: float | None = Field(
        None, gt=0, description="thin trajectory.csv to this rate; default every IMU sample"
    )
    states: bool = Field(True, description="write states.csv (error states and sigmas per epoch)")
    events: bool = Field(True, description="write events.csv (rejections, regime changes)")
    gains: bool = Field(True, description="write gains.csv (damping gains per epoch)")
    format: Literal["csv", "parquet"] = Field(
        "csv",
        description="trajectory file: trajectory.csv (text), or trajectory.parquet (the same columns, "
        "float64 values unrounded; needs pyarrow, the fast extra)",
    )


class PluginSettings(BaseModel):
    model_config = _FROZEN

    disable: list[str] = Field(default_factory=list, description="plugin names not to load")


@dataclass
class LoadedConfig:
    """A validated config with where it came from."""

    model: Any
    doc: Document
    registry: Registry

    @property
    def data(self) -> dict[str, Any]:
        """The validated config as plain JSON-able data (defaults filled in)."""
        return self.model.model_dump(mode="json")


def resolve_document(path: Path | str, overrides: Iterable[str] = ()) -> Document:
    """Read ``path`` (following ``extends``) and apply ``--set`` overrides."""
    return apply_overrides(load_document(path), list(overrides))


def resolve(path: Path | str, overrides: Iterable[str] = ()) -> tuple[dict[str, Any], Path]:
    """The resolved config data (after ``extends`` and ``--set``) and its base directory."""
    doc = resolve_document(path, overrides)
    return doc.data, doc.base_dir


def registry_for(data: dict[str, Any], disable: Iterable[str] = ()) -> Registry:
    """The registry, honouring ``plugins.disable`` in the data and ``disable`` from the CLI."""
    configured = (data.get("plugins") or {}).get("disable") or [] if isinstance(data, dict) else []
    if not isinstance(configured, list):
        configured = []
    # names only: anything else is the config model's error (plugins.disable[i]: a valid string)
    configured = [name for name in configured if isinstance(name, str)]
    return get_registry(disable=[*configured, *disable])


def _slot_members(registry: Registry, slot: str, tag: str = "name") -> dict[str, type[BaseModel]]:
    members = {}
    for spec, provider in registry.specs(slot):
        fields: dict[str, Any] = {
            tag: (Literal[spec.name], Field(spec.name, description=f"{spec.summary} [{provider.dist}]")),
            "params": (spec.params, Field(default_factory=spec.params, description=spec.summary)),
        }
        members[spec.name] = create_model(f"{slot}:{spec.name}", __config__=_FROZEN, **fields)
    return members


def _union(members: list[type[BaseModel]], tag: str) -> Any:
    if not members:
        return None
    if len(members) == 1:
        return members[0]
    return Annotated[Union[tuple(members)], Field(discriminator=tag)]  # noqa: UP007


def _slot_union(registry: Registry, slot: str, tag: str = "name") -> Any:
    return _union(list(_slot_members(registry, slot, tag).values()), tag)


def streams_of(registry: Registry) -> list[str]:
    """The input streams a config may name: fusionkit's (:data:`~fusionkit.plugin.STREAMS`), then
    every further stream a registered reader declares in its ``streams`` (sorted)."""
    extra: set[str] = set()
    for spec, _provider in registry.specs("reader"):
        extra.update(s for s in getattr(spec.factory, "streams", ()) if s not in STREAMS)
    return [*STREAMS, *sorted(extra)]


def _readers_of(registry: Registry, stream: str) -> list[str]:
    names = []
    for spec, _provider in registry.specs("reader"):
        carried = getattr(spec.factory, "streams", None)
        if carried is None or stream in carried:
            names.append(spec.name)
    return names


def _stream_union(registry: Registry, stream: str) -> Any:
    members = []
    for spec, provider in registry.specs("reader"):
        reader_streams = getattr(spec.factory, "streams", None)
        if reader_streams is not None and stream not in reader_streams:
            continue
        extra: dict[str, Any] = {}
        if stream == "imu":
            extra["max_gap_s"] = (
                float,
                Field(
                    10.0,
                    gt=0,
                    description="longest IMU gap the run bridges (integrated over its length, "
                    "warned); a longer one stops the run [s]",
                ),
            )
        members.append(
            create_model(
                f"{stream}:{spec.name}",
                __base__=(StreamCommon, spec.params),
                format=(Literal[spec.name], Field(description=f"{spec.summary} [{provider.dist}]")),  # type: ignore[arg-type]
                **extra,
            )
        )
    if not members:
        return None
    if len(members) == 1:
        return members[0]
    return Annotated[Union[tuple(members)], Field(discriminator="format")]  # noqa: UP007


def _sensors_model() -> Any:
    from fusionkit.nav.sensors import SensorsSpec  # imported here: it pulls numpy in

    return SensorsSpec


def config_model(registry: Registry) -> type[BaseModel]:
    """The run-config model for the installed plugins (cached per registry)."""
    cached = getattr(registry, "_config_model", None)
    if cached is not None:
        return cached

    stream_fields: dict[str, Any] = {}
    for stream in streams_of(registry):
        union = _stream_union(registry, stream)
        if union is not None:
            stream_fields[stream] = (union | None, Field(None, description=f"the {stream} stream"))
    stream_fields["simulate"] = (SimulateInput | None, Field(None, description="simulated inputs"))

    def _inputs_check(self: Any) -> Any:
        if self.simulate is None and getattr(self, "imu", None) is None:
            raise ValueError("give inputs.imu (a file) or inputs.simulate (a scenario)")
        if self.simulate is not None:
            # one source of data: a simulation silently winning over the user's files is the worst
            # outcome (a clean run on simulated data); retarget with inputs.simulate: null
            files = [n for n in type(self).model_fields if n != "simulate" and getattr(self, n) is not None]
            if files:
                raise ValueError(
                    f"inputs.simulate and inputs.{files[0]} are both given: a run reads files or "
                    "simulates, not both; to run on files set inputs.simulate: null "
                    "(--set inputs.simulate=null)"
                )
        return self

    inputs_model = create_model(
        "Inputs",
        __config__=_FROZEN,
        __validators__={"_need_imu": model_validator(mode="after")(_inputs_check)},  # type: ignore[dict-item]
        **stream_fields,
    )

    slot_fields: dict[str, Any] = {}
    for slot in ("imu_model", "mechanization", "error_model", "damping", "alignment"):
        members = _slot_members(registry, slot)
        union = _union(list(members.values()), "name")
        if union is None:
            continue
        default = SLOT_DEFAULTS.get(slot)
        if default in members:
            slot_fields[slot] = (union, Field(default_factory=_default_slot(members[default])))
        else:
            slot_fields[slot] = (union, ...)
    smoother = _slot_union(registry, "smoother")
    if smoother is not None:  # optional: absent (or `name: none`) means no smoothing
        slot_fields["smoother"] = (smoother | None, Field(None, description="post-processing smoother"))
    aiding = _slot_union(registry, "aiding")
    if aiding is not None:
        slot_fields["aiding"] = (dict[str, aiding], Field(default_factory=dict))  # type: ignore[valid-type]
    pipeline_model = create_model("Pipeline", __config__=_FROZEN, **slot_fields)

    def _outages_check(value: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for t0, t1 in value:
            if not t1 >= t0:
                raise ValueError(f"outage [{t0}, {t1}] ends before it starts")
        return value

    model = create_model(
        "RunConfig",
        __config__=_FROZEN,
        __validators__={"_outages": field_validator("outages")(_outages_check)},
        seed=(int, Field(0, description="the run's seed (simulation, Monte Carlo)")),
        inputs=(inputs_model, ...),
        sensors=(_sensors_model(), Field(default_factory=_sensors_model(), description="datasheet figures")),
        outages=(
            list[tuple[float, float]],
            Field(default_factory=list, description="GPS withheld [t0, t1] s"),
        ),
        outage_protocol=(
            dict[str, Any] | list[dict[str, Any]] | None,
            Field(None, description="outages generated by a protocol (or a list of them)"),
        ),
        pipeline=(pipeline_model, Field(default_factory=pipeline_model)),
        filter=(FilterSettings, Field(default_factory=lambda: FilterSettings())),
        output=(OutputSettings, Field(default_factory=lambda: OutputSettings())),
        plugins=(PluginSettings, Field(default_factory=PluginSettings)),
        description=(str, Field("", description="free text")),
    )
    registry._config_model = model  # type: ignore[attr-defined]
    return model


def _default_slot(member: type[BaseModel]) -> Any:
    return lambda: member()


def _prepare(data: Any, registry: Registry | None = None) -> Any:
    """Fill the defaults that tags need before validation (format, aiding name)."""
    if not isinstance(data, dict):
        return data
    data = copy.deepcopy(data)
    inputs = data.get("inputs")
    if isinstance(inputs, dict):
        for stream, entry in inputs.items():
            if not isinstance(entry, dict) or stream == "simulate":
                continue
            if stream in STREAMS or registry is None:
                entry.setdefault("format", DEFAULT_FORMAT)
            else:
                # a plugin's stream: its reader is the default when exactly one carries it
                readers = _readers_of(registry, stream)
                if len(readers) == 1:
                    entry.setdefault("format", readers[0])
    pipeline = data.get("pipeline")
    if isinstance(pipeline, dict):
        for slot, default in SLOT_DEFAULTS.items():
            entry = pipeline.get(slot)
            if (
                isinstance(entry, dict)
                and "name" not in entry
                and (registry is None or default in registry.names(slot))
            ):
                entry["name"] = default  # params alone tune the slot's default plugin
        aiding = pipeline.get("aiding")
        if isinstance(aiding, dict):
            for key, entry in list(aiding.items()):
                if entry is None:
                    del aiding[key]  # `gps: null` removes a source an extended config had
                elif isinstance(entry, dict):
                    entry.setdefault("name", key)
    return data


def _check_names(data: dict[str, Any], doc: Document, registry: Registry) -> None:
    """Unknown plugin names, with the installed choices and their providers (before pydantic)."""
    problems = []

    def check(slot: str, loc: tuple[Any, ...], entry: Any, tag: str = "name") -> None:
        if not isinstance(entry, dict):
            return
        name = entry.get(tag)
        if isinstance(name, str) and name not in registry.names(slot):
            where = loc + (tag,)
            problems.append(
                f"{doc.where(where)}: {format_path(where)}: unknown plugin {name!r}, expected an installed "
                f"{slot} plugin: {registry.choices(slot)}"
            )

    pipeline = data.get("pipeline")
    if isinstance(pipeline, dict):
        for slot in ("imu_model", "mechanization", "error_model", "damping", "alignment", "smoother"):
            check(slot, ("pipeline", slot), pipeline.get(slot))
        aiding = pipeline.get("aiding")
        if isinstance(aiding, dict):
            for key, entry in aiding.items():
                check("aiding", ("pipeline", "aiding", key), entry)
    inputs = data.get("inputs")
    if isinstance(inputs, dict):
        for stream in streams_of(registry):
            check("reader", ("inputs", stream), inputs.get(stream), tag="format")
    if problems:
        raise InputError("\n".join(problems))


def validate_data(doc: Document, registry: Registry) -> Any:
    """Validate a resolved document against the config model of ``registry``."""
    data = _prepare(doc.data, registry)
    if isinstance(data, dict):
        _check_names(data, doc, registry)
    prepared = Document(data, doc.locs, doc.source, doc.base_dir)
    return validate(config_model(registry), prepared)


def load_config(path: Path | str, overrides: Iterable[str] = (), disable: Iterable[str] = ()) -> LoadedConfig:
    """Read, resolve and validate a run config.

    Raises
    ------
    InputError
        One line per problem, ``FILE:LINE: dotted.path: what was expected, what was found``.
    """
    doc = resolve_document(path, overrides)
    if not isinstance(doc.data, dict):
        raise InputError(f"{doc.where(())}: expected a mapping at the top level")
    registry = registry_for(doc.data, disable)
    return LoadedConfig(validate_data(doc, registry), doc, registry)


def load_config_data(
    data: dict[str, Any], base_dir: Path, disable: Iterable[str] = (), source: str = "<config>"
) -> LoadedConfig:
    """Validate already-resolved data (ablation workers, tests)."""
    doc = Document(data, {(): f"{source}:1"}, source, base_dir)
    registry = registry_for(data, disable)
    return LoadedConfig(validate_data(doc, registry), doc, registry)
