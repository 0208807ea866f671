"""Benchmarks of the hot kernels (wired into ``fusionkit bench`` by :mod:`fusionkit.cli.bench`)."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["E2E_DRIVES", "bench_e2e", "bench_mechanization", "write_e2e_drive"]


def bench_mechanization(n_samples: int = 2_000_000, block: int = 100, repeat: int = 3) -> dict[str, Any]:
    """Time :func:`fusionkit.nav.strapdown.propagate` on a synthetic 100 Hz drive.

    Two figures, best of ``repeat`` runs each, compilation excluded (a warm-up call
    compiles or loads the cached kernel first):

    - one big call over all ``n_samples`` samples into a preallocated (and already
      touched) ``(n_samples, 10)`` output;
    - navigator-like use: consecutive calls of ``block`` samples each, carrying the
      state, into one reused ``(block, 10)`` output.

    Default configuration (4-sample coning, low-rate ratio 4, free height). On the
    plain-Python path (``FUSIONKIT_JIT=0``) the drive is cut to 20 000 samples and one
    run, since each sample costs ~10 us there.

    Parameters
    ----------
    n_samples : int
        IMU samples in the drive.
    block : int
        Samples per call in the block figure.
    repeat : int
        Runs per figure; the fastest counts.

    Returns
    -------
    dict
        ``path`` ("numba"/"numpy"), ``n_samples``, ``samples_per_s`` (big call),
        ``wall_s``, ``block``, ``samples_per_s_blocks``, ``us_per_call_blocks``,
        ``compile_s`` (first call, including compilation or cache load) and
        ``peak_rss_mb`` (``getrusage`` maximum resident set of this process).
    """
    from fusionkit._jit import path_name
    from fusionkit.nav import earth, strapdown

    path = path_name()
    if path == "numpy":
        n_samples = min(n_samples, 20_000)
        repeat = 1
    n = int(n_samples)
    block = max(1, int(block))
    rng = np.random.default_rng(0)
    hs = 0.01
    lat = np.radians(45.0)
    # A gently manoeuvring vehicle: yaw rate and accelerations as smooth random walks,
    # plus vibration-sized noise, on top of Earth rate and gravity.
    dt = np.full(n, hs)
    dth = np.empty((n, 3))
    dvb = np.empty((n, 3))
    chunk = 1 << 18
    w_ie = earth.omega_ie_n(lat)
    g = earth.gravity(lat, 0.0)
    for i in range(0, n, chunk):
        k = min(chunk, n - i)
        dth[i : i + k] = (w_ie + rng.normal(0.0, 0.01, (k, 3)) + [0.0, 0.0, 0.05]) * hs
        dvb[i : i + k] = (rng.normal(0.0, 0.2, (k, 3)) + [0.5, 0.0, -g]) * hs
    nav0 = np.array([lat, 0.35, 100.0, 10.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    cfg = strapdown.StrapdownConfig()

    t0 = time.perf_counter()
    strapdown.propagate(nav0, dt[:16], dth[:16], dvb[:16], cfg=cfg)
    compile_s = time.perf_counter() - t0

    out = np.zeros((n, 10))  # touched: page faults are not the kernel's
    best = np.inf
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        strapdown.propagate(nav0, dt, dth, dvb, out=out, cfg=cfg)
        best = min(best, time.perf_counter() - t0)

    out_b = np.zeros((block, 10))
    best_b = np.inf
    n_calls = 0
    for _ in range(max(1, repeat)):
        nav = nav0
        carry = strapdown.new_carry()
        n_calls = 0
        t0 = time.perf_counter()
        for i in range(0, n - block + 1, block):
            nav, carry = strapdown.propagate(
                nav, dt[i : i + block], dth[i : i + block], dvb[i : i + block], out_b, carry, cfg
            )
            n_calls += 1
        best_b = min(best_b, time.perf_counter() - t0)
    n_b = n_calls * block
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "path": path,
        "n_samples": n,
        "samples_per_s": round(n / best),
        "wall_s": round(best, 4),
        "block": block,
        "samples_per_s_blocks": round(n_b / best_b) if n_b else 0,
        "us_per_call_blocks": round(best_b / max(n_calls, 1) * 1e6, 2),
        "compile_s": round(compile_s, 3),
        "peak_rss_mb": round(rss, 1),
    }


#: The end-to-end drives of ``fusionkit bench --what e2e``: scenario, GNSS rate [Hz], the
#: run's extra settings, and whether it runs by default (the 24 h drive only on request).
E2E_DRIVES: dict[str, dict[str, Any]] = {
    "1h_gnss1": {
        "scenario": "long_1h",
        "gps_hz": 1.0,
        "sets": [],
        "default": True,
        "about": "1 h, 100 Hz IMU, 1 Hz GNSS, 10 Hz odometer (damping) and magnetometer",
    },
    "1h_gnss10_odo10_nhc": {
        "scenario": "long_1h",
        "gps_hz": 10.0,
        "sets": [
            "pipeline.aiding.odometer.params.role=update",
            "pipeline.aiding.odometer.params.rate_hz=10",
            "pipeline.aiding.nhc={name: nhc}",
        ],
        "default": True,
        "about": "1 h, 100 Hz IMU, 10 Hz GNSS, 10 Hz odometer update, NHC, 10 Hz magnetometer",
    },
    "24h_gnss1": {
        "scenario": "soak_24h",
        "gps_hz": 1.0,
        "sets": ["output.rate_hz=1"],
        "default": False,
        "about": "24 h, 100 Hz IMU, 1 Hz GNSS, 10 Hz odometer (damping) and magnetometer, trajectory at 1 Hz",
    },
}

#: KF-GINS (C++) on the 1 h, 100 Hz, 1 Hz GNSS drive on this project's 2-core reference
#: machine: 8.2-9.1 s wall (45-50 k IMU samples/s). Not re-measured by the benchmark; the
#: ratio it prints uses the midpoint.
KFGINS_1H_WALL_S = 8.65


def _fk(*args: str) -> list[str]:
    return [sys.executable, "-m", "fusionkit.cli.main", *args]


def write_e2e_drive(name: str, out_dir: Path, root: Path) -> Path:
    """Simulate the drive ``name`` of :data:`E2E_DRIVES` into native CSV files in ``out_dir``
    (reused when already there) and write its run config; returns the config's path."""
    spec = E2E_DRIVES[name]
    drive = out_dir / "drive"
    if not (drive / "imu.csv").exists():
        scen = root / "configs" / "scenarios" / f"{spec['scenario']}.yaml"
        gps = f"sensors.gps.rate_hz={spec['gps_hz']}"
        cmd = _fk("simulate", str(scen), "--out", str(drive), "--set", gps)
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"simulating {name} failed: {done.stderr.strip()[-500:]}")
    cfg = out_dir / "run.yaml"
    base = (root / "configs" / "paper_adaptive.yaml").as_posix()
    cfg.write_text(
        f"extends: {json.dumps(base)}\n"
        f"description: end-to-end benchmark drive {name}\n"
        "inputs:\n  simulate: null\n"
        + "".join(
            f"  {s}: {{path: {json.dumps((drive / f).as_posix())}}}\n"
            for s, f in (
                ("imu", "imu.csv"),
                ("gps", "gps.csv"),
                ("odometer", "odo.csv"),
                ("magnetometer", "mag.csv"),
            )
        )
        + "outages: []\n"
    )
    return cfg


