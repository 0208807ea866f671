"""Running a config: ``fusionkit run`` end to end (:func:`run_config`, :func:`run_loaded`).

config -> :func:`~fusionkit.engine.assembly.assemble` -> :func:`~fusionkit.engine.inputs.load_inputs`
-> :class:`~fusionkit.engine.navigator.Navigator` -> metrics and the run directory.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.engine.assembly import assemble
from fusionkit.engine.inputs import Inputs, load_inputs, withheld_mask
from fusionkit.engine.navigator import Navigator
from fusionkit.engine.recorder import RunRecorder, TrajectoryWriter, write_run_dir
from fusionkit.engine.smoothing import start as start_smoothing
from fusionkit.plugin import StreamData

__all__ = ["run_config", "run_data", "run_loaded", "summary_lines", "outage_windows"]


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


def run_loaded(loaded: Any, out_dir: Path | None, argv: list[str] | None = None) -> dict[str, Any]:
    """Run a validated config; write the run directory when ``out_dir`` is given."""
    t0 = time.perf_counter()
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
    inputs = load_inputs(asm)
    windows = outage_windows(cfg, inputs)
    pm.hook.fusionkit_run_started(config=loaded.data, out_dir=out_dir)
    scored = inputs.streams.get("reference") is not None or bool(windows)
    out = TrajectoryWriter(out_dir, cfg, metrics_rate_hz=10.0 if scored else None, windows=windows)
    rec = RunRecorder(out_dir, cfg, asm.error_model.state_names)
    smoothing = start_smoothing(asm, out_dir)
    if smoothing is not None:
        smoothing.attach(out, rec)
    try:
        report = Navigator(asm, inputs, windows, out, rec).run()
    except BaseException:
        if smoothing is not None:
            smoothing.cleanup()
        raise
    finally:
        out.close()
    report["outages"] = [list(w) for w in windows]
    for stream, c in inputs.counts.items():
        report["counts"][f"{stream}_reader"] = c
    report["simulation_events"] = len(inputs.events)
    ref = _reference_dict(inputs.streams.get("reference"), inputs.streams.get("gps"), windows)
    if ref is not None:
        from fusionkit.eval.metrics import evaluate

        report["metrics"] = evaluate(out.trajectory(), ref, windows)
    if smoothing is not None:
        try:
            smoothed = smoothing.run(cfg, windows, asm.error_model.state_names, out.metrics_rate)
            if ref is not None:
                from fusionkit.eval.metrics import evaluate

                report["metrics_smoothed"] = evaluate(smoothed.trajectory(), ref, windows)
        finally:
            smoothing.cleanup()
        report["smoother"] = {**smoothing.info, "name": cfg.pipeline.smoother.name}
    report["runtime_s"] = round(time.perf_counter() - t0, 3)
    report["imu_samples_per_s"] = round(report["counts"]["imu_samples"] / max(report["runtime_s"], 1e-9))
    # each plugin's entries under its own name, so that two plugins' keys cannot collide
    for impl in reversed(pm.hook.fusionkit_report_extra.get_hookimpls()):
        extra = impl.function(report=report)
        if extra:
            report.setdefault("extra", {})[impl.plugin_name] = extra
    if out_dir is not None:
        write_run_dir(out_dir, loaded, rec, inputs.files, report, argv)
    pm.hook.fusionkit_run_finished(report=report, out_dir=out_dir)
    return report


def run_config(
    path: Path,
    overrides: Iterable[str] = (),
    out_dir: Path | None = None,
    disable: Iterable[str] = (),
    argv: list[str] | None = None,
) -> dict[str, Any]:
    """Load, validate and run a config file (the ``fusionkit run`` command)."""
    from fusionkit.config.loader import load_config

    loaded = load_config(path, overrides, disable)
    return run_loaded(loaded, out_dir, argv)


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
        f"{report['runtime_s']:.2f} s, {report['imu_samples_per_s']:.0f} IMU samples/s",
    ]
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
    return lines
