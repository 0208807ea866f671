"""``fusionkit report RUN_DIR`` and ``fusionkit compare RUN_A RUN_B``: plots like the paper's.

Needs the ``plot`` extra (matplotlib); figures are drawn with the Agg canvas
directly (no pyplot, no global backend change). A run directory (written by
``fusionkit run``) holds ``trajectory.csv``, ``report.json``, ``resolved.yaml`` and,
when present, ``states.csv``, ``events.csv`` and ``gains.csv``; the
inputs named in ``resolved.yaml`` (or the simulated ones) are read again through
the pipeline's own readers, so every input format works.

Figures (``RUN_DIR/report/*.png``, tied together by ``RUN_DIR/report/index.md``):

- ``trajectory.png`` - INS/GPS track with the GPS points, withheld epochs and
  outage stretches marked (paper Figs 9, 12);
- ``velocity.png`` - north and east velocity against GPS (Fig. 10), and
  ``velocity_outages.png`` zoomed on each outage (Fig. 11);
- ``specific_force.png`` - body specific forces x and y (Fig. 8);
- ``errors.png`` - errors against the reference with the filter's 3-sigma
  envelopes (``states.csv`` sigma columns);
- ``regimes.png`` - the regime timeline (INIT/COARSE/FINE/NAV/PRED) with rejections;
- ``gains.png`` - damping gains k1, k2 over time;
- ``nis.png`` - the innovation statistic of the rejected measurements (``events.csv``)
  with the gate thresholds.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit.errors import InputError
from fusionkit.io.csvio import TRAJECTORY_COLUMNS

__all__ = [
    "TRAJECTORY_COLUMNS",
    "read_trajectory",
    "read_table",
    "read_events",
    "RunData",
    "load_run",
    "cmd_report",
    "cmd_compare",
    "main",
]

#: Regime colours of the timeline.
MODE_COLORS = {
    "INIT": "#bbbbbb", "COARSE": "#f2c14e", "FINE": "#f78154", "NAV": "#4d9078", "PRED": "#b4436c",
}  # fmt: skip
#: At most this many points per plotted series (longer series are thinned by a stride).
MAX_POINTS = 200_000

_NO_MPL = "fusionkit report: matplotlib is not installed; pip install 'fusionkit[plot]'"


# ============================================================================ reading


def _stride(n: int) -> int:
    return max(1, math.ceil(n / MAX_POINTS))


def read_trajectory(path: Path) -> dict[str, np.ndarray]:
    """Read a trajectory.csv into the metrics' trajectory dict.

    Returns
    -------
    dict
        ``t``, ``lat_rad``, ``lon_rad``, ``h_m`` (N,), ``vel_n_mps``, ``rpy_rad`` (N, 3),
        ``mode`` (N,) str.

    Raises
    ------
    InputError
        Missing file or a header other than :data:`TRAJECTORY_COLUMNS`.
    """
    if not path.exists():
        raise InputError(f"{path}: not found, expected a run directory written by fusionkit run")
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    if tuple(h.strip() for h in header) != TRAJECTORY_COLUMNS:
        raise InputError(f"{path}:1: expected the columns {','.join(TRAJECTORY_COLUMNS)}")
    num = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(10), ndmin=2)
    mode = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[10], dtype=str, ndmin=1)
    rad = np.radians
    return {
        "t": num[:, 0],
        "lat_rad": rad(num[:, 1]),
        "lon_rad": rad(num[:, 2]),
        "h_m": num[:, 3],
        "vel_n_mps": num[:, 4:7],
        "rpy_rad": rad(num[:, 7:10]),
        "mode": np.char.strip(mode.astype(str)),
    }


def read_table(path: Path) -> dict[str, np.ndarray] | None:
    """A numeric CSV with a header line as ``{column: array}``; ``None`` when missing or empty."""
    if not path.exists():
        return None
    with open(path, encoding="utf-8") as f:
        header = [h.strip() for h in f.readline().strip().split(",")]
    try:
        a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError:
        return None
    if a.size == 0 or a.shape[1] != len(header):
        return None
    return {h: a[:, i] for i, h in enumerate(header)}


def read_events(path: Path) -> list[dict[str, Any]]:
    """events.csv (``t,event,detail``; detail a quoted JSON object) as a list of dicts."""
    if not path.exists():
        return []
    out = []
    with open(path, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            try:
                detail = json.loads((row.get("detail") or "{}").replace("'", '"'))
            except ValueError:
                detail = {"detail": row.get("detail")}
            try:
                t = float(row["t"])
            except (TypeError, ValueError):
                continue
            out.append(
                {
                    "t": t,
                    "event": row.get("event", ""),
                    **(detail if isinstance(detail, dict) else {}),
                }
            )
    return out


class RunData:
    """Everything of one run directory that the plots use."""

    def __init__(self, run_dir: Path) -> None:
        self.dir = run_dir
        self.name = run_dir.resolve().name
        self.traj = read_trajectory(run_dir / "trajectory.csv")
        rp = run_dir / "report.json"
        self.report: dict[str, Any] = json.loads(rp.read_text()) if rp.exists() else {}
        self.resolved: dict[str, Any] = {}
        ry = run_dir / "resolved.yaml"
        if ry.exists():
            import yaml

            self.resolved = yaml.safe_load(ry.read_text()) or {}
        self.states = read_table(run_dir / "states.csv")
        self.gains = read_table(run_dir / "gains.csv")
        self.events = read_events(run_dir / "events.csv")
        self.windows = [
            (float(a), float(b))
            for a, b in (self.report.get("outages") or self.resolved.get("outages") or [])
        ]
        self.notes: list[str] = []
        self.streams: dict[str, dict[str, np.ndarray]] = {}
        self._load_inputs()

    # inputs ------------------------------------------------------------------------------------
    def _load_inputs(self) -> None:
        if not self.resolved:
            self.notes.append("resolved.yaml missing: inputs not plotted")
            return
        try:
            self._inputs_via_pipeline()
            return
        except Exception as exc:  # noqa: BLE001 - fall back to the native CSV files
            first = (str(exc).splitlines() or [""])[0]
            self.notes.append(
                f"inputs through the pipeline's readers failed ({type(exc).__name__}: {first})"
            )
        self._inputs_native()

    def _inputs_via_pipeline(self) -> None:
        from fusionkit.config.loader import load_config_data
        from fusionkit.engine.assembly import assemble
        from fusionkit.engine.inputs import load_inputs

        loaded = load_config_data(self.resolved, self.dir, source=str(self.dir / "resolved.yaml"))
        asm = assemble(loaded.model, loaded.registry, self.dir)
        inputs = load_inputs(asm)
        for name, sd in inputs.streams.items():
            self.streams[name] = {
                "t": np.asarray(sd.t),
                **{k: np.asarray(v) for k, v in sd.columns.items()},
            }
        ts, accs, stride = [], [], 1
        kept = 0
        for block in inputs.imu_blocks:
            ts.append(np.asarray(block.t)[::stride])
            accs.append(np.asarray(block.columns["acc_mps2"])[::stride])
            kept += len(ts[-1])
            if kept > 2 * MAX_POINTS:  # thin what is kept, and what follows
                t_all, a_all = np.concatenate(ts)[::2], np.concatenate(accs)[::2]
                ts, accs, kept, stride = [t_all], [a_all], len(t_all), stride * 2
        if ts:
            self.streams["imu"] = {"t": np.concatenate(ts), "acc_mps2": np.concatenate(accs)}

    def _inputs_native(self) -> None:
        inputs = self.resolved.get("inputs") or {}
        cols = {
            "gps": ("lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps"),
            "reference": ("lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps",
                          "roll_deg", "pitch_deg", "yaw_deg"),
            "imu": ("ax_mps2", "ay_mps2", "az_mps2"),
        }  # fmt: skip
        for stream, need in cols.items():
            entry = inputs.get(stream)
            if not isinstance(entry, Mapping) or not entry.get("path"):
                continue
            if entry.get("format", "fusionkit_csv") != "fusionkit_csv":
                self.notes.append(
                    f"{stream}: format {entry.get('format')} not read without the pipeline"
                )
                continue
            p = Path(entry["path"])
            tab = read_table(p if p.is_absolute() else self.dir / p)
            if tab is None or not all(c in tab for c in need):
                self.notes.append(f"{stream}: {p} not readable")
                continue
            d: dict[str, np.ndarray] = {"t": tab["t"]}
            if stream == "imu":
                d["acc_mps2"] = np.stack([tab[c] for c in need], axis=1)
            else:
                d["lat_rad"] = np.radians(tab["lat_deg"])
                d["lon_rad"] = np.radians(tab["lon_deg"])
                d["h_m"] = tab["h_m"]
                d["vel_n_mps"] = np.stack([tab["vn_mps"], tab["ve_mps"], tab["vd_mps"]], axis=1)
                if stream == "reference":
                    d["rpy_rad"] = np.radians(np.stack([tab[c] for c in need[6:]], axis=1))
            self.streams[stream] = d

    # derived -----------------------------------------------------------------------------------
    def origin(self) -> tuple[float, float, float]:
        t = self.traj
        ok = np.flatnonzero(np.isfinite(t["lat_rad"]))
        i = int(ok[0]) if ok.size else 0
        return float(t["lat_rad"][i]), float(t["lon_rad"][i]), float(t["h_m"][i])

    def ne(self, d: Mapping[str, np.ndarray], origin: tuple[float, float, float]) -> np.ndarray:
        from fusionkit.nav.earth import lla_to_ned

        return lla_to_ned(d["lat_rad"], d["lon_rad"], d["h_m"], *origin)

    def reference(self) -> dict[str, np.ndarray] | None:
        """The truth when the run has one, else the GNSS epochs inside outages (real data)."""
        if "reference" in self.streams:
            return self.streams["reference"]
        gps = self.streams.get("gps")
        if gps is None or not self.windows:
            return None
        t = gps["t"]
        m = np.zeros(t.size, bool)
        for a, b in self.windows:
            m |= (t >= a) & (t <= b)
        if "quality" in gps and np.any(gps["quality"][m] == 1):
            m &= gps["quality"] == 1
        if not m.any():
            return None
        return {k: v[m] for k, v in gps.items()}


def load_run(run_dir: Path) -> RunData:
    """Read a run directory: trajectory, report, resolved config, optional CSVs and the inputs."""
    return RunData(Path(run_dir))


# ============================================================================ drawing


def _mpl() -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return Figure, FigureCanvasAgg


def _figure(
    rows: int = 1, cols: int = 1, size: tuple[float, float] = (10.0, 6.0), **kw: Any
) -> tuple[Any, Any]:
    figure_cls, canvas_cls = _mpl()
    fig = figure_cls(figsize=size, layout="constrained")
    canvas_cls(fig)
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


def _shade(ax: Any, windows: Sequence[tuple[float, float]], label: bool = True) -> None:
    for i, (a, b) in enumerate(windows):
        ax.axvspan(
            a,
            b,
            color="#b4436c",
            alpha=0.12,
            lw=0,
            label="GPS outage" if label and i == 0 else None,
        )


def _thin(*arrays: np.ndarray) -> list[np.ndarray]:
    n = len(arrays[0]) if arrays else 0
    s = _stride(n)
    return [a[::s] for a in arrays]


def _in_windows(t: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    m = np.zeros(t.shape, bool)
    for a, b in windows:
        m |= (t >= a) & (t <= b)
    return m


def plot_trajectory(run: RunData, path: Path) -> Path:
    """Figs 9 and 12: the INS/GPS track, GPS points, withheld epochs and outage stretches."""
    fig, ax = _figure(size=(8.0, 8.0))
    a = ax[0, 0]
    o = run.origin()
    ne = run.ne(run.traj, o)
    t = run.traj["t"]
    ref = run.streams.get("reference")
    if ref is not None:
        rn = run.ne(ref, o)
        e_, n_ = _thin(rn[:, 1], rn[:, 0])
        a.plot(e_, n_, "k--", lw=0.8, label="reference")
    gps = run.streams.get("gps")
    if gps is not None:
        gn = run.ne(gps, o)
        w = _in_windows(gps["t"], run.windows)
        a.plot(gn[~w, 1], gn[~w, 0], "o", ms=4, mfc="none", mec="#555555", mew=0.7, label="GPS")
        if w.any():
            a.plot(
                gn[w, 1],
                gn[w, 0],
                "o",
                ms=4,
                mfc="none",
                mec="#d1495b",
                mew=0.9,
                label="GPS withheld",
            )
    e_, n_ = _thin(ne[:, 1], ne[:, 0])
    a.plot(e_, n_, "-", color="#2e86ab", lw=1.2, label="INS/GPS")
    for i, (w0, w1) in enumerate(run.windows):
        m = (t >= w0) & (t <= w1)
        a.plot(
            ne[m, 1],
            ne[m, 0],
            "-",
            color="#f18f01",
            lw=3.0,
            alpha=0.8,
            label="INS/GPS in outage" if i == 0 else None,
        )
    a.set_xlabel("east [m]")
    a.set_ylabel("north [m]")
    a.set_aspect("equal", adjustable="datalim")
    a.grid(alpha=0.3)
    a.legend(loc="best", fontsize=8)
    a.set_title(f"{run.name}: trajectory (cf. paper Figs 9, 12)")
    return _save(fig, path)


def plot_velocity(run: RunData, path: Path) -> Path:
    """Fig. 10: north and east velocity, INS/GPS against GPS, outages shaded."""
    fig, ax = _figure(2, 1, size=(10.0, 6.5), sharex=True)
    t = run.traj["t"]
    gps = run.streams.get("gps")
    ref = run.streams.get("reference")
    for i, name in enumerate(("north", "east")):
        a = ax[i, 0]
        _shade(a, run.windows, label=i == 0)
        if ref is not None:
            rt, rv = _thin(ref["t"], ref["vel_n_mps"][:, i])
            a.plot(rt, rv, "k--", lw=0.7, label="reference")
        if gps is not None:
            a.plot(
                gps["t"],
                gps["vel_n_mps"][:, i],
                "o",
                ms=2.5,
                mfc="none",
                mec="#555555",
                mew=0.6,
                label="GPS",
            )
        tt, vv = _thin(t, run.traj["vel_n_mps"][:, i])
        a.plot(tt, vv, "-", color="#2e86ab", lw=1.0, label="INS/GPS")
        a.set_ylabel(f"V {name} [m/s]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="best", fontsize=8)
    ax[1, 0].set_xlabel("t [s]")
    ax[0, 0].set_title(f"{run.name}: velocity (cf. paper Fig. 10)")
    return _save(fig, path)


def plot_velocity_outages(
    run: RunData, path: Path, margin_s: float = 15.0, max_windows: int = 6
) -> Path | None:
    """Fig. 11: velocity around each outage (at most ``max_windows``)."""
    wins = run.windows[:max_windows]
    if not wins:
        return None
    fig, ax = _figure(2, len(wins), size=(4.0 * len(wins) + 1.0, 6.0))
    t = run.traj["t"]
    gps = run.streams.get("gps")
    ref = run.streams.get("reference")
    for j, (w0, w1) in enumerate(wins):
        lo, hi = w0 - margin_s, w1 + margin_s
        for i, name in enumerate(("north", "east")):
            a = ax[i, j]
            a.axvspan(w0, w1, color="#b4436c", alpha=0.12, lw=0)
            if ref is not None:
                m = (ref["t"] >= lo) & (ref["t"] <= hi)
                a.plot(ref["t"][m], ref["vel_n_mps"][m, i], "k--", lw=0.7, label="reference")
            if gps is not None:
                m = (gps["t"] >= lo) & (gps["t"] <= hi)
                a.plot(
                    gps["t"][m],
                    gps["vel_n_mps"][m, i],
                    "o",
                    ms=3,
                    mfc="none",
                    mec="#555555",
                    label="GPS",
                )
            m = (t >= lo) & (t <= hi)
            a.plot(t[m], run.traj["vel_n_mps"][m, i], "-", color="#2e86ab", lw=1.0, label="INS/GPS")
            a.grid(alpha=0.3)
            if j == 0:
                a.set_ylabel(f"V {name} [m/s]")
            if i == 0:
                a.set_title(f"outage [{w0:g}, {w1:g}] s")
            else:
                a.set_xlabel("t [s]")
    ax[0, 0].legend(loc="best", fontsize=7)
    return _save(fig, path)


def plot_specific_force(run: RunData, path: Path) -> Path | None:
    """Fig. 8: body specific forces along x and y."""
    imu = run.streams.get("imu")
    if imu is None:
        return None
    fig, ax = _figure(2, 1, size=(10.0, 5.5), sharex=True)
    t, fx, fy = _thin(imu["t"], imu["acc_mps2"][:, 0], imu["acc_mps2"][:, 1])
    for i, (f, name) in enumerate(((fx, "x"), (fy, "y"))):
        a = ax[i, 0]
        _shade(a, run.windows, label=i == 0)
        a.plot(t, f, "-", color="#2e86ab", lw=0.5)
        a.set_ylabel(f"f_{name} body [m/s²]")
        a.grid(alpha=0.3)
    ax[1, 0].set_xlabel("t [s]")
    ax[0, 0].set_title(f"{run.name}: specific forces, body frame (cf. paper Fig. 8)")
    return _save(fig, path)


def _sigmas_at(
    run: RunData, t: np.ndarray, lat: np.ndarray, h: np.ndarray
) -> dict[str, np.ndarray]:
    """The filter's 1-sigma of the position and velocity errors at times ``t`` [m, m/s, rad]."""
    st = run.states
    if st is None:
        return {}
    from fusionkit.nav.earth import radii

    out = {}
    r_m, r_p = radii(lat)
    conv = {
        "n": ("sigma_dlat", r_m + h),
        "e": ("sigma_dlon", (r_p + h) * np.cos(lat)),
        "h": ("sigma_dh", 1.0),
        "vn": ("sigma_dVn", 1.0),
        "ve": ("sigma_dVe", 1.0),
        "yaw": ("sigma_phiD", 1.0),
    }
    for key, (col, scale) in conv.items():
        if col in st:
            # sigma held from the last filter epoch (step interpolation)
            idx = np.clip(np.searchsorted(st["t"], t, side="right") - 1, 0, len(st["t"]) - 1)
            out[key] = st[col][idx] * scale
    return out


