"""Running a config: ``fusionkit run`` end to end (:func:`run_config`, :func:`run_loaded`).

config -> :func:`~fusionkit.engine.assembly.assemble` -> :func:`~fusionkit.engine.inputs.load_inputs`
-> :class:`~fusionkit.engine.navigator.Navigator` -> metrics and the run directory.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit._jit import clock, jit_seconds
from fusionkit.engine.assembly import assemble
from fusionkit.engine.inputs import Inputs, load_inputs, withheld_mask
from fusionkit.engine.navigator import Navigator
from fusionkit.engine.recorder import RunRecorder, TrajectoryWriter, write_run_dir
from fusionkit.engine.smoothing import start as start_smoothing
from fusionkit.io.jsonio import jsonable
from fusionkit.plugin import StreamData

__all__ = ["run_config", "run_data", "run_loaded", "summary_lines", "warning_lines", "outage_windows"]


def outage_windows(cfg: Any, inputs: Inputs) -> list[tuple[float, float]]:
    windows = [(float(a), float(b)) for a, b in cfg.outages]
    if cfg.outage_protocol:
        from fusionkit.eval.protocols import resolve_outages

        gps = inputs.streams.get("gps")
        ref = inputs.streams.get("reference")
        t_gps = gps.t if gps is not None else np.zeros(0)
        ref_d = None
        if ref is not None:
            ref_d = {"t": ref.t, **ref.columns}
        protocols = cfg.outage_protocol if isinstance(cfg.outage_protocol, list) else [cfg.outage_protocol]
        if ref_d is None and gps is not None:
            ref_d = {"t": gps.t, **gps.columns}  # real data: the GNSS track tells manoeuvres apart
        windows += [
            (float(a), float(b)) for a, b in resolve_outages(protocols, t_gps, ref_d, where="outage_protocol")
        ]
    return sorted(windows)


def _reference_dict(
    ref: StreamData | None, gps: StreamData | None, windows: list[tuple[float, float]]
) -> Any:
    if ref is not None:
        return {"t": ref.t, **ref.columns}
    if gps is not None and windows:
        # real data: the withheld GNSS fixes are the reference (fixed solutions where known)
        mask = withheld_mask(gps.t, windows)
        if "quality" in gps.columns:
            q = gps.columns["quality"]
            if np.any(q == 1):
                mask &= q == 1
        if mask.any():
            return {"t": gps.t[mask], **{k: v[mask] for k, v in gps.columns.items()}}
    return None


def run_loaded(
    loaded: Any, out_dir: Path | None, argv: list[str] | None = None, progress: Any = None
) -> dict[str, Any]:
    """Run a validated config; write the run directory when ``out_dir`` is given.

    ``progress``: an object with ``update(t, t_start, t_end)`` (called per IMU block with its
    last time and the aiding streams' span) and ``close()``, e.g.
    :class:`fusionkit.cli.progress.RunProgress`."""
    t0, t_wall0 = clock(), time.perf_counter()
    cfg = loaded.model
    if cfg.inputs.simulate is not None and not cfg.sensors.model_fields_set:
        # one home of sensor figures: a config without its own takes the scenario's, for truth and filter
        from fusionkit.sim.trajectory import load_scenario

        scenario = load_scenario(cfg.inputs.simulate.scenario, list(cfg.inputs.simulate.set))
        cfg = cfg.model_copy(update={"sensors": scenario.sensors})
    asm = assemble(cfg, loaded.registry, loaded.doc.base_dir)
    pm = loaded.registry.pm
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    t_read = clock()
    inputs = load_inputs(asm)
    spent = {"read_s": clock() - t_read, "imu_s": 0.0}
    inputs.imu_blocks = _timed_blocks(inputs.imu_blocks, spent)  # the IMU is read while navigating
    windows = outage_windows(cfg, inputs)
    pm.hook.fusionkit_run_started(config=loaded.data, out_dir=out_dir)
    scored = inputs.streams.get("reference") is not None or bool(windows)
    out = TrajectoryWriter(out_dir, cfg, metrics_rate_hz=10.0 if scored else None, windows=windows)
    rec = RunRecorder(out_dir, cfg, asm.error_model.state_names)
    navigator = Navigator(asm, inputs, windows, out, rec)
    if progress is not None:
        spans = [(float(s.t[0]), float(s.t[-1])) for s in inputs.streams.values() if len(s)]
        t_start = min((a for a, _ in spans), default=math.nan)
        t_end = max((b for _, b in spans), default=math.nan)
        navigator.progress = lambda t: progress.update(t, t_start, t_end)
    smoothing = start_smoothing(asm, out_dir)
    if smoothing is not None:
        smoothing.attach(out, rec)
    jit0 = jit_seconds()
    t_nav = clock()
    try:
        report = navigator.run()
    except BaseException:
        if smoothing is not None:
            smoothing.cleanup()
        raise
    finally:
        out.close()
        if progress is not None:
            progress.close()
    t_nav = clock() - t_nav
    spent["jit_s"] = jit_seconds() - jit0
    report["outages"] = [list(w) for w in windows]
    for stream, c in inputs.counts.items():
        report["counts"][f"{stream}_reader"] = c
        for what, n in c.items():
            if isinstance(n, int | float) and n:
                text = f"inputs.{stream}: {what.replace('_', ' ')} (reader count)"
                rec.warn(f"reader.{stream}.{what}", int(n), text)
    report["simulation_events"] = len(inputs.events)
    ref = _reference_dict(inputs.streams.get("reference"), inputs.streams.get("gps"), windows)
    if ref is not None:
        from fusionkit.eval.metrics import evaluate

        report["metrics"] = evaluate(out.trajectory(), ref, windows)
        rec.warn(
            "metrics.dropped_epochs",
            int(report["metrics"].get("dropped_epochs", 0)),
            "reference epochs not scored (a NaN estimate or reference there)",
        )
    if smoothing is not None:
        try:
            smoothed = smoothing.run(cfg, windows, asm.error_model.state_names, out.metrics_rate)
            if ref is not None:
                from fusionkit.eval.metrics import evaluate

                report["metrics_smoothed"] = evaluate(smoothed.trajectory(), ref, windows)
        finally:
            smoothing.cleanup()
        report["smoother"] = {**smoothing.info, "name": cfg.pipeline.smoother.name}
    report["warnings"] = rec.warning_list()
    report["runtime_s"] = round(time.perf_counter() - t_wall0, 3)
    report["imu_samples_per_s"] = round(report["counts"]["imu_samples"] / max(report["runtime_s"], 1e-9))
    # each plugin's entries under its own name, so that two plugins' keys cannot collide
    for impl in reversed(pm.hook.fusionkit_report_extra.get_hookimpls()):
        extra = impl.function(report=report)
        if extra:
            report.setdefault("extra", {})[impl.plugin_name] = extra
    report["timing"] = _timing(t0, t_nav, spent, out.write_s)
    if out_dir is not None:
        t_files = clock()
        write_run_dir(out_dir, loaded, rec, inputs.files, report, argv)
        report["timing"]["files_s"] = round(clock() - t_files, 4)
        # report.json was written before its own files were: add their time (a small file)
        (out_dir / "report.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    pm.hook.fusionkit_run_finished(report=report, out_dir=out_dir)
    return report


def _timed_blocks(blocks: Iterable[Any], spent: dict[str, float]) -> Iterable[Any]:
    """The IMU blocks, with the time spent producing them (reading) added to ``spent``."""
    it = iter(blocks)
    while True:
        t, j = clock(), jit_seconds()
        block = next(it, None)
        spent["imu_s"] += clock() - t - (jit_seconds() - j)
        if block is None:
            return
        yield block


def _timing(t0: float, t_nav: float, spent: dict[str, float], write_s: float) -> dict[str, Any]:
    """Where the run's time went [s]: reading the inputs, importing numba and compiling
    or loading kernels (its cache), navigating, writing the trajectory (each excluding the
    others); ``files_s`` (report.json and the other files, written after) is added by the
    caller."""
    from fusionkit._jit import TIMING_CLOCK

    return {
        "clock": TIMING_CLOCK,
        "run_s": round(clock() - t0, 4),
        "read_s": round(spent["read_s"] + spent["imu_s"], 4),
        "jit_s": round(spent["jit_s"], 4),
        "navigate_s": round(max(t_nav - spent["imu_s"] - write_s - spent["jit_s"], 0.0), 4),
        "write_s": round(write_s, 4),
    }


def run_config(
    path: Path,
    overrides: Iterable[str] = (),
    out_dir: Path | None = None,
    disable: Iterable[str] = (),
    argv: list[str] | None = None,
    progress: Any = None,
) -> dict[str, Any]:
    """Load, validate and run a config file (the ``fusionkit run`` command)."""
    from fusionkit.config.loader import load_config

    loaded = load_config(path, overrides, disable)
    return run_loaded(loaded, out_dir, argv, progress)


def run_data(
    data: dict[str, Any], base_dir: Path, out_dir: Path | None = None, disable: Iterable[str] = ()
) -> dict[str, Any]:
    """Run already-resolved config data (ablation workers); metrics-only when ``out_dir`` is None."""
    from fusionkit.config.loader import load_config_data

    return run_loaded(load_config_data(data, base_dir, disable), out_dir)


def summary_lines(report: dict[str, Any]) -> list[str]:
    """A few lines for the terminal: counts and the outage errors."""
    c = report["counts"]
    lines = [
        f"IMU samples {c['imu_samples']}, GPS epochs {c['gps_epochs']} (used {c['gps_used']}, "
        f"rejected {c['gps_rejected']}, withheld {c['gps_withheld']}); "
        f"{report['runtime_s']:.2f} s end to end (reading, alignment, filter, writing; the first run "
        f"after installing also compiles, ~30 s), {report['imu_samples_per_s']:.0f} IMU samples/s over it",
    ]
    al = report.get("alignment") or {}
    if al.get("chosen_by") == "auto":
        why = (
            f"GNSS speed {al['start_speed_mps']:.1f} m/s at the start"
            if "start_speed_mps" in al
            else "IMU spread at the start"
        )
        lines.append(f"alignment: {al.get('method')} (auto, {why})")
    metrics = report.get("metrics") or {}

    def f(value: Any, digits: int) -> str:
        return "n/a" if value is None else f"{value:.{digits}f}"

    for i, w in enumerate(metrics.get("windows", [])):
        lines.append(
            f"outage {i + 1} [{w['t0']:.0f}, {w['t1']:.0f}] s: RMS N {f(w.get('rms_n_m'), 2)} m, "
            f"E {f(w.get('rms_e_m'), 2)} m, VN {f(w.get('rms_vn_mps'), 3)} m/s, "
            f"VE {f(w.get('rms_ve_mps'), 3)} m/s, "
            f"max horizontal {f(w.get('max_h_m'), 2)} m, at the end {f(w.get('end_h_m'), 2)} m"
        )
    whole = metrics.get("whole") or {}
    if whole.get("rms_h_m") is not None:
        lines.append(
            f"whole run: horizontal RMS {f(whole.get('rms_h_m'), 2)} m, "
            f"vertical RMS {f(whole.get('rms_v_m'), 2)} m"
        )
    lines += warning_lines(report.get("warnings") or [])
    return lines


def warning_lines(warnings: list[dict[str, Any]], limit: int = 12) -> list[str]:
    """The printed "warnings" block of a run summary: one line per kind (report.json ``warnings``)."""
    if not warnings:
        return []
    lines = [f"warnings ({len(warnings)}):"]
    for w in warnings[:limit]:
        when = ""
        if "t_first" in w:
            a, b = w["t_first"], w.get("t_last", w["t_first"])
            when = f" at t={a:.3f} s" if a == b else f", t={a:.3f}..{b:.3f} s"
        lines.append(f"  {w['kind']}: {w['count']} x {w['text']}{when}")
    if len(warnings) > limit:
        lines.append(f"  ... and {len(warnings) - limit} more kinds (report.json warnings)")
    return lines
