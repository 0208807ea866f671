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

    def __init__(self, run_dir: Path, inputs: bool = True, imu: bool = True) -> None:
        """``inputs=False``: the run directory's files only; ``imu=False``: no IMU blocks."""
        self.dir = run_dir
        self._want_imu = imu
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
        sm = run_dir / "trajectory_smoothed.csv"
        self.smoothed = read_trajectory(sm) if sm.exists() else None
        self.states_smoothed = read_table(run_dir / "states_smoothed.csv")
        pp = run_dir / "provenance.json"
        self.provenance: dict[str, Any] = json.loads(pp.read_text()) if pp.exists() else {}
        w = self.report.get("warnings")
        self.warnings: list[Any] = list(w) if isinstance(w, list) else []
        t = self.traj["t"]
        t_first = float(t[0]) if t.size else 0.0
        #: the plots' time origin: the first trajectory row when times are large (GNSS seconds,
        #: UNIX time), else 0 (a simulated drive's t), so that axes read seconds, not "+1.75e9"
        self.t_axis0 = t_first if abs(t_first) >= 1e5 else 0.0
        self.t_label = (
            f"t - t0 [s]  (t0 = {self.t_axis0:.3f} s of the input files' time scale)"
            if self.t_axis0
            else "t [s]"
        )
        self.notes: list[str] = []
        self.streams: dict[str, dict[str, np.ndarray]] = {}
        if inputs:
            self._load_inputs()

    def pred_spans(self) -> list[tuple[float, float]]:
        """Stretches in PRED (no GNSS update applied) outside the configured outages
        ``[(t0, t1), ...]``: too few satellites, rejected, low-quality or missing fixes."""
        if getattr(self, "_pred", None) is None:
            t = self.traj["t"]
            pred = self.traj["mode"] == "PRED"
            pred &= ~_in_windows(t, self.windows)
            spans: list[tuple[float, float]] = []
            if pred.any():
                d = np.diff(pred.astype(np.int8), prepend=0, append=0)
                starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
                for s, e in zip(starts, ends):
                    a, b = float(t[s]), float(t[min(int(e) + 1, t.size - 1)])
                    # the epoch or two of PRED that follow a configured outage belong to it
                    if b - a < 2.0 and any(abs(a - w1) < 2.0 for _, w1 in self.windows):
                        continue
                    spans.append((a, b))
            self._pred = spans
        return list(self._pred)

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
        for block in inputs.imu_blocks if self._want_imu else ():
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
        if not self._want_imu:
            cols.pop("imu")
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


def load_run(run_dir: Path, inputs: bool = True, imu: bool = True) -> RunData:
    """Read a run directory: trajectory, report, resolved config, optional CSVs and the inputs
    (``inputs=False``: not them; ``imu=False``: all but the IMU)."""
    return RunData(Path(run_dir), inputs, imu)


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
    fig.savefig(path, dpi=DPI)
    return path


#: Figure resolution [dots per inch] of the PNGs (and of the images inlined in report.html).
DPI = 100
#: Styles used by every figure: one look per kind of GNSS fix and per kind of stretch.
GPS_USED = {"marker": "o", "ls": "none", "ms": 3.5, "mfc": "none", "mec": "#555555", "mew": 0.7}
GPS_WITHHELD = {"marker": "x", "ls": "none", "ms": 4.0, "color": "#c2185b", "mew": 1.0}
OUTAGE_SPAN = {"color": "#c2185b", "alpha": 0.13, "lw": 0}
PRED_SPAN = {"facecolor": "none", "edgecolor": "#777777", "hatch": "////", "alpha": 0.45, "lw": 0}
NO_NAV_MODES = ("INIT", "COARSE")


def _tx(run: RunData, t: Any) -> Any:
    """Times on the plots' axis: seconds since :attr:`RunData.t_axis0`."""
    return np.asarray(t, dtype=np.float64) - run.t_axis0