def plot_errors(run: RunData, path: Path) -> Path | None:
    """Errors against the reference with the filter's 3-sigma envelopes."""
    ref = run.reference()
    if ref is None:
        return None
    from fusionkit.eval.metrics import errors_at_reference

    err = errors_at_reference(run.traj, ref)
    t = err["t"]
    rows = [
        ("north [m]", err["pos_ned_m"][:, 0], "n"),
        ("east [m]", err["pos_ned_m"][:, 1], "e"),
        ("height [m]", err["h_m"], "h"),
    ]
    if "vel_n_mps" in err:
        rows += [
            ("V north [m/s]", err["vel_n_mps"][:, 0], "vn"),
            ("V east [m/s]", err["vel_n_mps"][:, 1], "ve"),
        ]
    if "rpy_rad" in err:
        rows.append(("yaw [deg]", np.degrees(err["rpy_rad"][:, 2]), "yaw"))
    sig = _sigmas_at(run, t, ref["lat_rad"], ref["h_m"])
    fig, ax = _figure(len(rows), 1, size=(10.0, 1.9 * len(rows) + 0.8), sharex=True)
    for i, (label, e, key) in enumerate(rows):
        a = ax[i, 0]
        _shade(a, run.windows, label=i == 0)
        tt, ee = _thin(t, e)
        a.plot(tt, ee, "-", color="#2e86ab", lw=0.8, label="error")
        if key in sig:
            s = 3.0 * sig[key] * (180.0 / math.pi if key == "yaw" else 1.0)
            tt, ss = _thin(t, s)
            a.plot(tt, ss, "-", color="#888888", lw=0.7, label="±3σ (filter)")
            a.plot(tt, -ss, "-", color="#888888", lw=0.7)
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="best", fontsize=8)
    ax[-1, 0].set_xlabel("t [s]")
    src = "reference" if "reference" in run.streams else "withheld GNSS epochs"
    ax[0, 0].set_title(f"{run.name}: errors against the {src} (computed - true)")
    return _save(fig, path)


