"""Faulty inputs, closed loop: IMU gaps, odometer faults, GNSS bursts and a diverged INS.

A short simulated paper drive (alignment 180 s, the manoeuvring outage [285, 305] s) is written to
native CSV files (what ``fusionkit simulate`` writes), one file is damaged, and the run is scored
against the simulator's truth. The bounds are near the values measured on seed 1 (docs/robustness.md).
"""

from __future__ import annotations

import functools
import math
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fk_pipeline_helpers import PAPER, PAPER_SCENARIO, read_events, read_trajectory, run

import fusionkit.engine.run as pipeline
from fusionkit.cli.main import main
from fusionkit.engine.inputs import load_inputs
from fusionkit.nav import earth

DURATION_S = 330.0
OUTAGE = (285.0, 305.0)


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from fusionkit.config.loader import load_config
    from fusionkit.sim.simulate import simulate_from_config, write_drive

    d = tmp_path_factory.mktemp("faults_drive")
    sim = simulate_from_config(PAPER_SCENARIO, load_config(PAPER).model.sensors, 1, DURATION_S)
    write_drive(sim, d)
    return d


def _config(drive: Path, tmp: Path, **files: Path) -> Path:
    """The paper config on the drive's files (``files`` replaces some of them)."""
    base = yaml.safe_load(PAPER.read_text())
    base.pop("inputs")
    path = {"imu": drive / "imu.csv", "gps": drive / "gps.csv", "odometer": drive / "odo.csv",
            "magnetometer": drive / "mag.csv", "reference": drive / "truth.csv", **files}  # fmt: skip
    base["inputs"] = {k: {"path": str(v)} for k, v in path.items()}
    base["inputs"]["magnetometer"]["declination_deg"] = 4.5
    base["outages"] = [list(OUTAGE)]
    base["output"] = {"rate_hz": 10.0, "gains": False, "states": False}
    out = tmp / "files.yaml"
    out.write_text(yaml.safe_dump(base))
    return out


def _rewrite(src: Path, dst: Path, edit: Any) -> Path:
    """Copy a native CSV, ``edit(t, rows) -> rows`` applied to the numeric rows."""
    lines = src.read_text().splitlines()
    d = np.loadtxt(src, delimiter=",", skiprows=1, ndmin=2)
    d = edit(d[:, 0], d)
    np.savetxt(dst, d, delimiter=",", fmt="%.10g", header=lines[0], comments="")
    return dst


