"""``fusionkit report`` and ``compare``: on a real run directory (the drive_0708 CI excerpt) and
on hand-made ones (native CSV inputs) whose errors and metrics are known."""

from __future__ import annotations

import builtins
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from fusionkit.engine.run import run_config
from fusionkit.errors import InputError
from fusionkit.nav import earth
from fusionkit.study.report import cmd_compare, cmd_report, load_run, read_trajectory

pytest.importorskip("matplotlib", reason="the plot extra (matplotlib) is not installed")

STATES = ("dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "wdrN", "wdrE", "wdrD",
          "dlat", "dlon", "dh", "BN", "BE", "BD")  # fmt: skip
WINDOWS = [[60.0, 80.0], [120.0, 140.0]]
CI_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "real" / "drive_0708_ci.yaml"


def _track(t: np.ndarray) -> dict[str, np.ndarray]:
    """A drive that goes north, turns right through 90 deg and goes east (10 m/s)."""
    yaw = np.clip((t - 50.0) / 20.0, 0.0, 1.0) * (math.pi / 2)
    vn, ve = 10.0 * np.cos(yaw), 10.0 * np.sin(yaw)
    dt = np.diff(t, prepend=t[0])
    ned = np.stack([np.cumsum(vn * dt), np.cumsum(ve * dt), np.zeros_like(t)], axis=1)
    lat, lon, h = earth.ned_to_lla(ned, math.radians(44.8), math.radians(20.46), 117.0)
    return {"t": t, "lat": lat, "lon": lon, "h": h, "vn": vn, "ve": ve, "yaw": yaw}


def _csv(path: Path, header: str, cols: list[np.ndarray], fmt: str = "%.10g") -> None:
    np.savetxt(path, np.stack(cols, axis=1), delimiter=",", header=header, comments="", fmt=fmt)