def plot_regimes(run: RunData, path: Path) -> Path:
    """The regime timeline, with innovation-gate rejections marked."""
    fig, ax = _figure(size=(10.0, 2.6))
    a = ax[0, 0]
    t = run.traj["t"]
    mode = run.traj["mode"]
    names = [m for m in MODE_COLORS if np.any(mode == m)] + sorted(
        set(mode.tolist()) - set(MODE_COLORS)
    )
    if t.size:
        change = np.flatnonzero(mode[1:] != mode[:-1]) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [t.size - 1]])
        for s, e in zip(starts, ends):
            m = str(mode[s])
            a.broken_barh(
                [(t[s], max(t[e] - t[s], 1e-9))], (0.0, 1.0), color=MODE_COLORS.get(m, "#333333")
            )
    for m in names:
        a.plot([], [], "s", color=MODE_COLORS.get(m, "#333333"), label=m)
    rej = [e["t"] for e in run.events if e.get("event") == "rejected"]
    if rej:
        a.plot(rej, np.full(len(rej), 1.1), "v", color="#d1495b", ms=5, label="gate rejection")
    _shade(a, run.windows, label=False)
    a.set_ylim(0.0, 1.25)
    a.set_yticks([])
    a.set_xlabel("t [s]")
    a.legend(loc="upper left", ncol=len(names) + 1, fontsize=8)
    a.set_title(f"{run.name}: regimes")
    return _save(fig, path)