def _time_axis(ax: Any, run: RunData) -> None:
    from matplotlib.ticker import ScalarFormatter

    fmt = ScalarFormatter(useOffset=False)
    fmt.set_scientific(False)
    ax.xaxis.set_major_formatter(fmt)
    ax.set_xlabel(run.t_label)


def _shade(ax: Any, run: RunData, label: bool = True) -> None:
    """Configured outages (GNSS withheld) filled, other stretches without an applied GNSS
    update (PRED: too few satellites, rejected or missing fixes) hatched."""
    for i, (a, b) in enumerate(run.windows):
        ax.axvspan(
            *_tx(run, [a, b]), **OUTAGE_SPAN, label="GNSS withheld (outage)" if label and i == 0 else None
        )
    for i, (a, b) in enumerate(run.pred_spans()):
        ax.axvspan(
            *_tx(run, [a, b]), **PRED_SPAN, label="no GNSS applied (PRED)" if label and i == 0 else None
        )


def _thin(*arrays: np.ndarray) -> list[np.ndarray]:
    n = len(arrays[0]) if arrays else 0
    s = _stride(n)
    return [a[::s] for a in arrays]


def _gapped(t: np.ndarray, *ys: np.ndarray, factor: float = 5.0) -> list[np.ndarray]:
    """``t, *ys`` with a NaN row inserted at each time gap longer than ``factor`` times the
    median step, so that a line is not drawn across the gap (between outage windows, say)."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 3:
        return [t, *ys]
    dt = np.diff(t)
    gap = np.flatnonzero(dt > factor * max(float(np.median(dt)), 1e-12)) + 1
    if gap.size == 0:
        return [t, *ys]
    out = [np.insert(t, gap, np.nan)]
    for y in ys:
        out.append(np.insert(np.asarray(y, dtype=np.float64), gap, np.nan, axis=0))
    return out


def _in_windows(t: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    m = np.zeros(t.shape, bool)
    for a, b in windows:
        m |= (t >= a) & (t <= b)
    return m


def _gps_points(ax: Any, run: RunData, t: np.ndarray, x: np.ndarray, y: np.ndarray, label: bool) -> None:
    """GNSS fixes, used ones and withheld ones (inside a configured outage) in their own style."""
    w = _in_windows(t, run.windows)
    ax.plot(x[~w], y[~w], **GPS_USED, label="GNSS fix" if label else None)
    if w.any():
        ax.plot(x[w], y[w], **GPS_WITHHELD, label="GNSS fix withheld" if label else None)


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
        _gps_points(a, run, gps["t"], gn[:, 1], gn[:, 0], True)
    nav = ~np.isin(run.traj["mode"], NO_NAV_MODES)
    e_, n_ = _thin(np.where(nav, ne[:, 1], np.nan), np.where(nav, ne[:, 0], np.nan))
    a.plot(e_, n_, "-", color="#2e86ab", lw=1.2, label="INS/GPS")
    for i, (w0, w1) in enumerate(run.pred_spans()):
        m = (t >= w0) & (t <= w1)
        a.plot(ne[m, 1], ne[m, 0], "-", color="#777777", lw=2.5, alpha=0.8,
               label="INS/GPS, no GNSS applied (PRED)" if i == 0 else None)  # fmt: skip
    for i, (w0, w1) in enumerate(run.windows):
        m = (t >= w0) & (t <= w1)
        a.plot(ne[m, 1], ne[m, 0], "-", color="#c2185b", lw=3.0, alpha=0.8,
               label="INS/GPS in outage" if i == 0 else None)  # fmt: skip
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
        _shade(a, run, label=i == 0)
        if ref is not None:
            rt, rv = _thin(ref["t"], ref["vel_n_mps"][:, i])
            a.plot(_tx(run, rt), rv, "k--", lw=0.7, label="reference")
        if gps is not None:
            _gps_points(a, run, gps["t"], _tx(run, gps["t"]), gps["vel_n_mps"][:, i], i == 0)
        tt, vv = _thin(t, run.traj["vel_n_mps"][:, i])
        a.plot(_tx(run, tt), vv, "-", color="#2e86ab", lw=1.0, label="INS/GPS")
        a.set_ylabel(f"V {name} [m/s]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="best", fontsize=8)
    _time_axis(ax[1, 0], run)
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
            _shade(a, run, label=i == 0 and j == 0)
            if ref is not None:
                m = (ref["t"] >= lo) & (ref["t"] <= hi)
                a.plot(_tx(run, ref["t"][m]), ref["vel_n_mps"][m, i], "k--", lw=0.7, label="reference")
            if gps is not None:
                m = (gps["t"] >= lo) & (gps["t"] <= hi)
                _gps_points(a, run, gps["t"][m], _tx(run, gps["t"][m]), gps["vel_n_mps"][m, i],
                            i == 0 and j == 0)  # fmt: skip
            m = (t >= lo) & (t <= hi)
            a.plot(_tx(run, t[m]), run.traj["vel_n_mps"][m, i], "-", color="#2e86ab", lw=1.0,
                   label="INS/GPS")  # fmt: skip
            a.set_xlim(*_tx(run, [lo, hi]))
            a.grid(alpha=0.3)
            if j == 0:
                a.set_ylabel(f"V {name} [m/s]")
            if i == 0:
                a.set_title(f"outage [{w0 - run.t_axis0:g}, {w1 - run.t_axis0:g}] s")
            else:
                _time_axis(a, run)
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
        _shade(a, run, label=i == 0)
        tg, fg = _gapped(t, f)
        a.plot(_tx(run, tg), fg, "-", color="#2e86ab", lw=0.5)
        a.set_ylabel(f"f_{name} body [m/s²]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper right", fontsize=8)
    _time_axis(ax[1, 0], run)
    ax[0, 0].set_title(f"{run.name}: specific forces, body frame (cf. paper Fig. 8)")
    return _save(fig, path)


def _sigmas_at(
    states: Mapping[str, np.ndarray] | None,
    t: np.ndarray,
    lat: np.ndarray,
    h: np.ndarray,
    yaw: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The filter's 1-sigma of the position, velocity and attitude errors at times ``t``
    [m, m/s, rad], from a states table (``states.csv`` or ``states_smoothed.csv``).

    Roll and pitch: the tilt errors ``phiN, phiE`` (NED) turned into the body's heading
    ``yaw`` (their correlation neglected)."""
    st = states
    if st is None or "t" not in st or len(st["t"]) == 0:
        return {}
    from fusionkit.nav.earth import radii

    out: dict[str, np.ndarray] = {}
    r_m, r_p = radii(lat)
    # sigma held from the last filter epoch (step interpolation)
    idx = np.clip(np.searchsorted(st["t"], t, side="right") - 1, 0, len(st["t"]) - 1)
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
            out[key] = st[col][idx] * scale
    if yaw is not None and "sigma_phiN" in st and "sigma_phiE" in st:
        sn, se = st["sigma_phiN"][idx], st["sigma_phiE"][idx]
        c2, s2 = np.cos(yaw) ** 2, np.sin(yaw) ** 2
        out["roll"] = np.sqrt(c2 * sn**2 + s2 * se**2)
        out["pitch"] = np.sqrt(s2 * sn**2 + c2 * se**2)
    return out