def _horizontal_error(out: Path, truth_csv: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, horizontal error [m], mode) of trajectory.csv against the truth file."""
    tr = read_trajectory(out)
    truth = np.loadtxt(truth_csv, delimiter=",", skiprows=1)
    k = np.clip(np.searchsorted(truth[:, 0], tr.t - 1e-6), 0, len(truth) - 1)
    lat, lon = np.radians(truth[k, 1]), np.radians(truth[k, 2])
    ned = earth.lla_to_ned(tr.lat, tr.lon, tr.h, lat, lon, truth[k, 3])
    return tr.t, np.hypot(ned[:, 0], ned[:, 1]), tr.mode


def _max_between(err: tuple[np.ndarray, np.ndarray, np.ndarray], t0: float, t1: float) -> float:
    t, h, _ = err
    return float(h[(t >= t0) & (t <= t1)].max())


@pytest.fixture(scope="module")
def clean(drive: Path, tmp_path_factory: pytest.TempPathFactory) -> Any:
    tmp = tmp_path_factory.mktemp("clean")
    rep = run(_config(drive, tmp), tmp / "run")
    return rep, _horizontal_error(tmp / "run", drive / "truth.csv")


@pytest.fixture
def no_hang() -> Iterator[None]:
    """Fail (instead of hanging the suite) when a run takes far longer than a drive does."""

    def boom(*_: Any) -> None:
        raise TimeoutError("the run hangs")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(240)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


# ----------------------------------------------------------------------------- IMU gaps

#: (t0, t1]: IMU rows dropped. COARSE (3 s), the COARSE/FINE split (0.5 s), FINE at rest (10 s),
#: NAV (the 2 s of the hang), PRED inside the outage (1 s), NAV at a reader-block boundary (0.3 s).
GAPS = [(30.0, 33.0), (59.9, 60.4), (100.0, 110.0), (250.0, 252.0), (290.0, 291.0), (320.0, 320.3)]


def test_imu_gaps_anywhere_are_integrated_told_and_never_hang(
    drive: Path, tmp_path: Path, clean: Any, monkeypatch: pytest.MonkeyPatch, no_hang: None
) -> None:
    def drop(t: np.ndarray, d: np.ndarray) -> np.ndarray:
        keep = np.ones(len(t), bool)
        for a, b in GAPS:
            keep &= ~((t > a + 1e-6) & (t <= b + 1e-6))
        return d[keep]

    imu = _rewrite(drive / "imu.csv", tmp_path / "imu.csv", drop)
    # reader blocks end exactly before the last gap's first row after it: the gap lies between blocks
    t_imu = np.loadtxt(imu, delimiter=",", skiprows=1, usecols=[0])
    boundary = int(np.searchsorted(t_imu, GAPS[-1][1] + 1e-6))
    monkeypatch.setattr(pipeline, "load_inputs", functools.partial(load_inputs, block_rows=boundary))
    out = tmp_path / "run"
    rep = run(_config(drive, tmp_path, imu=imu), out, "inputs.imu.max_gap_s=12")
    kinds = {w["kind"]: w for w in rep["warnings"]}
    assert kinds["imu.gap"]["count"] == 5  # COARSE/FINE split, FINE, NAV, PRED, block boundary
    assert kinds["imu.gap_alignment"]["count"] == 1  # the COARSE one
    assert rep["counts"]["imu_gaps"] == 6
    assert rep["counts"]["imu_gap_max_s"] == pytest.approx(10.0, abs=0.02)
    assert "imu.gap_aiding_epochs" in kinds  # the GNSS fixes inside the NAV gap have no INS state
    err = _horizontal_error(out, drive / "truth.csv")
    # the 2 s NAV gap: bridged with the mean rate, measured 1.65 m off after it (clean 1.44 m)
    assert _max_between(err, 252.0, 260.0) < _max_between(clean[1], 252.0, 260.0) + 0.5
    # 1 s of the manoeuvring outage without IMU: measured max 0.68 m (clean 0.69 m). (Longer gaps
    # there are told and bridged, but a turn the IMU did not see is lost: 8 s gave 65 m.)
    assert _max_between(err, *OUTAGE) < 1.2
    assert _max_between(err, 310.0, DURATION_S) < _max_between(clean[1], 310.0, DURATION_S) + 1.0
    assert rep["final_P_symmetric_pd"] is True


def test_an_imu_gap_longer_than_max_gap_s_stops_the_run(drive: Path, tmp_path: Path, capsys: Any) -> None:
    imu = _rewrite(drive / "imu.csv", tmp_path / "imu.csv", lambda t, d: d[(t <= 250.0) | (t > 262.0)])
    cfg = _config(drive, tmp_path, imu=imu)
    assert main(["run", str(cfg), "--out", str(tmp_path / "run"), "--set", "inputs.imu.max_gap_s=5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "IMU gap of 12.000 s" in err[0] and "inputs.imu.max_gap_s = 5 s" in err[0]


# ----------------------------------------------------------------------------- odometer faults

FAULT = (290.0, 293.0)  # inside the outage


def _odometer_fault(kind: str) -> Any:
    def edit(t: np.ndarray, d: np.ndarray) -> np.ndarray:
        m = (t > FAULT[0] + 1e-6) & (t <= FAULT[1] + 1e-6)
        d = d.copy()
        if kind == "slip":
            d[m, 1] *= 1.5
        elif kind == "spin":
            d[m, 1] += 8.0
        elif kind == "stuck":
            d[m, 1] = d[np.flatnonzero(m)[0] - 1, 1]
        elif kind == "zero":
            d[m, 1] = 0.0
        return d

    return edit


@pytest.mark.parametrize("kind", ["slip", "spin", "stuck", "zero"])
def test_an_odometer_fault_in_an_outage_is_gated_by_the_imu(
    kind: str, drive: Path, tmp_path: Path, clean: Any
) -> None:
    odo = _rewrite(drive / "odo.csv", tmp_path / "odo.csv", _odometer_fault(kind))
    out = tmp_path / "run"
    rep = run(_config(drive, tmp_path, odometer=odo), out)
    events = read_events(out / "events.csv")
    faults = [t for t, ev, _ in events if ev == "odometer fault"]
    resumed = [t for t, ev, _ in events if ev == "odometer resumed"]
    assert faults and FAULT[0] <= faults[0] <= FAULT[0] + 1.5  # caught within an epoch or so
    assert resumed and FAULT[1] <= resumed[0] <= FAULT[1] + 2.0
    assert {w["kind"] for w in rep["warnings"]} >= {"damping.rejected"}
    # the faulty stretch moves the solution no more than the INS alone drifts: measured within
    # 0.1 m of the clean run (1.1 m) for every kind; before the gate, x1.5 gave 26.9 m
    err = _horizontal_error(out, drive / "truth.csv")
    assert _max_between(err, *OUTAGE) < _max_between(clean[1], *OUTAGE) + 0.5
    # and the first fixes after the outage are accepted
    assert not [t for t, ev, _ in events if ev == "rejected" and OUTAGE[1] < t < OUTAGE[1] + 10]


def test_the_odometer_gate_leaves_a_clean_drive_alone(clean: Any) -> None:
    rep, err = clean
    assert "damping.rejected" not in {w["kind"] for w in rep["warnings"]}
    assert rep["damping"]["epochs_odometer_damped"] >= 19  # the whole outage damped
    assert _max_between(err, *OUTAGE) < 1.6  # measured 1.1 m


# ----------------------------------------------------------------------------- GNSS bursts

BURST_T = 250.0


def _burst(duration: float, metres: float, random: bool) -> Any:
    rng = np.random.default_rng(7)

    def edit(t: np.ndarray, d: np.ndarray) -> np.ndarray:
        d = d.copy()
        m = (t >= BURST_T) & (t < BURST_T + duration)
        a = rng.uniform(0, 2 * math.pi, m.sum()) if random else np.full(m.sum(), math.atan2(0.8, 0.6))
        r_m, r_p = earth.radii(np.radians(d[m, 1]))
        d[m, 1] += np.degrees(metres * np.cos(a) / r_m)
        d[m, 2] += np.degrees(metres * np.sin(a) / (r_p * np.cos(np.radians(d[m, 1]))))
        return d

    return edit


@pytest.mark.parametrize(
    ("duration", "metres", "random"),
    [(2.0, 50.0, False), (5.0, 300.0, False), (30.0, 500.0, False), (10.0, 300.0, True)],
)
def test_a_gnss_burst_is_bridged_by_the_ins(
    duration: float, metres: float, random: bool, drive: Path, tmp_path: Path, clean: Any
) -> None:
    gps = _rewrite(drive / "gps.csv", tmp_path / "gps.csv", _burst(duration, metres, random))
    out = tmp_path / "run"
    rep = run(_config(drive, tmp_path, gps=gps), out)
    err = _horizontal_error(out, drive / "truth.csv")
    # never moved by more than the INS error: within 1 m of the clean run over the burst
    # (measured: within 0.3 m; before, 5 s x 300 m jumped 299 m)
    t1 = BURST_T + duration + 5.0
    assert _max_between(err, BURST_T, t1) < _max_between(clean[1], BURST_T, t1) + 1.0
    events = read_events(out / "events.csv")
    assert any(ev == "GNSS burst: no recovery" for _, ev, _ in events)
    assert not any(ev == "gate recovery" and BURST_T <= t <= t1 for t, ev, _ in events)
    assert rep["counts"]["gps_rejected"] >= duration - 1


def test_a_diverged_ins_still_recovers(drive: Path, tmp_path: Path) -> None:
    """A heading 90 deg off (a wrong declination): the fixes agree with each other and with their
    velocities, so it is the INS that is wrong: the gate re-opens after two rejections."""
    out = tmp_path / "run"
    rep = run(_config(drive, tmp_path), out, "inputs.magnetometer.declination_deg=94.5")
    events = read_events(out / "events.csv")
    rec = [(t, d) for t, ev, d in events if ev == "gate recovery"]
    assert rec and "fixes consistent" in rec[0][1] and rec[0][0] < 190.0
    err = _horizontal_error(out, drive / "truth.csv")
    assert _max_between(err, 230.0, 280.0) < 2.0  # converged before the outage: measured 1.5 m
    assert "ekf.recovery" in {w["kind"] for w in rep["warnings"]}


# ----------------------------------------------------------------------------- quality and S


def test_nan_satellites_or_pdop_are_unknown_quality(drive: Path, tmp_path: Path) -> None:
    def edit(t: np.ndarray, d: np.ndarray) -> np.ndarray:
        d = d.copy()
        d[(t >= 200) & (t < 203), 7] = np.nan  # sats
        d[(t >= 210) & (t < 212), 8] = np.nan  # pdop
        return d

    gps = _rewrite(drive / "gps.csv", tmp_path / "gps.csv", edit)
    rep = run(_config(drive, tmp_path, gps=gps), None)
    assert rep["aiding"]["gps"]["unknown_quality"] == 5
    assert "aiding.gps.unknown_quality" in {w["kind"] for w in rep["warnings"]}
    rep = run(_config(drive, tmp_path, gps=gps), None, "pipeline.aiding.gps.params.unknown_quality=accept")
    assert "unknown_quality" not in rep["aiding"]["gps"]


def test_a_non_positive_definite_innovation_covariance_is_repaired_and_told() -> None:
    from fusionkit.engine.ekf import Ekf
    from fusionkit.engine.recorder import RunRecorder
    from fusionkit.plugin import Measurement

    class _Cfg:
        class output:  # noqa: N801
            states = gains = False

    rec = RunRecorder(None, _Cfg, tuple("abc"))
    ekf = Ekf(3, np.arange(3), 0.9999, 5, rec)
    ekf.P = np.diag([1.0, -4.0, 1.0])  # lost definiteness
    meas = Measurement(np.array([0.1, 0.2]), np.eye(3)[:2], 0.01 * np.eye(2), "gps", 1.0)
    applied, rejected = ekf.update(meas, "gps", True)
    assert applied and not rejected
    assert rec.warnings["ekf.non_pd_innovation"]["count"] == 1
    assert np.all(np.linalg.eigvalsh(ekf.P) > 0)