def plot_gains(run: RunData, path: Path) -> Path | None:
    """Damping gains over time (gains.csv: t, k1_per_s, k2_per_m)."""
    g = run.gains
    if g is None or "t" not in g:
        return None
    cols = [c for c in ("k1_per_s", "k2_per_m") if c in g]
    if not cols:
        return None
    fig, ax = _figure(len(cols), 1, size=(10.0, 2.2 * len(cols) + 0.6), sharex=True)
    for i, c in enumerate(cols):
        a = ax[i, 0]
        _shade(a, run.windows, label=i == 0)
        a.step(g["t"], g[c], where="post", color="#2e86ab", lw=1.0)
        a.set_ylabel({"k1_per_s": "k1 [1/s]", "k2_per_m": "k2 [1/m]"}[c])
        a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("t [s]")
    ax[0, 0].set_title(f"{run.name}: damping gains")
    return _save(fig, path)


def _gate_probability(run: RunData) -> float:
    p = (run.resolved.get("filter") or {}).get("gate_probability")
    return float(p) if isinstance(p, (int, float)) else 0.9999


def plot_nis(run: RunData, path: Path) -> Path | None:
    """The rejected measurements' Shock (eq. 12, from events.csv) against the gate thresholds."""
    from scipy.stats import chi2

    prob = _gate_probability(run)
    fig, ax = _figure(size=(10.0, 3.8))
    a = ax[0, 0]
    _shade(a, run.windows)
    rej = [
        e
        for e in run.events
        if e.get("event") == "rejected" and isinstance(e.get("shock"), (int, float))
    ]
    if not rej:
        return None
    a.semilogy(
        [e["t"] for e in rej],
        [max(e["shock"], 1e-6) for e in rej],
        "v",
        color="#d1495b",
        ms=5,
        label="rejected",
    )
    for d in (3, 6):
        a.axhline(chi2.ppf(prob, d), color="#d1495b", lw=0.8, ls=":", label=f"gate, dim {d}")
    a.set_xlabel("t [s]")
    a.set_ylabel("Shock (eq. 12)")
    a.grid(alpha=0.3, which="both")
    a.legend(loc="best", fontsize=8)
    a.set_title(f"{run.name}: innovation gate (P = {prob})")
    return _save(fig, path)