def _error_rows(
    run: RunData, traj: Mapping[str, np.ndarray], ref: Mapping[str, np.ndarray]
) -> tuple[np.ndarray, list[tuple[str, str, np.ndarray]]]:
    """Errors of ``traj`` at the reference epochs, NaN where the run was not navigating
    (INIT, COARSE: the alignment's fixed output is not an estimate)."""
    from fusionkit.eval.metrics import errors_at_reference

    err = errors_at_reference(traj, ref)
    t = err["t"]
    tm = traj["t"]
    i = np.clip(np.searchsorted(tm, t, side="right") - 1, 0, max(len(tm) - 1, 0))
    off = np.isin(traj["mode"][i], NO_NAV_MODES) if len(tm) else np.ones(t.size, bool)
    off |= t < tm[0] if len(tm) else True

    def masked(x: np.ndarray) -> np.ndarray:
        return np.where(off, np.nan, x)

    rows = [
        ("north [m]", "n", masked(err["pos_ned_m"][:, 0])),
        ("east [m]", "e", masked(err["pos_ned_m"][:, 1])),
        ("height [m]", "h", masked(err["h_m"])),
    ]
    if "vel_n_mps" in err:
        rows += [
            ("V north [m/s]", "vn", masked(err["vel_n_mps"][:, 0])),
            ("V east [m/s]", "ve", masked(err["vel_n_mps"][:, 1])),
        ]
    if "rpy_rad" in err:
        for k, (label, key) in enumerate((("roll [deg]", "roll"), ("pitch [deg]", "pitch"),
                                          ("yaw [deg]", "yaw"))):  # fmt: skip
            rows.append((label, key, masked(np.degrees(err["rpy_rad"][:, k]))))
    return t, rows