def make_run(root: Path, name: str = "run", err_scale: float = 1.0) -> Path:
    """Inputs (gps.csv, truth.csv, imu.csv) and a run directory with the files and columns
    ``fusionkit run`` writes (``test_hand_made_run_has_the_layout_of_a_real_one``); the
    metrics in report.json scale with ``err_scale``."""
    root.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, 180.0 + 1e-9, 0.1)
    tr = _track(t)
    z = np.zeros_like(t)
    deg = np.degrees
    _csv(
        root / "truth.csv",
        "t,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg",
        [t, deg(tr["lat"]), deg(tr["lon"]), tr["h"], tr["vn"], tr["ve"], z, z, z, deg(tr["yaw"])],
    )
    g = slice(None, None, 10)
    _csv(
        root / "gps.csv",
        "t,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,sats,pdop",
        [
            t[g],
            deg(tr["lat"][g]),
            deg(tr["lon"][g]),
            tr["h"][g],
            tr["vn"][g],
            tr["ve"][g],
            z[g],
            z[g] + 8,
            z[g] + 1.5,
        ],
    )
    acc = np.gradient(tr["vn"], t)
    _csv(
        root / "imu.csv",
        "t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2",
        [t, z, z, np.gradient(tr["yaw"], t), acc, 10.0 * np.gradient(tr["yaw"], t), z - 9.81],
    )
    run = root / name
    run.mkdir()
    # the estimate: truth plus an error that grows inside the outages
    err = np.full_like(t, 0.2)
    for a, b in WINDOWS:
        m = (t >= a) & (t <= b)
        err[m] += err_scale * 0.02 * (t[m] - a) ** 2
    r_m, _ = earth.radii(tr["lat"])
    lat = tr["lat"] + err / r_m
    mode = np.where(t < 30, "FINE", "NAV").astype(object)
    for a, b in WINDOWS:
        mode[(t > a) & (t <= b)] = "PRED"
    with open(run / "trajectory.csv", "w") as f:
        f.write("t,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,mode\n")
        for i in range(t.size):
            yaw_deg = (deg(tr["yaw"][i]) + 180.0) % 360.0 - 180.0
            f.write(
                f"{t[i]:.3f},{deg(lat[i]):.9f},{deg(tr['lon'][i]):.9f},{tr['h'][i]:.3f},"
                f"{tr['vn'][i] + 0.01 * err[i]:.4f},{tr['ve'][i]:.4f},0.0000,0.0000,0.0000,"
                f"{yaw_deg:.4f},{mode[i]}\n"
            )
    te = t[::10]
    sig = np.full((te.size, 15), 0.1)
    sig[:, 9] = 1.0 / 6.4e6  # 1 m in latitude
    sig[:, 10] = 1.0 / 4.5e6
    _csv(
        run / "states.csv",
        ",".join(["t", *STATES, *(f"sigma_{s}" for s in STATES)]),
        [te, *np.zeros((15, te.size)), *sig.T],
    )
    _csv(
        run / "gains.csv",
        "t,k1_per_s,k2_per_m,control",
        [
            te,
            np.where(np.isin(te, t[::10]), 0.0205, 0),
            np.where(_in(te), 12.35e-6, 0.0),
            _in(te) * 1.0,
        ],
    )
    (run / "events.csv").write_text(
        "t,event,detail\n"
        '30.0,FINE done,"{}"\n'
        '60.0,NAV->PRED,"{}"\n'
        '80.0,PRED->NAV,"{}"\n'
        "95.0,rejected,\"{'source': 'gps', 'shock': 250.5}\"\n"
        '120.0,NAV->PRED,"{}"\n'
        '140.0,PRED->NAV,"{}"\n'
    )
    resolved = {
        "seed": 0,
        "description": "hand-made run for the report tests",
        "inputs": {
            s: {"path": str(root / f), "format": "fusionkit_csv"}
            for s, f in (("imu", "imu.csv"), ("gps", "gps.csv"), ("reference", "truth.csv"))
        },
        "outages": WINDOWS,
        "filter": {"gate_probability": 0.9999},
    }
    (run / "resolved.yaml").write_text(yaml.safe_dump(resolved))
    report = {
        "outages": WINDOWS,
        "counts": {
            "imu_samples": int(t.size),
            "gps_epochs": int(te.size),
            "gps_used": 150,
            "gps_rejected": 1,
            "gps_withheld": 40,
        },
        "metrics": {
            "windows": [
                {
                    "index": i,
                    "t0": a,
                    "t1": b,
                    "rms_n_m": (1.0 + i) * err_scale,
                    "rms_e_m": 0.5 * err_scale,
                    "rms_vn_mps": 0.1,
                    "rms_ve_mps": 0.05,
                    "max_h_m": 3.0,
                    "end_h_m": 3.0,
                    "drift_pct": 1.5,
                }
                for i, (a, b) in enumerate(WINDOWS)
            ],
            "pooled": {"rms_n_m": 1.6},
            "whole": {"rms_h_m": 0.8, "rms_v_m": 0.1},
        },
    }
    (run / "report.json").write_text(json.dumps(report))
    return run


def _in(t: np.ndarray) -> np.ndarray:
    m = np.zeros(t.shape, bool)
    for a, b in WINDOWS:
        m |= (t >= a) & (t <= b)
    return m


FIGURES = (
    "trajectory",
    "velocity",
    "velocity_outages",
    "specific_force",
    "errors",
    "regimes",
    "gains",
    "nis",
)


@pytest.fixture(scope="module")
def real_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``fusionkit run configs/real/drive_0708_ci.yaml``: what a user's run directory holds."""
    out = tmp_path_factory.mktemp("report") / "drive_0708_ci"
    run_config(CI_CONFIG, out_dir=out)
    return out


def test_report_writes_every_figure_and_the_page(real_run):
    assert cmd_report(real_run) == 0
    out = real_run / "report"
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    page = (out / "index.md").read_text()
    for name in FIGURES:
        assert f"![{name}]({name}.png)" in page
    report = json.loads((real_run / "report.json").read_text())
    w0 = report["metrics"]["windows"][0]
    # the outage metrics table is report.json's
    assert f"| {w0['t0']:g}–{w0['t1']:g} | {w0['rms_n_m']:.3f} | {w0['rms_e_m']:.3f} |" in page
    assert report["rejections"]  # the nis figure is drawn from the rejections of events.csv
    assert "## Notes" not in page  # the inputs (rtklib_imu, rtklib_pos) were read back


