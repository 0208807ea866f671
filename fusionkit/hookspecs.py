"""Every fusionkit hook, grouped by phase. Plugins implement them with ``@hookimpl``.

Registration
    :func:`fusionkit_register_components` is how a plugin adds components.
Run lifecycle (instrumentation, like kedro's hooks)
    :func:`fusionkit_run_started`, :func:`fusionkit_run_finished`.
Reporting
    :func:`fusionkit_report_extra` adds entries to ``report.json``.

Hook names all start with ``fusionkit_``; the marker is private to the core
(plugin authors import :data:`fusionkit.plugin.hookimpl`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pluggy

from fusionkit.plugin import ComponentSpec

hookspec = pluggy.HookspecMarker("fusionkit")


# --- registration -----------------------------------------------------------------------------
@hookspec
def fusionkit_register_components() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Return the components this plugin provides.

    Called once per plugin manager, when the registry is built (before any config
    is validated, because the params models form the config schema). Not
    firstresult: every plugin's list is collected.

    Returns
    -------
    list of ComponentSpec
        ``ComponentSpec(slot, name, params_model, factory, summary)``; ``name`` must
        be unique within the slot across all installed plugins.

    Example
    -------
    ::

        @hookimpl
        def fusionkit_register_components():
            return [ComponentSpec("damping", "constant", ConstParams, ConstantGain,
                                  "constant k1/k2 in every regime")]
    """


# --- run lifecycle ----------------------------------------------------------------------------
@hookspec
def fusionkit_run_started(config: dict[str, Any], out_dir: Path | None) -> None:
    """Called once per run, after the pipeline is assembled and before the first IMU block.

    Parameters
    ----------
    config : dict
        The resolved config data (after ``extends`` and ``--set``), read-only.
    out_dir : Path or None
        The run directory, or None for metrics-only runs (ablations).
    """


@hookspec
def fusionkit_run_finished(report: dict[str, Any], out_dir: Path | None) -> None:
    """Called once per run, after outputs are written (also for metrics-only runs).

    Parameters
    ----------
    report : dict
        The run report (``report.json`` content); do not modify it here.
    out_dir : Path or None
    """


# --- reporting --------------------------------------------------------------------------------
@hookspec
def fusionkit_report_extra(report: dict[str, Any]) -> dict[str, Any] | None:
    """Return extra entries for ``report.json`` (merged under ``report["extra"][plugin]``).

    Called after the metrics are computed, before the report is written.

    Example
    -------
    ::

        @hookimpl
        def fusionkit_report_extra(report):
            return {"max_shock": max(e["shock"] for e in report["rejections"]) if report["rejections"] else 0}
    """