def plot_errors(run: RunData, path: Path) -> Path | None:
    """Errors against the reference with the filter's 3-sigma envelopes; the smoothed
    estimate's too when the run has ``trajectory_smoothed.csv``."""
    ref = run.reference()
    if ref is None:
        return None
    yaw = ref["rpy_rad"][:, 2] if "rpy_rad" in ref else None
    series = [("forward", "#2e86ab", "#7fb3cc", run.traj, run.states)]
    if run.smoothed is not None:
        series.append(("smoothed", "#2a9d3f", "#8fcf9c", run.smoothed, run.states_smoothed))
    t, rows = _error_rows(run, run.traj, ref)
    fig, ax = _figure(len(rows), 1, size=(10.0, 1.7 * len(rows) + 0.9), sharex=True)
    for name, color, scolor, traj, states in series:
        ts, srows = _error_rows(run, traj, ref)
        sig = _sigmas_at(states, ts, ref["lat_rad"], ref["h_m"], yaw)
        nav = ~np.isnan(srows[0][2])
        for i, (label, key, e) in enumerate(srows):
            a = ax[i, 0]
            if name == "forward":
                _shade(a, run, label=i == 0)
            tt, ee = _gapped(*_thin(ts, e))
            a.plot(_tx(run, tt), ee, "-", color=color, lw=0.8, label=f"error ({name})")
            if key in sig:
                s = 3.0 * sig[key] * (180.0 / math.pi if key in ("roll", "pitch", "yaw") else 1.0)
                tt, ss = _gapped(*_thin(ts, np.where(nav, s, np.nan)))
                a.plot(_tx(run, tt), ss, "--", color=scolor, lw=0.8, label=f"±3σ ({name})")
                a.plot(_tx(run, tt), -ss, "--", color=scolor, lw=0.8)
            a.set_ylabel(label)
            a.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper left", fontsize=7, ncol=3)
    _time_axis(ax[-1, 0], run)
    src = "reference" if "reference" in run.streams else "withheld GNSS epochs"
    ax[0, 0].set_title(f"{run.name}: errors against the {src} (computed - true), from navigation on")
    return _save(fig, path)