def test_hand_made_run_has_the_layout_of_a_real_one(real_run, tmp_path):
    made = make_run(tmp_path)
    names = {p.name for p in real_run.iterdir() if p.is_file()} - {"provenance.json"}
    assert names == {p.name for p in made.iterdir() if p.is_file()}
    for name in ("trajectory.csv", "states.csv", "gains.csv", "events.csv"):
        header = (real_run / name).read_text().splitlines()[0]
        assert (made / name).read_text().splitlines()[0] == header, name
    kinds = {ln.split(",")[1] for ln in (real_run / "events.csv").read_text().splitlines()[1:]}
    made_kinds = {ln.split(",")[1] for ln in (made / "events.csv").read_text().splitlines()[1:]}
    assert made_kinds <= kinds


def test_run_data_read_back(tmp_path):
    run = load_run(make_run(tmp_path))
    assert set(run.streams) >= {"gps", "reference", "imu"}
    assert run.windows == [tuple(w) for w in WINDOWS]
    # the errors plot scores the estimate against truth.csv: a 0.2 m north offset before the outages
    from fusionkit.eval.metrics import errors_at_reference

    err = errors_at_reference(run.traj, run.reference())
    before = err["t"] < 50
    assert np.allclose(err["pos_ned_m"][before, 0], 0.2, atol=2e-3)
    assert set(run.traj["mode"].tolist()) == {"FINE", "NAV", "PRED"}


def test_reference_falls_back_to_withheld_gnss_epochs(tmp_path):
    run_dir = make_run(tmp_path)
    res = yaml.safe_load((run_dir / "resolved.yaml").read_text())
    del res["inputs"]["reference"]
    (run_dir / "resolved.yaml").write_text(yaml.safe_dump(res))
    run = load_run(run_dir)
    ref = run.reference()
    assert ref is not None
    assert np.all(_in(ref["t"])) and ref["t"].size == 2 * 21
    assert cmd_report(run_dir) == 0
    assert (run_dir / "report" / "errors.png").exists()


def test_compare_overlays_two_runs(tmp_path):
    a = make_run(tmp_path, "a", 1.0)
    b = make_run(tmp_path / "other", "b", 0.5)  # half the errors: every metric differs
    out = tmp_path / "cmp"
    assert cmd_compare(a, b, out) == 0
    for name in ("trajectory", "velocity", "horizontal_error", "gains"):
        assert (out / f"{name}.png").exists(), name
    page = (out / "index.md").read_text()
    assert page.startswith("# Compare: a vs b")
    assert "| 60–80 | N RMS [m] | 1.000 | 0.500 | -0.500 |" in page
    assert "| 120–140 | E RMS [m] | 0.500 | 0.250 | -0.250 |" in page
    assert cmd_compare(a, b, None) == 0
    assert (tmp_path / "compare_a_b" / "index.md").exists()


def test_not_a_run_directory_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match=r"trajectory.csv: not found, expected a run directory"):
        cmd_report(tmp_path)
    (tmp_path / "trajectory.csv").write_text("t,lat\n0,1\n")
    with pytest.raises(InputError, match=r"trajectory.csv:1: expected the columns t,lat_deg"):
        read_trajectory(tmp_path / "trajectory.csv")


def test_missing_matplotlib_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    run = make_run(tmp_path)
    real_import = builtins.__import__

    def no_mpl(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("No module named 'matplotlib'")
        return real_import(name, *args, **kwargs)

    for mod in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setattr(builtins, "__import__", no_mpl)
    assert cmd_report(run) == 2
    assert cmd_compare(run, run, tmp_path / "c") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        err == ["fusionkit report: matplotlib is not installed; pip install 'fusionkit[plot]'"] * 2
    )
