"""Helpers of the navigator tests: run a config, read its run directory, score it against truth.

Everything here uses the public surface: :func:`fusionkit.engine.run.run_config`, the files a run
directory holds (docs/config.md, "Output") and the simulator's truth
(:func:`fusionkit.sim.simulate.simulate_from_config`; the reference does not depend on the seed).
"""

from __future__ import annotations

import csv
import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.nav import earth

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
PAPER = CONFIGS / "paper_adaptive.yaml"
PAPER_SCENARIO = CONFIGS / "scenarios" / "paper_drive.yaml"

#: The paper's evaluation windows (section VI, Table III): manoeuvring, constant velocity.
W_MAN = (285.0, 305.0)
W_CV = (418.0, 438.0)
#: Table III's best cells (paper): RMS N, RMS E [m]; and the paper's max horizontal error [m].
TABLE3_BEST = {W_MAN: (6.9, 10.3), W_CV: (4.7, 1.4)}
PAPER_MAX_H = {W_MAN: 25.0, W_CV: 10.0}

#: trajectory.csv at 10 Hz is enough for the regime and accuracy checks and keeps runs fast.
RATE = "output.rate_hz=10"

TRAJECTORY_COLUMNS = [
    "t", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps",
    "roll_deg", "pitch_deg", "yaw_deg", "mode",
]  # fmt: skip


def run(config: Path | str, out_dir: Path | None, *overrides: str) -> dict[str, Any]:
    """``fusionkit run CONFIG --out DIR --set ...`` in-process; returns report.json's content."""
    from fusionkit.engine.run import run_config

    return run_config(Path(config), list(overrides), out_dir)


@dataclass
class Traj:
    """trajectory.csv as arrays."""

    header: list[str]
    t: np.ndarray
    lat: np.ndarray  # rad
    lon: np.ndarray  # rad
    h: np.ndarray
    vel: np.ndarray  # (N, 3)
    rpy_deg: np.ndarray  # (N, 3)
    mode: np.ndarray  # (N,) str

    def at(self, t: float) -> int:
        """Index of the first row at or after ``t``."""
        return int(np.searchsorted(self.t, t - 1e-9))

    def modes_between(self, t0: float, t1: float) -> set[str]:
        m = (self.t > t0) & (self.t < t1)
        return set(self.mode[m].tolist())

    def segments(self) -> list[tuple[str, float]]:
        """(mode, first t) of each run of equal modes."""
        change = np.flatnonzero(self.mode[1:] != self.mode[:-1]) + 1
        starts = np.concatenate(([0], change))
        return [(str(self.mode[i]), float(self.t[i])) for i in starts]


def read_trajectory(run_dir: Path) -> Traj:
    path = run_dir / "trajectory.csv"
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    num = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(10), ndmin=2)
    mode = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[10], dtype=str, ndmin=1)
    return Traj(
        header, num[:, 0], np.radians(num[:, 1]), np.radians(num[:, 2]), num[:, 3], num[:, 4:7],
        num[:, 7:10], mode,
    )  # fmt: skip


def read_table(path: Path) -> dict[str, np.ndarray]:
    """A numeric CSV with a header line (states.csv, gains.csv) as columns."""
    with open(path) as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def read_events(path: Path) -> list[tuple[float, str, str]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "event", "detail"]
    return [(float(r[0]), r[1], r[2]) for r in rows[1:]]


def read_report(run_dir: Path) -> dict[str, Any]:
    return json.loads((run_dir / "report.json").read_text())


@functools.lru_cache(maxsize=4)
def _truth(scenario: str, overrides: tuple[str, ...] = ()) -> Any:
    from fusionkit.config.loader import load_config
    from fusionkit.sim.simulate import simulate_from_config

    sensors = load_config(PAPER).model.sensors
    return simulate_from_config(Path(scenario), sensors, 1, None, list(overrides)).reference


def truth(scenario: Path = PAPER_SCENARIO, overrides: tuple[str, ...] = ()) -> Any:
    """The simulator's reference (StreamData: one row per IMU sample and t = 0)."""
    return _truth(str(scenario), tuple(overrides))


def truth_at(t: np.ndarray, scenario: Path = PAPER_SCENARIO) -> dict[str, np.ndarray]:
    """The reference at the times ``t`` (IMU sample times; nearest row, must match to 1 us)."""
    ref = truth(scenario)
    k = np.clip(np.searchsorted(ref.t, t - 1e-7), 0, len(ref.t) - 1)
    assert np.allclose(ref.t[k], t, atol=1e-6), "times are not IMU sample times"
    return {"t": ref.t[k], **{name: col[k] for name, col in ref.columns.items()}}


def errors(traj: Traj, scenario: Path = PAPER_SCENARIO) -> dict[str, np.ndarray]:
    """Errors (computed - true) of trajectory rows: NED position [m], velocity [m/s], attitude [deg]."""
    tr = truth_at(traj.t, scenario)
    ned = earth.lla_to_ned(traj.lat, traj.lon, traj.h, tr["lat_rad"], tr["lon_rad"], tr["h_m"])
    d_att = traj.rpy_deg - np.degrees(tr["rpy_rad"])
    d_att = (d_att + 180.0) % 360.0 - 180.0
    return {
        "t": traj.t,
        "ned": ned,
        "horiz": np.hypot(ned[:, 0], ned[:, 1]),
        "vel": traj.vel - tr["vel_n_mps"],
        "att_deg": d_att,
        "mode": traj.mode,
    }


def ned_sigmas(states: dict[str, np.ndarray], lat_rad: np.ndarray, h_m: np.ndarray) -> np.ndarray:
    """states.csv's position sigmas as NED metres (N, 3)."""
    r_m, r_p = earth.radii(lat_rad)
    return np.column_stack([
        states["sigma_dlat"] * (r_m + h_m),
        states["sigma_dlon"] * (r_p + h_m) * np.cos(lat_rad),
        states["sigma_dh"],
    ])  # fmt: skip


def window(metrics: dict[str, Any], t0: float, t1: float) -> dict[str, Any]:
    """report.json's metrics of the outage window [t0, t1]."""
    for w in metrics["windows"]:
        if math.isclose(w["t0"], t0) and math.isclose(w["t1"], t1):
            return w
    raise KeyError(f"no window [{t0}, {t1}] in the report")


def yaml_set_list(key: str, items: list[str]) -> str:
    """A ``--set`` pair whose value is a YAML list of strings (``inputs.simulate.set``)."""
    return f"{key}=[" + ", ".join(json.dumps(s) for s in items) + "]"


def gps_outliers(points: list[tuple[float, float, float]]) -> str:
    """``inputs.simulate.set`` adding scripted GPS outliers ``(t_s, north_m, east_m)``."""
    body = ", ".join(f"{{t_s: {t:g}, offset_m: [{n:g}, {e:g}, 0]}}" for t, n, e in points)
    return yaml_set_list("inputs.simulate.set", [f"events.gps.outliers=[{body}]"])