def plot_regimes(run: RunData, path: Path) -> Path:
    """The regime timeline, with innovation-gate rejections marked."""
    fig, ax = _figure(size=(10.0, 2.8))
    a = ax[0, 0]
    t = run.traj["t"]
    mode = run.traj["mode"]
    names = [m for m in MODE_COLORS if np.any(mode == m)] + sorted(
        set(mode.tolist()) - set(MODE_COLORS)
    )
    tx = _tx(run, t)
    if t.size:
        change = np.flatnonzero(mode[1:] != mode[:-1]) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [t.size - 1]])
        for s, e in zip(starts, ends):
            m = str(mode[s])
            a.broken_barh(
                [(tx[s], max(tx[e] - tx[s], 1e-9))], (0.0, 1.0), color=MODE_COLORS.get(m, "#333333")
            )
    for m in names:
        a.plot([], [], "s", color=MODE_COLORS.get(m, "#333333"), label=m)
    rej = [e["t"] for e in run.events if e.get("event") == "rejected"]
    if rej:
        a.plot(_tx(run, rej), np.full(len(rej), 1.1), "v", color="#d1495b", ms=5, label="gate rejection")
    for i, (w0, w1) in enumerate(run.windows):
        a.plot(_tx(run, [w0, w1]), [-0.12, -0.12], "-", color="#c2185b", lw=4,
               label="GNSS withheld (outage)" if i == 0 else None)  # fmt: skip
    a.set_ylim(-0.25, 1.3)
    a.set_yticks([])
    _time_axis(a, run)
    a.legend(loc="upper left", ncol=len(names) + 2, fontsize=8)
    a.set_title(f"{run.name}: regimes")
    return _save(fig, path)


def plot_gains(run: RunData, path: Path) -> Path | None:
    """Damping gains over time (gains.csv: t, k1_per_s, k2_per_m, control): solid where the
    control was applied, a thin dotted line where the gains were computed but not applied."""
    g = run.gains
    if g is None or "t" not in g:
        return None
    cols = [c for c in ("k1_per_s", "k2_per_m") if c in g]
    if not cols:
        return None
    applied = g["control"] > 0 if "control" in g else np.ones(len(g["t"]), bool)
    fig, ax = _figure(len(cols), 1, size=(10.0, 2.2 * len(cols) + 0.8), sharex=True)
    for i, c in enumerate(cols):
        a = ax[i, 0]
        _shade(a, run, label=i == 0)
        tx = _tx(run, g["t"])
        on = np.where(applied, g[c], np.nan)
        off = np.where(applied, np.nan, g[c])
        if applied.any():
            a.step(tx, on, where="post", color="#2e86ab", lw=1.2, label="applied")
        if (~applied).any():
            a.step(tx, off, where="post", color="#999999", lw=0.8, ls=":", label="computed, not applied")
        a.set_ylabel({"k1_per_s": "k1 [1/s]", "k2_per_m": "k2 [1/m]"}[c])
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper right", fontsize=8)
    _time_axis(ax[-1, 0], run)
    state = (
        "applied at every epoch"
        if applied.all()
        else "never applied in this run" if not applied.any()
        else f"applied at {int(applied.sum())} of {applied.size} epochs"
    )
    ax[0, 0].set_title(f"{run.name}: damping gains ({state})")
    return _save(fig, path)


def _gate_probability(run: RunData) -> float:
    p = (run.resolved.get("filter") or {}).get("gate_probability")
    return float(p) if isinstance(p, (int, float)) else 0.9999


def _rejections(run: RunData, prob: float) -> list[dict[str, Any]]:
    """The rejected measurements with their dimension: report.json's ``rejections`` (which carry
    the gate threshold, hence the dimension), else events.csv's (dimension unknown: 0)."""
    from scipy.stats import chi2

    rows = run.report.get("rejections")
    if not isinstance(rows, list) or not rows:
        rows = [e for e in run.events if e.get("event") == "rejected"]
    out = []
    for r in rows:
        if not isinstance(r.get("shock"), (int, float)) or not isinstance(r.get("t"), (int, float)):
            continue
        dim = 0
        thr = r.get("threshold")
        if isinstance(thr, (int, float)):
            gates = [float(chi2.ppf(prob, d)) for d in range(1, 16)]
            k = int(np.argmin([abs(g - thr) for g in gates]))
            dim = k + 1 if abs(gates[k] - thr) <= 1e-6 * max(thr, 1.0) else 0
        out.append({**r, "dim": dim})
    return out


#: Colour and line style of each innovation dimension's gate (and its rejections).
DIM_STYLES = {1: ("#1b9e77", "-"), 2: ("#d95f02", "--"), 3: ("#7570b3", "-."), 6: ("#e7298a", ":")}