# ============================================================================ pages


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _metrics_table(report: Mapping[str, Any]) -> list[str]:
    m = report.get("metrics") or {}
    wins = m.get("windows") or []
    lines: list[str] = []
    if wins:
        lines += [
            "| outage [s] | N RMS [m] | E RMS [m] | VN RMS [m/s] | VE RMS [m/s] "
            "| max horiz [m] | end [m] | drift [%] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        rows = [*wins, {**(m.get("pooled") or {}), "label": "pooled"}] if len(wins) > 1 else wins
        for w in rows:
            label = w.get("label") or f"{w['t0']:g}–{w['t1']:g}"
            lines.append(
                f"| {label} | {_fmt(w.get('rms_n_m'))} | {_fmt(w.get('rms_e_m'))} | "
                f"{_fmt(w.get('rms_vn_mps'))} | {_fmt(w.get('rms_ve_mps'))} | "
                f"{_fmt(w.get('max_h_m'))} | {_fmt(w.get('end_h_m'))} | "
                f"{_fmt(w.get('drift_pct'), 2)} |"
            )
        lines.append("")
    whole = m.get("whole") or {}
    if whole:
        lines += [
            "Whole run (navigation epochs): horizontal RMS "
            f"{_fmt(whole.get('rms_h_m'))} m, vertical RMS {_fmt(whole.get('rms_v_m'))} m, "
            f"yaw RMS {_fmt(whole.get('rms_yaw_deg'))} deg.",
            "",
        ]
    return lines


CAPTIONS = {
    "trajectory": "Trajectory: INS/GPS output (line), GPS fixes (circles), withheld fixes (red) "
    "and the outage stretches (orange); cf. paper Figs 9 and 12.",
    "velocity": "North and east velocity, INS/GPS against GPS, outages shaded; cf. Fig. 10.",
    "velocity_outages": "Velocity around each outage; cf. Fig. 11.",
    "specific_force": "Body specific forces along x and y; cf. Fig. 8.",
    "errors": "Errors (computed - true) with the filter's 3-sigma envelopes from states.csv.",
    "regimes": "Regime timeline (INIT, COARSE, FINE, NAV, PRED) and innovation-gate rejections.",
    "gains": "Damping gains k1, k2 over time (gains.csv).",
    "nis": "Innovation test statistic (eq. 12, with the inverse) of the rejected measurements "
    "against the chi-square gate.",
}


def cmd_report(run_dir: Path) -> int:
    """``fusionkit report RUN_DIR``: write RUN_DIR/report/*.png and index.md.

    Returns
    -------
    int
        0 ok; 2 when matplotlib is missing (one line on stderr).

    Raises
    ------
    InputError
        Not a run directory (no trajectory.csv) or a malformed trajectory.csv.
    """
    try:
        _mpl()
    except ImportError:
        print(_NO_MPL, file=sys.stderr)
        return 2
    run_dir = Path(run_dir)
    run = RunData(run_dir)
    out = run_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    plots: dict[str, Callable[[RunData, Path], Path | None]] = {
        "trajectory": plot_trajectory,
        "velocity": plot_velocity,
        "velocity_outages": plot_velocity_outages,
        "specific_force": plot_specific_force,
        "errors": plot_errors,
        "regimes": plot_regimes,
        "gains": plot_gains,
        "nis": plot_nis,
    }
    made: list[str] = []
    for name, fn in plots.items():
        try:
            p = fn(run, out / f"{name}.png")
        except Exception as exc:  # noqa: BLE001 - one broken figure must not lose the others
            run.notes.append(f"{name}.png not drawn: {type(exc).__name__}: {exc}")
            continue
        if p is not None:
            made.append(name)
        else:
            (out / f"{name}.png").unlink(missing_ok=True)
    rep = run.report
    counts = rep.get("counts") or {}
    lines = [f"# Run report: {run.name}", ""]
    desc = run.resolved.get("description")
    if desc:
        lines += [str(desc), ""]
    if counts:
        lines += [
            f"IMU samples {counts.get('imu_samples', '–')}; "
            f"GPS epochs {counts.get('gps_epochs', '–')} "
            f"(used {counts.get('gps_used', '–')}, rejected {counts.get('gps_rejected', '–')}, "
            f"withheld {counts.get('gps_withheld', '–')}); outages "
            + (", ".join(f"[{a:g}, {b:g}]" for a, b in run.windows) or "none")
            + ".",
            "",
        ]
    lines += _metrics_table(rep)
    for name in made:
        lines += [
            f"## {name.replace('_', ' ')}",
            "",
            f"![{name}]({name}.png)",
            "",
            CAPTIONS[name],
            "",
        ]
    if run.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in run.notes] + [""]
    (out / "index.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"fusionkit report: {len(made)} figures and {out / 'index.md'}", file=sys.stderr)
    return 0


def plot_compare(a: RunData, b: RunData, out: Path) -> list[str]:
    """Overlay two runs: trajectory, velocity, horizontal error, gains."""
    made = []
    colors = ("#2e86ab", "#f18f01")
    o = a.origin()
    fig, ax = _figure(size=(8.0, 8.0))
    g = a.streams.get("gps") or b.streams.get("gps")
    if g is not None:
        gn = a.ne(g, o)
        ax[0, 0].plot(gn[:, 1], gn[:, 0], "o", ms=3, mfc="none", mec="#888888", label="GPS")
    for run, c in zip((a, b), colors):
        ne = run.ne(run.traj, o)
        e_, n_ = _thin(ne[:, 1], ne[:, 0])
        ax[0, 0].plot(e_, n_, "-", color=c, lw=1.1, label=run.name)
    ax[0, 0].set_aspect("equal", adjustable="datalim")
    ax[0, 0].set_xlabel("east [m]")
    ax[0, 0].set_ylabel("north [m]")
    ax[0, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    _save(fig, out / "trajectory.png")
    made.append("trajectory")

    fig, ax = _figure(2, 1, size=(10.0, 6.0), sharex=True)
    for i, name in enumerate(("north", "east")):
        _shade(ax[i, 0], a.windows, label=i == 0)
        if g is not None:
            ax[i, 0].plot(
                g["t"], g["vel_n_mps"][:, i], "o", ms=2, mfc="none", mec="#888888", label="GPS"
            )
        for run, c in zip((a, b), colors):
            tt, vv = _thin(run.traj["t"], run.traj["vel_n_mps"][:, i])
            ax[i, 0].plot(tt, vv, "-", color=c, lw=0.9, label=run.name)
        ax[i, 0].set_ylabel(f"V {name} [m/s]")
        ax[i, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    ax[1, 0].set_xlabel("t [s]")
    _save(fig, out / "velocity.png")
    made.append("velocity")

    from fusionkit.eval.metrics import errors_at_reference

    refs = [(run, run.reference()) for run in (a, b)]
    if any(r is not None for _, r in refs):
        fig, ax = _figure(size=(10.0, 4.0))
        _shade(ax[0, 0], a.windows)
        for (run, ref), c in zip(refs, colors):
            if ref is None:
                continue
            err = errors_at_reference(run.traj, ref)
            tt, hh = _thin(err["t"], err["horiz_m"])
            ax[0, 0].plot(tt, hh, "-", color=c, lw=0.9, label=run.name)
        ax[0, 0].set_ylabel("horizontal error [m]")
        ax[0, 0].set_xlabel("t [s]")
        ax[0, 0].grid(alpha=0.3)
        ax[0, 0].legend(fontsize=8)
        _save(fig, out / "horizontal_error.png")
        made.append("horizontal_error")
    if a.gains is not None or b.gains is not None:
        fig, ax = _figure(2, 1, size=(10.0, 4.6), sharex=True)
        for run, c in zip((a, b), colors):
            if run.gains is None:
                continue
            for i, col in enumerate(("k1_per_s", "k2_per_m")):
                if col in run.gains:
                    ax[i, 0].step(
                        run.gains["t"],
                        run.gains[col],
                        where="post",
                        color=c,
                        lw=1.0,
                        label=run.name,
                    )
        ax[0, 0].set_ylabel("k1 [1/s]")
        ax[1, 0].set_ylabel("k2 [1/m]")
        ax[1, 0].set_xlabel("t [s]")
        ax[0, 0].legend(fontsize=8)
        _save(fig, out / "gains.png")
        made.append("gains")
    return made


def cmd_compare(a: Path, b: Path, out: Path | None = None) -> int:
    """``fusionkit compare RUN_A RUN_B [--out DIR]``: overlays and a side-by-side metrics page.

    The default ``out`` is ``RUN_A/../compare_<A>_<B>``. Returns 0, or 2 when
    matplotlib is missing.
    """
    try:
        _mpl()
    except ImportError:
        print(_NO_MPL, file=sys.stderr)
        return 2
    ra, rb = RunData(Path(a)), RunData(Path(b))
    out = (
        Path(out) if out is not None else Path(a).resolve().parent / f"compare_{ra.name}_{rb.name}"
    )
    out.mkdir(parents=True, exist_ok=True)
    made = plot_compare(ra, rb, out)
    lines = [f"# Compare: {ra.name} vs {rb.name}", ""]
    wa = ((ra.report.get("metrics") or {}).get("windows")) or []
    wb = ((rb.report.get("metrics") or {}).get("windows")) or []
    if wa or wb:
        keys = [
            ("rms_n_m", "N RMS [m]"),
            ("rms_e_m", "E RMS [m]"),
            ("rms_vn_mps", "VN RMS [m/s]"),
            ("rms_ve_mps", "VE RMS [m/s]"),
            ("max_h_m", "max horiz [m]"),
            ("end_h_m", "end [m]"),
        ]
        lines += [
            "| outage [s] | metric | " + ra.name + " | " + rb.name + " | B - A |",
            "|---|---|---|---|---|",
        ]
        for i in range(max(len(wa), len(wb))):
            x = wa[i] if i < len(wa) else {}
            y = wb[i] if i < len(wb) else {}
            span = x or y
            for k, label in keys:
                va, vb = x.get(k), y.get(k)
                d = (
                    vb - va
                    if isinstance(va, (int, float)) and isinstance(vb, (int, float))
                    else None
                )
                lines.append(
                    f"| {span.get('t0', 0):g}–{span.get('t1', 0):g} | {label} | {_fmt(va)} | "
                    f"{_fmt(vb)} | {_fmt(d)} |"
                )
        lines.append("")
    for name in made:
        lines += [f"## {name.replace('_', ' ')}", "", f"![{name}]({name}.png)", ""]
    notes = [f"{ra.name}: {n}" for n in ra.notes] + [f"{rb.name}: {n}" for n in rb.notes]
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    (out / "index.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"fusionkit compare: {len(made)} figures and {out / 'index.md'}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fusionkit.study.report RUN_DIR``, or ``RUN_A RUN_B [--out DIR]`` to compare."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m fusionkit.study.report")
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    try:
        if len(args.runs) == 1:
            return cmd_report(Path(args.runs[0]))
        if len(args.runs) == 2:
            return cmd_compare(
                Path(args.runs[0]), Path(args.runs[1]), Path(args.out) if args.out else None
            )
        p.error("give one run directory, or two to compare")
    except InputError as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