def bench_e2e(
    name: str,
    work_dir: Path | None = None,
    sets: Sequence[str] = (),
    repeat: int = 1,
    clock: str = "wall",
) -> dict[str, Any]:
    """``fusionkit run`` end to end on a file drive of :data:`E2E_DRIVES`, as a subprocess.

    The drive is simulated first (not timed; kept in ``work_dir`` when given, so that later
    calls reuse it). Each of ``repeat`` runs is timed from the outside (wall, CPU and peak RSS
    of the child process) and split by the run's own ``timing`` block (report.json) into
    start-up (interpreter, imports, config; the wall time outside the run), read, jit
    (numba import and kernel cache loading or compilation), navigate and write (trajectory
    while navigating, then the run directory's other files). The fastest run is reported.
    ``clock="cpu"`` splits the child's CPU time instead of its wall time (steadier on a
    shared machine; the run's ``timing`` block then uses ``FUSIONKIT_TIMING_CLOCK=cpu``).
    """
    import shutil

    root = Path(__file__).resolve().parents[2]
    tmp = None
    if work_dir is None:
        tmp = tempfile.mkdtemp(prefix="fusionkit-bench-")
        work_dir = Path(tmp)
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    try:
        cfg = write_e2e_drive(name, work_dir, root)
        best: dict[str, Any] | None = None
        for _ in range(max(1, repeat)):
            out = work_dir / "out"
            shutil.rmtree(out, ignore_errors=True)
            cmd = _fk("run", str(cfg), "--out", str(out))
            for s in [*E2E_DRIVES[name]["sets"], *sets]:
                cmd += ["--set", s]
            fig = _timed_child(cmd, {"FUSIONKIT_TIMING_CLOCK": clock})
            report = json.loads((out / "report.json").read_text())
            timing = report.get("timing", {})
            n = int(report["counts"]["imu_samples"])
            epochs = max(int(report["counts"]["epochs"]), 1)
            nav_s = float(timing.get("navigate_s", 0.0))
            inside = float(timing.get("run_s", 0.0)) + float(timing.get("files_s", 0.0))
            total = fig["cpu_s"] if clock == "cpu" else fig["wall_s"]
            fig.update(
                {
                    "what": "e2e",
                    "drive": name,
                    "about": E2E_DRIVES[name]["about"],
                    "imu_samples": n,
                    "epochs": int(report["counts"]["epochs"]),
                    "samples_per_s": round(n / fig["wall_s"]),
                    "samples_per_cpu_s": round(n / max(fig["cpu_s"], 1e-9)),
                    "clock": clock,
                    "startup_s": round(max(total - inside, 0.0), 3),
                    "read_s": timing.get("read_s"),
                    "jit_s": timing.get("jit_s"),
                    "navigate_s": timing.get("navigate_s"),
                    "write_s": round(float(timing.get("write_s", 0.0)) + float(timing.get("files_s", 0)), 4),
                    "navigator_samples_per_s": round(n / max(nav_s, 1e-9)),
                    "us_per_epoch": round(1e6 * nav_s / epochs, 1),
                    "trajectory_mb": round((out / "trajectory.csv").stat().st_size / 1e6, 1)
                    if (out / "trajectory.csv").exists()
                    else None,
                }
            )
            if name == "1h_gnss1":
                fig["kfgins_ratio"] = round(KFGINS_1H_WALL_S / fig["wall_s"], 2)
            if best is None or fig["wall_s"] < best["wall_s"]:
                best = fig
        assert best is not None
        return best
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _timed_child(cmd: list[str], env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run ``cmd``; its wall time, CPU time (user + system) and peak RSS (``wait4``)."""
    with tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env={**os.environ, **(env or {})})
        _, status, ru = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
        if proc.returncode != 0:
            err.seek(0)
            tail = err.read().decode(errors="replace").strip().splitlines()[-3:]
            raise RuntimeError(f"{' '.join(cmd[2:4])} failed (exit {proc.returncode}): {' | '.join(tail)}")
    return {
        "wall_s": round(wall, 3),
        "cpu_s": round(ru.ru_utime + ru.ru_stime, 3),
        "peak_rss_mb": round(ru.ru_maxrss / 1024.0, 1),
    }