def plot_nis(run: RunData, path: Path) -> Path | None:
    """The rejected measurements' Shock (eq. 12) against the gate of their own dimension,
    each dimension in its own colour; the accepted innovations' mean NIS per source as text."""
    from scipy.stats import chi2

    prob = _gate_probability(run)
    rej = _rejections(run, prob)
    if not rej:
        return None
    fig, ax = _figure(size=(10.0, 4.0))
    a = ax[0, 0]
    _shade(a, run)
    dims = sorted({r["dim"] for r in rej})
    extra = iter(("#66a61e", "#e6ab02", "#a6761d", "#666666"))
    for d in dims:
        color, ls = DIM_STYLES.get(d) or (next(extra, "#333333"), "-")
        mine = [r for r in rej if r["dim"] == d]
        sources = ", ".join(sorted({str(r.get("source", "?")) for r in mine}))
        a.semilogy(
            _tx(run, [r["t"] for r in mine]),
            [max(float(r["shock"]), 1e-6) for r in mine],
            "v",
            color=color,
            ms=6,
            label=f"rejected, dim {d or '?'} ({sources})",
        )
        if d:
            gate = float(chi2.ppf(prob, d))
            a.axhline(gate, color=color, lw=1.1, ls=ls, label=f"gate, dim {d}: {gate:.1f}")
    nis = run.report.get("nis") or {}
    text = "; ".join(
        f"{k}: mean {v['mean']:.2f} (n={v['n']})"
        for k, v in nis.items()
        if isinstance(v, Mapping) and isinstance(v.get("mean"), (int, float))
    )
    if text:
        a.text(0.01, 0.98, "mean NIS per dimension (about 1 when consistent): " + text,
               transform=a.transAxes, fontsize=7, va="top")  # fmt: skip
    _time_axis(a, run)
    a.set_ylabel("Shock (eq. 12)")
    a.grid(alpha=0.3, which="both")
    a.legend(loc="upper right", fontsize=7)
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
    "trajectory": "Trajectory: INS/GPS output from navigation on (blue line), GNSS fixes (grey "
    "circles), withheld fixes (magenta crosses), the configured outages (magenta) and other "
    "stretches without a GNSS update (grey, PRED); cf. paper Figs 9 and 12.",
    "velocity": "North and east velocity, INS/GPS against GNSS; configured outages filled, other "
    "PRED stretches hatched; cf. Fig. 10.",
    "velocity_outages": "Velocity around each outage; cf. Fig. 11.",
    "specific_force": "Body specific forces along x and y; cf. Fig. 8.",
    "errors": "Errors (computed - true) of position, velocity, roll, pitch and yaw from the end of "
    "the coarse alignment on, with the filter's 3-sigma envelopes (states.csv; roll and pitch from "
    "the tilt sigmas turned into the heading); the smoothed estimate's when the run has one.",
    "regimes": "Regime timeline (INIT, COARSE, FINE, NAV, PRED), innovation-gate rejections and "
    "the configured outages.",
    "gains": "Damping gains k1, k2 (gains.csv): solid where the control was applied, dotted where "
    "computed but not applied (the control column).",
    "nis": "Innovation test statistic (eq. 12) of the rejected measurements against the chi-square "
    "gate of their own dimension, and the mean NIS per source.",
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
    from fusionkit.study.html_report import render_run_page

    page = run_dir / "report.html"
    page.write_text(render_run_page(run, out, made, CAPTIONS), encoding="utf-8")
    print(
        f"fusionkit report: {len(made)} figures, {out / 'index.md'} and {page}", file=sys.stderr
    )
    return 0


