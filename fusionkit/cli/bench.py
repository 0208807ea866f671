"""``fusionkit bench``: speed and memory of the hot paths, measured the same way every time.

- mechanization: :func:`fusionkit.study.bench.bench_mechanization` (one big call and
  navigator-like blocks of 100 samples), compile time excluded;
- navigator: the whole navigator (alignment, EKF, damping, aiding) on a
  simulated drive of ``--duration-s`` seconds, metrics-only (no files), run in a
  fresh subprocess so that its peak RSS is its own;
- readers: the native IMU CSV reader on a generated file;
- e2e (``--what e2e``): ``fusionkit run`` as a subprocess on simulated file drives
  (:func:`fusionkit.study.bench.bench_e2e`), wall time split into start-up, read, jit,
  navigate and write, peak RSS and IMU samples/s.

Figures are IMU samples per second of wall time on one core, and peak RSS.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from fusionkit._jit import path_name
from fusionkit.errors import InputError


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_navigator(duration_s: float, overrides: list[str] | None = None) -> dict[str, Any]:
    """The navigator alone (alignment, EKF, damping, aiding; no file output) on a simulated drive.

    The drive is simulated first, in memory, and not timed; the figure is IMU samples per
    second of the navigation loop, by wall clock and by process CPU time (steadier on a
    shared machine).
    """
    from fusionkit.config.loader import load_config
    from fusionkit.engine.assembly import assemble
    from fusionkit.engine.inputs import load_inputs
    from fusionkit.engine.navigator import Navigator
    from fusionkit.engine.recorder import RunRecorder, TrajectoryWriter
    from fusionkit.engine.run import outage_windows

    root = Path(__file__).resolve().parents[2]  # the repository (configs/bench.yaml)
    cfg_path = root / "configs" / "bench.yaml"

    def prepared(sets: list[str]) -> tuple[Any, Any, Any]:
        loaded = load_config(cfg_path, sets)
        asm = assemble(loaded.model, loaded.registry, loaded.doc.base_dir)
        inputs = load_inputs(asm)
        inputs.imu_blocks = list(inputs.imu_blocks)  # materialised: simulation is not timed
        return loaded, asm, inputs

    extra = list(overrides or [])
    _, asm, inputs = prepared(["inputs.simulate.duration_s=240", *extra])
    rec = RunRecorder(None, asm.config, asm.error_model.state_names)
    Navigator(asm, inputs, [], TrajectoryWriter(None, asm.config), rec).run()  # compile, warm caches
    t_sim = time.perf_counter()
    _, asm, inputs = prepared([f"inputs.simulate.duration_s={duration_s}", *extra])
    t_sim = time.perf_counter() - t_sim
    rss0 = _rss_mb()
    windows = outage_windows(asm.config, inputs)
    rec = RunRecorder(None, asm.config, asm.error_model.state_names)
    nav = Navigator(asm, inputs, windows, TrajectoryWriter(None, asm.config), rec)
    c0 = time.process_time()
    t0 = time.perf_counter()
    report = nav.run()
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    n = report["counts"]["imu_samples"]
    return {
        "what": "navigator",
        "duration_s": duration_s,
        "imu_samples": n,
        "epochs": report["counts"]["epochs"],
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu, 3),
        "samples_per_s": round(n / wall),
        "samples_per_cpu_s": round(n / cpu),
        "us_per_epoch": round(1e6 * cpu / max(report["counts"]["epochs"], 1), 1),
        "simulation_s": round(t_sim, 3),
        "rss_before_run_mb": round(rss0, 1),
        "peak_rss_mb": round(_rss_mb(), 1),
        "path": path_name(),
    }


def bench_readers(n_lines: int = 2_000_000) -> dict[str, Any]:
    """Native IMU CSV reader throughput on a generated file of ``n_lines`` lines."""
    import numpy as np

    try:
        from fusionkit.io.csvio import iter_numeric_csv
    except ImportError:
        return {"what": "readers", "skipped": "fusionkit.io.csvio not available"}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "imu.csv"
        rng = np.random.default_rng(0)
        with open(path, "w") as fh:
            fh.write("t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n")
            for i in range(0, n_lines, 200_000):
                k = min(200_000, n_lines - i)
                a = np.column_stack([(np.arange(i, i + k) + 1) * 0.01, rng.normal(size=(k, 6))])
                np.savetxt(fh, a, fmt="%.9f", delimiter=",")
        t0 = time.perf_counter()
        rows = 0
        for block in iter_numeric_csv(path, 7, skip_header=1):
            rows += len(block[1])
        wall = time.perf_counter() - t0
        size = path.stat().st_size
    return {
        "what": "readers",
        "lines": rows,
        "wall_s": round(wall, 3),
        "lines_per_s": round(rows / wall),
        "mb_per_s": round(size / 1e6 / wall, 1),
        "peak_rss_mb": round(_rss_mb(), 1),
    }


def cmd_bench(args: argparse.Namespace) -> int:
    results = []
    if args.what in ("all", "mechanization"):
        from fusionkit.study.bench import bench_mechanization

        results.append({"what": "mechanization", **bench_mechanization(n_samples=args.samples)})
    if args.what in ("all", "navigator"):
        # a fresh process, so that the peak RSS is the navigator's own
        cmd = [
            sys.executable,
            "-m",
            "fusionkit.cli.bench",
            "navigator",
            str(args.duration_s),
            json.dumps(list(args.overrides)),
        ]
        out = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
        if out.returncode != 0:
            raise RuntimeError(f"navigator bench failed: {out.stderr.strip().splitlines()[-1:]}")
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    if args.what in ("all", "readers"):
        results.append(bench_readers())
    if args.what == "e2e":  # not in "all": it simulates drives (minutes)
        from fusionkit.study.bench import E2E_DRIVES, bench_e2e

        drives = args.drive or [k for k, v in E2E_DRIVES.items() if v["default"]]
        for name in drives:
            if name not in E2E_DRIVES:
                raise InputError(f"--drive {name}: unknown drive, expected one of {', '.join(E2E_DRIVES)}")
            work = Path(args.work_dir) / name if args.work_dir else None
            results.append(bench_e2e(name, work, list(args.overrides), repeat=args.repeat, clock=args.clock))
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for r in results:
            print(" ".join(f"{k}={v}" for k, v in r.items()))
    return 0


if __name__ == "__main__":  # pragma: no cover - the subprocess of cmd_bench
    if sys.argv[1] == "navigator":
        print(json.dumps(bench_navigator(float(sys.argv[2]), json.loads(sys.argv[3]))))
