"""What a run records: trajectory.csv in blocks, states.csv, counts, events, NIS, gains, the report.

:class:`RunRecorder` is the one place the navigator's parts report to; :func:`write_run_dir`
writes the run directory's other files (report.json, resolved.yaml, provenance.json,
events.csv, gains.csv).
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
from pathlib import Path
from typing import Any

import numpy as np

from fusionkit import __version__
from fusionkit._jit import clock, jit_seconds
from fusionkit.engine.inputs import first_in_bin, withheld_mask
from fusionkit.engine.regimes import MODES
from fusionkit.io.csvio import TRAJECTORY_COLUMNS
from fusionkit.io.jsonio import jsonable
from fusionkit.io.textout import format_fixed
from fusionkit.plugin import AidingSource

__all__ = ["TrajectoryWriter", "GainStats", "RunRecorder", "write_run_dir"]


class TrajectoryWriter:
    """Writes trajectory.csv (and friends) in blocks; keeps a thinned copy for metrics."""

    def __init__(
        self,
        out_dir: Path | None,
        cfg: Any,
        metrics_rate_hz: float | None = 10.0,
        windows: list[tuple[float, float]] | None = None,
        name: str = "trajectory.csv",
    ):
        self.out_dir = out_dir
        #: called with every block of rows before thinning (the smoother's store), or None
        self.tap: Any = None
        self.rate = cfg.output.rate_hz
        self.metrics_rate = metrics_rate_hz
        self.keep: list[np.ndarray] = []
        self.keep_mode: list[np.ndarray] = []
        self.fh = None
        self.rows = 0
        self.write_s = 0.0  # wall time in write(), kernel loading excluded (the run's timing block)
        self._last_bin = -math.inf
        self._last_mbin = -math.inf
        # the metrics copy: metrics_rate_hz inside the outage windows (+-5 s), 1 Hz elsewhere
        self.windows = [(a - 5.0, b + 5.0) for a, b in (windows or [])]
        self._last_slow = -math.inf
        self._parquet: Any = None
        if out_dir is not None and getattr(cfg.output, "format", "csv") == "parquet":
            self._parquet = _ParquetTrajectory(out_dir / (name.rsplit(".", 1)[0] + ".parquet"))
        elif out_dir is not None:
            self.fh = open(out_dir / name, "wb")
            self.fh.write((",".join(TRAJECTORY_COLUMNS) + "\n").encode("ascii"))

    def _thin(self, t: np.ndarray, rate: float | None, last: float) -> tuple[np.ndarray, float]:
        if rate is None or len(t) == 0:
            return np.ones(len(t), bool), last
        return first_in_bin(t, rate, last)

    def write(self, t: np.ndarray, nav: np.ndarray, mode: np.ndarray) -> None:
        t0, jit0 = clock(), jit_seconds()
        try:
            self._write(t, nav, mode)
        finally:
            self.write_s += clock() - t0 - (jit_seconds() - jit0)

    def _write(self, t: np.ndarray, nav: np.ndarray, mode: np.ndarray) -> None:
        from fusionkit.nav.attitude import euler_from_quat

        if len(t) == 0:
            return
        if self.tap is not None:
            self.tap(t, nav, mode)
        if self.metrics_rate is not None:
            mm, self._last_mbin = self._thin(t, self.metrics_rate, self._last_mbin)
            slow, self._last_slow = self._thin(t, min(1.0, self.metrics_rate), self._last_slow)
            if self.metrics_rate > 1.0:
                mm &= slow | withheld_mask(t, self.windows)
            self.keep.append(np.column_stack([t[mm], nav[mm]]))
            self.keep_mode.append(mode[mm])
        if self.fh is None and self._parquet is None:
            return
        m, self._last_bin = self._thin(t, self.rate, self._last_bin)
        if not m.any():
            return
        sel = nav[m]
        rpy = np.degrees(euler_from_quat(sel[:, 6:10]))
        yaw = (rpy[:, 2] + 180.0) % 360.0 - 180.0
        table = np.column_stack(
            [t[m], np.degrees(sel[:, 0]), np.degrees(sel[:, 1]), sel[:, 2], sel[:, 3:6], rpy[:, :2], yaw]
        )
        if self._parquet is not None:
            self._parquet.write(table, mode[m])
        elif self.fh is not None:
            self.fh.write(format_fixed(table, _DECIMALS, mode[m], MODES))
        self.rows += int(m.sum())

    def close(self) -> None:
        if self._parquet is not None:
            self._parquet.close()
            self._parquet = None
        if self.fh is not None:
            self.fh.close()
            self.fh = None

    def trajectory(self) -> dict[str, np.ndarray]:
        from fusionkit.nav.attitude import euler_from_quat

        rows = np.concatenate(self.keep) if self.keep else np.zeros((0, 11))
        modes = np.concatenate(self.keep_mode) if self.keep_mode else np.zeros(0, np.int8)
        return {
            "t": rows[:, 0],
            "lat_rad": rows[:, 1],
            "lon_rad": rows[:, 2],
            "h_m": rows[:, 3],
            "vel_n_mps": rows[:, 4:7],
            "rpy_rad": euler_from_quat(rows[:, 7:11]) if len(rows) else np.zeros((0, 3)),
            "mode": np.asarray(MODES, dtype=object)[modes.astype(int)] if len(modes) else np.zeros(0, object),
        }


#: Decimals of trajectory.csv's numeric columns (t 1 ms, lat/lon 1e-9 deg ~ 0.1 mm, h 1 mm, v 0.1 mm/s,
#: angles 1e-4 deg), written by the compiled fixed-point formatter (byte-identical to ``'%.*f'``).
_DECIMALS = (3, 9, 9, 3, 4, 4, 4, 4, 4, 4)


class _ParquetTrajectory:
    """trajectory.parquet (``output.format: parquet``): the trajectory.csv columns, float64 values
    unrounded, ``mode`` as a dictionary-encoded string; one row group per block written."""

    def __init__(self, path: Path):
        from fusionkit.errors import InputError

        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise InputError(
                "output.format: parquet needs pyarrow, expected it installed (pip install 'fusionkit[fast]')"
            ) from None
        self.pa = pa
        fields = [pa.field(c, pa.float64()) for c in TRAJECTORY_COLUMNS[:-1]]
        fields.append(pa.field("mode", pa.dictionary(pa.int8(), pa.string())))
        self.schema = pa.schema(fields)
        self.modes = pa.array(list(MODES), pa.string())
        self.writer = pq.ParquetWriter(str(path), self.schema)

    def write(self, table: np.ndarray, mode: np.ndarray) -> None:
        pa = self.pa
        cols = [pa.array(table[:, j]) for j in range(table.shape[1])]
        cols.append(pa.DictionaryArray.from_arrays(pa.array(mode.astype(np.int8)), self.modes))
        self.writer.write_batch(pa.record_batch(cols, schema=self.schema))

    def close(self) -> None:
        self.writer.close()


class GainStats:
    """Running summary of the damping gains (report.json), without keeping every epoch."""

    def __init__(self) -> None:
        self.n = 0
        self.k1 = [math.inf, -math.inf, 0.0]
        self.k2 = [math.inf, -math.inf, 0.0]
        self.by_control = [0, 0, 0]

    def add(self, k1: float, k2: float, code: int) -> None:
        self.n += 1
        a, b = self.k1, self.k2
        if k1 < a[0]:
            a[0] = k1
        if k1 > a[1]:
            a[1] = k1
        a[2] += k1
        if k2 < b[0]:
            b[0] = k2
        if k2 > b[1]:
            b[1] = k2
        b[2] += k2
        self.by_control[code] += 1

    def summary(self) -> dict[str, Any]:
        if not self.n:
            return {}
        return {
            "k1_per_s": {"min": self.k1[0], "max": self.k1[1], "mean": self.k1[2] / self.n},
            "k2_per_m": {"min": self.k2[0], "max": self.k2[1], "mean": self.k2[2] / self.n},
            "epochs_undamped": self.by_control[0],
            "epochs_estimate_damped": self.by_control[1],
            "epochs_odometer_damped": self.by_control[2],
        }


class RunRecorder:
    """Counts, events, gate rejections, NIS, regime times, damping gains and states.csv rows.

    Parameters
    ----------
    out_dir : Path or None   the run directory (None: metrics only, nothing kept for files)
    cfg : the validated config (``output.states``, ``output.gains``)
    state_names : the error model's state names (states.csv's header)
    """

    def __init__(self, out_dir: Path | None, cfg: Any, state_names: tuple[str, ...]):
        self.out_dir = out_dir
        self.state_names = state_names
        self.counts: dict[str, Any] = {
            "gps_epochs": 0,
            "gps_used": 0,
            "gps_rejected": 0,
            "gps_withheld": 0,
            "imu_samples": 0,
            "imu_nonfinite": 0,
            "imu_gaps": 0,
            "epochs": 0,
        }
        self.rejections: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []
        self.regime_time = {m: 0.0 for m in MODES}
        self.nis: dict[str, list[float]] = {}  # per source: [n, sum, sum of squares] of Shock / dim
        self.gain_log: list[tuple[float, float, float, int]] = []
        self.gain_stats = GainStats()
        self.keep_states = bool(out_dir is not None and cfg.output.states)
        self.keep_gains = bool(out_dir is not None and cfg.output.gains)
        self.states_rows: list[np.ndarray] = []
        self._states_buf: np.ndarray | None = None
        self._states_n = 0
        self._states_started = False
        self.warnings: dict[str, dict[str, Any]] = {}
        #: the smoother's epoch store (engine.smoothing.EpochStore) when pipeline.smoother is set
        self.smoothing: Any = None

    def warn(self, kind: str, count: int, text: str, **info: Any) -> None:
        """Record ``count`` occurrences of a handled problem of ``kind`` (report.json ``warnings``).

        Warnings of one ``kind`` add up: the count grows and the first ``text`` and ``info`` are
        kept, with the times of the first and last occurrence when ``info`` gives ``t``. ``text``
        says in one line what was done (dropped, bridged, rejected, disabled), for the printed
        summary. Anything a part of the run handles instead of stopping is told this way.
        """
        if count <= 0:
            return
        w = self.warnings.get(kind)
        if w is None:
            w = self.warnings[kind] = {"kind": kind, "count": 0, "text": text}
            w.update({k: v for k, v in info.items() if k != "t"})
            if "t" in info:
                w["t_first"] = round(float(info["t"]), 6)
        w["count"] += int(count)
        if "t" in info:
            w["t_last"] = round(float(info["t"]), 6)

    def event(self, t: float, kind: str, **info: Any) -> None:
        self.events.append({"t": round(float(t), 6), "event": kind, **info})

    def innovation(self, key: str, shock: float, dim: int) -> None:
        """One gate statistic (Shock of eq. 12) of source ``key``, for the NIS summary."""
        acc = self.nis.get(key)
        if acc is None:
            acc = self.nis[key] = [0.0, 0.0, 0.0]
        v = shock / dim
        acc[0] += 1.0
        acc[1] += v
        acc[2] += v * v

    def rejection(self, t: float, key: str, shock: float, threshold: float) -> None:
        self.rejections.append({"t": round(t, 6), "source": key, "shock": shock, "threshold": threshold})

    def gains(self, t: float, k1: float, k2: float, code: int) -> None:
        """The damping gains of an epoch; ``code`` 0 undamped, 1 estimate-, 2 odometer-damped."""
        if self.keep_gains:
            self.gain_log.append((t, k1, k2, code))
        self.gain_stats.add(k1, k2, code)

    def state_row(self, t: float, x: np.ndarray, P: np.ndarray) -> None:
        if self.keep_states:
            # into a preallocated block (no per-epoch allocations); the same numbers as
            # concatenate((t, x, sqrt(clip(diag(P), 0)))), written 4096 rows at a time
            buf = self._states_buf
            n = x.shape[0]
            if buf is None or buf.shape[1] != 1 + 2 * n:
                self.flush_states()
                buf = self._states_buf = np.empty((4096, 1 + 2 * n))
            row = buf[self._states_n]
            row[0] = t
            row[1 : n + 1] = x
            sig = row[n + 1 :]
            np.maximum(P.diagonal(), 0.0, out=sig)
            np.sqrt(sig, out=sig)
            self._states_n += 1
            if self._states_n == buf.shape[0]:
                self.flush_states()

    def flush_states(self) -> None:
        """Append the buffered rows of states.csv (written in blocks, never held whole)."""
        if self._states_n:
            assert self._states_buf is not None
            self.states_rows.append(self._states_buf[: self._states_n].copy())
            self._states_n = 0
        if not self.states_rows or self.out_dir is None:
            return
        path = self.out_dir / "states.csv"
        new = not self._states_started
        with open(path, "w" if new else "a") as fh:
            if new:
                names = self.state_names
                fh.write(",".join(["t", *names, *(f"sigma_{n}" for n in names)]) + "\n")
            rows = np.concatenate(self.states_rows) if len(self.states_rows) > 1 else self.states_rows[0]
            np.savetxt(fh, rows, delimiter=",", fmt=["%.6f"] + ["%.9g"] * (rows.shape[1] - 1))
        self._states_started = True
        self.states_rows = []

    def warning_list(self) -> list[dict[str, Any]]:
        """The warnings so far, in the order their kinds first occurred."""
        return [dict(w) for w in self.warnings.values()]

    def report(self, aiding: dict[str, Any], alignment: dict[str, Any], P: np.ndarray) -> dict[str, Any]:
        nis = {
            k: {"n": int(n), "mean": total / n, "rms": math.sqrt(squares / n)}
            for k, (n, total, squares) in self.nis.items()
            if n
        }
        for key, src in aiding.items():
            for what, n in getattr(src, "counts", {}).items():
                # every count but the source's tallies is a warning (docs/robustness.md)
                if what not in getattr(src, "tallies", AidingSource.tallies):
                    text = f"{key}: {what.replace('_', ' ')} epochs not used"
                    self.warn(f"aiding.{key}.{what}", int(n), text)
        return {
            "warnings": self.warning_list(),
            "counts": dict(self.counts),
            "regime_time_s": {k: round(v, 3) for k, v in self.regime_time.items()},
            "nis": nis,
            "rejections": self.rejections,
            "n_rejections": len(self.rejections),
            "damping": self.gain_stats.summary(),
            "aiding": {k: dict(s.counts) for k, s in aiding.items()},
            "alignment": alignment,
            "final_P_symmetric_pd": bool(np.allclose(P, P.T) and np.all(np.linalg.eigvalsh(P) > 0)),
        }


def write_run_dir(
    out_dir: Path,
    loaded: Any,
    rec: RunRecorder,
    inputs_sha256: dict[str, str],
    report: dict[str, Any],
    argv: list[str] | None,
) -> None:
    """report.json, resolved.yaml, provenance.json, the rest of states.csv, events.csv, gains.csv."""
    import yaml

    cfg = loaded.model
    resolved = yaml.safe_dump(loaded.data, sort_keys=False)
    (out_dir / "resolved.yaml").write_text(resolved)
    (out_dir / "report.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    rec.flush_states()
    if cfg.output.events:
        with open(out_dir / "events.csv", "w") as fh:
            fh.write("t,event,detail\n")
            rows = sorted(
                [
                    (e["t"], e["event"], json.dumps({k: v for k, v in e.items() if k not in ("t", "event")}))
                    for e in rec.events
                ]
                + [
                    (r["t"], "rejected", json.dumps({"source": r["source"], "shock": r["shock"]}))
                    for r in rec.rejections
                ]
            )
            for t, ev, detail in rows:
                fh.write(f'{t},{ev},"{detail.replace(chr(34), chr(39))}"\n')
    if cfg.output.gains and rec.gain_log:
        np.savetxt(
            out_dir / "gains.csv",
            np.array(rec.gain_log),
            delimiter=",",
            header="t,k1_per_s,k2_per_m,control",
            comments="",
            fmt=["%.6f", "%.9g", "%.9g", "%d"],
        )
    providers = sorted({(p.plugin, p.dist, p.version) for p in loaded.registry.providers.values()})
    prov = {
        "fusionkit": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "plugins": [{"plugin": a, "distribution": b, "version": c} for a, b, c in providers],
        "config_sha256": hashlib.sha256(resolved.encode()).hexdigest(),
        "config_source": loaded.doc.source,
        "inputs_sha256": inputs_sha256,
        "seed": cfg.seed,
        "command": argv or [],
    }
    (out_dir / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")