def plot_compare(a: RunData, b: RunData, out: Path) -> list[str]:
    """Overlay two runs: trajectory, velocity, horizontal error, gains (on ``a``'s time axis)."""
    made = []
    colors = ("#2e86ab", "#f18f01")
    o = a.origin()
    fig, ax = _figure(size=(8.0, 8.0))
    g = a.streams.get("gps") or b.streams.get("gps")
    if g is not None:
        gn = a.ne(g, o)
        _gps_points(ax[0, 0], a, g["t"], gn[:, 1], gn[:, 0], True)
    for run, c in zip((a, b), colors):
        ne = run.ne(run.traj, o)
        nav = ~np.isin(run.traj["mode"], NO_NAV_MODES)
        e_, n_ = _thin(np.where(nav, ne[:, 1], np.nan), np.where(nav, ne[:, 0], np.nan))
        ax[0, 0].plot(e_, n_, "-", color=c, lw=1.1, label=run.name)
    ax[0, 0].set_aspect("equal", adjustable="datalim")
    ax[0, 0].set_xlabel("east [m]")
    ax[0, 0].set_ylabel("north [m]")
    ax[0, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_title(f"trajectory: {a.name} vs {b.name}")
    _save(fig, out / "trajectory.png")
    made.append("trajectory")

    fig, ax = _figure(2, 1, size=(10.0, 6.0), sharex=True)
    for i, name in enumerate(("north", "east")):
        _shade(ax[i, 0], a, label=i == 0)
        if g is not None:
            _gps_points(ax[i, 0], a, g["t"], _tx(a, g["t"]), g["vel_n_mps"][:, i], i == 0)
        for run, c in zip((a, b), colors):
            tt, vv = _thin(run.traj["t"], run.traj["vel_n_mps"][:, i])
            ax[i, 0].plot(_tx(a, tt), vv, "-", color=c, lw=0.9, label=run.name)
        ax[i, 0].set_ylabel(f"V {name} [m/s]")
        ax[i, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    _time_axis(ax[1, 0], a)
    _save(fig, out / "velocity.png")
    made.append("velocity")

    refs = [(run, run.reference()) for run in (a, b)]
    if any(r is not None for _, r in refs):
        fig, ax = _figure(size=(10.0, 4.0))
        _shade(ax[0, 0], a)
        for (run, ref), c in zip(refs, colors):
            if ref is None:
                continue
            t, rows = _error_rows(run, run.traj, ref)
            hh = np.hypot(rows[0][2], rows[1][2])
            tt, hh = _gapped(*_thin(t, hh))
            ax[0, 0].plot(_tx(a, tt), hh, "-", color=c, lw=0.9, label=run.name)
        ax[0, 0].set_ylabel("horizontal error [m]")
        _time_axis(ax[0, 0], a)
        ax[0, 0].grid(alpha=0.3)
        ax[0, 0].legend(fontsize=8)
        _save(fig, out / "horizontal_error.png")
        made.append("horizontal_error")
    if a.gains is not None or b.gains is not None:
        fig, ax = _figure(2, 1, size=(10.0, 4.6), sharex=True)
        for run, c in zip((a, b), colors):
            gr = run.gains
            if gr is None:
                continue
            applied = gr["control"] > 0 if "control" in gr else np.ones(len(gr["t"]), bool)
            for i, col in enumerate(("k1_per_s", "k2_per_m")):
                if col in gr:
                    ax[i, 0].step(_tx(a, gr["t"]), np.where(applied, gr[col], np.nan), where="post",
                                  color=c, lw=1.1, label=f"{run.name}, applied")  # fmt: skip
                    if (~applied).any():
                        ax[i, 0].step(_tx(a, gr["t"]), np.where(applied, np.nan, gr[col]), where="post",
                                      color=c, lw=0.8, ls=":", label=f"{run.name}, not applied")  # fmt: skip
        ax[0, 0].set_ylabel("k1 [1/s]")
        ax[1, 0].set_ylabel("k2 [1/m]")
        _time_axis(ax[1, 0], a)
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
    from fusionkit.study.html_report import render_compare_page

    page = out / "compare.html"
    page.write_text(render_compare_page(ra, rb, out, made), encoding="utf-8")
    print(
        f"fusionkit compare: {len(made)} figures, {out / 'index.md'} and {page}", file=sys.stderr
    )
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
