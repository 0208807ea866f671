"""Config -> the pipeline's components, built and ready (no data read): :func:`assemble`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fusionkit.errors import PluginError
from fusionkit.plugin import (
    AidingSource,
    Alignment,
    BuildContext,
    DampingPolicy,
    ErrorModel,
    ImuModel,
    Mechanization,
    Smoother,
)

__all__ = ["Assembled", "assemble", "build_context", "declination_deg"]


@dataclass
class Assembled:
    """The components a config names, built and ready (no data read yet)."""

    config: Any
    registry: Any
    ctx: BuildContext
    imu_model: ImuModel
    mechanization: Mechanization
    error_model: ErrorModel
    damping: DampingPolicy
    alignment: Alignment
    aiding: dict[str, AidingSource]
    #: ``pipeline.smoother`` (None when absent or ``none``)
    smoother: Smoother | None = None


def declination_deg(cfg: Any) -> float:
    """Magnetic declination: the magnetometer file's option, or the simulated sensor's spec."""
    if cfg.inputs.magnetometer is not None:
        return float(cfg.inputs.magnetometer.declination_deg)
    if cfg.inputs.simulate is not None:
        return float(cfg.sensors.magnetometer.declination_deg)
    return 0.0


def build_context(config: Any, base_dir: Path, stream: str = "") -> BuildContext:
    """The :class:`~fusionkit.plugin.BuildContext` of a component consuming ``stream`` ("" none)."""
    entry = getattr(config.inputs, stream, None) if stream else None
    lever = tuple(float(v) for v in entry.lever_arm_m) if entry is not None else (0.0, 0.0, 0.0)
    return BuildContext(
        sensors=config.sensors,
        base_dir=base_dir,
        seed=config.seed,
        stream=stream,
        lever_arm_m=lever,  # type: ignore[arg-type]
        declination_deg=declination_deg(config) if stream == "magnetometer" else 0.0,
        min_sats=int(config.filter.min_sats),
        max_pdop=float(config.filter.max_pdop),
    )


def assemble(config: Any, registry: Any, base_dir: Path) -> Assembled:
    """Build every component of the pipeline from the validated config (pure, no I/O)."""
    pipe = config.pipeline

    def build(slot: str, entry: Any, stream: str = "") -> Any:
        return registry.build(slot, entry.name, entry.params, build_context(config, base_dir, stream))

    aiding = {}
    for key, entry in pipe.aiding.items():
        # the stream is known before the source exists: the factory's (the class's) `stream`
        stream = getattr(registry.get("aiding", entry.name).factory, "stream", "")
        src = aiding[key] = build("aiding", entry, stream)
        if src.stream != stream:
            raise PluginError(
                f"pipeline.aiding.{key}: plugin {entry.name!r} builds a source of stream "
                f"{src.stream!r}, but its factory declares {stream!r}; register the class itself "
                "(or give the factory function a `stream` attribute)"
            )
    smoother_entry = getattr(pipe, "smoother", None)
    smoother = (
        build("smoother", smoother_entry)
        if smoother_entry is not None and smoother_entry.name != "none"
        else None
    )
    return Assembled(
        config,
        registry,
        build_context(config, base_dir),
        build("imu_model", pipe.imu_model, "imu"),
        build("mechanization", pipe.mechanization, "imu"),
        build("error_model", pipe.error_model),
        build("damping", pipe.damping),
        build("alignment", pipe.alignment, "gps"),  # the GNSS antenna's lever arm (in-motion heading)
        aiding,
        smoother,
    )
