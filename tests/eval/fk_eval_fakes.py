"""Fake run functions for the ablation-engine tests (module level, so they pickle).

``fake_runner`` stands in for :func:`fusionkit.engine.run.run_data`: it builds a
straight 10 m/s northbound reference and an estimate whose error grows linearly
inside each outage window, scores it with :func:`fusionkit.eval.metrics.evaluate`
and returns a report like the pipeline's. The error scale depends on the seed
and on ``fake.scale`` in the config, so variants and seeds differ.

Control (kept out of the hashed values' effect, so two ablations over the same
configs share their hashes): ``fake.control_dir`` in the config, or the
environment variable ``FK_EVAL_CONTROL_DIR``, names a directory where every call
leaves a file under ``calls/`` (to count calls) and where a file ``sleep_s``, if
present, holds how long each call sleeps (to kill an ablation halfway).
"""

from __future__ import annotations

import os
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.eval.metrics import evaluate
from fusionkit.eval.protocols import resolve_outages
from fusionkit.nav import earth
from fusionkit.study.ablate import config_digest

LAT0 = np.radians(45.0)
LON0 = np.radians(15.0)


def reference(duration_s: float = 60.0, rate_hz: float = 1.0, speed_mps: float = 10.0) -> dict:
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)
    r_m, _ = earth.radii(LAT0)
    north = speed_mps * t
    vel = np.zeros((t.size, 3))
    vel[:, 0] = speed_mps
    return {
        "t": t,
        "lat_rad": LAT0 + north / r_m,
        "lon_rad": np.full(t.size, LON0),
        "h_m": np.full(t.size, 100.0),
        "vel_n_mps": vel,
        "rpy_rad": np.zeros((t.size, 3)),
    }


def fake_runner(
    data: dict[str, Any], base_dir: Path, out_dir: Path | None = None
) -> dict[str, Any]:
    fake = data.get("fake") or {}
    ctl = fake.get("control_dir") or os.environ.get("FK_EVAL_CONTROL_DIR")
    if ctl:
        calls_dir = Path(ctl, "calls")
        calls_dir.mkdir(parents=True, exist_ok=True)
        Path(calls_dir, f"{config_digest(data)}.{os.getpid()}.{uuid.uuid4().hex}").touch()
        sleep_file = Path(ctl, "sleep_s")
        if sleep_file.exists():
            time.sleep(float(sleep_file.read_text() or 0))
    seed = int(data.get("seed", 0))
    if seed in (fake.get("fail_seeds") or []):
        raise RuntimeError(f"injected failure\nfor seed {seed}")
    sim_seed = ((data.get("inputs") or {}).get("simulate") or {}).get("seed")
    rng = np.random.default_rng([seed, -1 if sim_seed is None else int(sim_seed) + 1])
    scale = float(fake.get("scale", 1.0)) * (1.0 + 0.2 * rng.standard_normal())
    ref = reference()
    if data.get("outage_protocol"):
        windows = resolve_outages(data["outage_protocol"], ref["t"], ref)
    else:
        windows = [tuple(w) for w in data.get("outages") or []]
    t = ref["t"]
    err_n = np.full(t.size, 0.1 * scale)
    for a, b in windows:
        inside = (t >= a) & (t <= b)
        err_n[inside] = 0.1 * scale + scale * (t[inside] - a)
    r_m, _ = earth.radii(LAT0)
    est = dict(ref)
    est["lat_rad"] = ref["lat_rad"] + err_n / r_m
    est["vel_n_mps"] = ref["vel_n_mps"] + np.array([scale, 0.0, 0.0])
    est["mode"] = np.where(err_n > 0.1 * scale + 1e-12, "PRED", "NAV")
    return {
        "metrics": evaluate(est, ref, windows),
        "counts": {"gps_withheld": int(np.sum(err_n > 0.1 * scale))},
    }


def failing_runner(
    data: dict[str, Any], base_dir: Path, out_dir: Path | None = None
) -> dict[str, Any]:
    raise ValueError("always fails")


def dying_runner(
    data: dict[str, Any], base_dir: Path, out_dir: Path | None = None
) -> dict[str, Any]:
    """Kills its worker process (as a segfault would) for the seeds in ``fake.die_seeds``."""
    if int(data.get("seed", 0)) in ((data.get("fake") or {}).get("die_seeds") or []):
        os._exit(3)
    return fake_runner(data, base_dir, out_dir)


def calls(control_dir: Path) -> dict[str, int]:
    """Number of calls per config digest recorded in ``control_dir``."""
    out: dict[str, int] = {}
    d = Path(control_dir, "calls")
    for f in d.glob("*") if d.exists() else []:
        key = f.name.split(".")[0]
        out[key] = out.get(key, 0) + 1
    return out
