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
from scipy.stats import chi2

from fusionkit.engine.run import run_config
from fusionkit.errors import InputError
from fusionkit.nav import earth
from fusionkit.study.report import cmd_compare, cmd_report, load_run, plot_errors, read_trajectory

pytest.importorskip("matplotlib", reason="the plot extra (matplotlib) is not installed")

STATES = ("dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "wdrN", "wdrE", "wdrD",
          "dlat", "dlon", "dh", "BN", "BE", "BD")  # fmt: skip
WINDOWS = [[60.0, 80.0], [120.0, 140.0]]
#: a stretch in PRED outside the outages (a few seconds with too few satellites, say)
PRED_STRETCH = (100.0, 110.0)
#: the alignment's rows (COARSE) before this time
COARSE_END = 10.0
#: the rejection of the hand-made run: a 6-dimensional GNSS innovation
REJECTION = {"t": 95.0, "source": "gps", "shock": 250.5, "threshold": float(chi2.ppf(0.9999, 6))}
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
    mode[t < COARSE_END] = "COARSE"
    for a, b in [*WINDOWS, PRED_STRETCH]:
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
        '10.0,COARSE done,"{}"\n'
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
        "rejections": [REJECTION],
        "nis": {"gps": {"n": 150, "mean": 0.9, "rms": 1.2}},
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
    # what `fusionkit run` wrote, before report/export add their own files
    RUN_WRITES.update(p.name for p in out.iterdir() if p.is_file())
    return out


RUN_WRITES: set[str] = set()


def test_report_writes_every_figure_and_the_page(real_run, real_figs):
    assert set(real_figs) == set(FIGURES)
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
    # no file the product never writes: the hand-made run has exactly the real run's files
    assert RUN_WRITES == {"trajectory.csv", "states.csv", "gains.csv", "events.csv", "report.json",
                          "resolved.yaml", "provenance.json"}  # fmt: skip
    assert RUN_WRITES - {"provenance.json"} == {p.name for p in made.iterdir() if p.is_file()}
    real_report = json.loads((real_run / "report.json").read_text())
    made_report = json.loads((made / "report.json").read_text())
    assert set(made_report) <= set(real_report)
    assert set(made_report["rejections"][0]) == set(real_report["rejections"][0])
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
    assert set(run.traj["mode"].tolist()) == {"COARSE", "FINE", "NAV", "PRED"}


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


def test_compare_overlays_two_runs(tmp_path, monkeypatch):
    a = make_run(tmp_path, "a", 1.0)
    b = make_run(tmp_path / "other", "b", 0.5)  # half the errors: every metric differs
    out = tmp_path / "cmp"
    figs = capture_figures(monkeypatch)
    assert cmd_compare(a, b, out) == 0
    # each overlay draws both runs, from their own files: B's errors in the outages are half A's
    lines = {ln.get_label(): ln for ln in figs["horizontal_error"].axes[0].get_lines()}
    ea, eb = (np.asarray(lines[n].get_ydata(), float) for n in ("a", "b"))
    ta = np.asarray(lines["a"].get_xdata(), float)
    end1 = np.flatnonzero(np.isclose(ta, 80.0))[0]
    assert ea[end1] == pytest.approx(0.2 + 0.02 * 400, rel=0.02)
    assert eb[end1] == pytest.approx(0.2 + 0.01 * 400, rel=0.02)
    traj = {ln.get_label(): ln for ln in figs["trajectory"].axes[0].get_lines()}
    assert not np.allclose(traj["a"].get_ydata(), traj["b"].get_ydata(), equal_nan=True)
    html = (out / "compare.html").read_text()
    assert "<h2>a</h2>" in html and "<h2>b</h2>" in html
    assert html.count("<img class=\"plot\"") == 4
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


# ------------------------------------------------------------------ the figures, as drawn


def capture_figures(monkeypatch) -> dict:
    """Keep every figure the report saves, by name (the PNGs are still written)."""
    from fusionkit.study import report as rep

    figs: dict = {}
    real_save = rep._save

    def save(fig, path):
        figs[Path(path).stem] = fig
        return real_save(fig, path)

    monkeypatch.setattr(rep, "_save", save)
    return figs


def report_figures(run_dir: Path) -> dict:
    with pytest.MonkeyPatch.context() as mp:
        figs = capture_figures(mp)
        assert cmd_report(run_dir) == 0
    return figs


def _png_ok(path: Path, fig) -> None:
    """The PNG exists, has the figure's size in pixels and is not blank."""
    import matplotlib.image as mpimg

    from fusionkit.study.report import DPI

    img = mpimg.imread(path)
    w, h = fig.get_size_inches() * DPI
    assert img.shape[:2] == (round(h), round(w)), path.name
    assert float(np.std(img[..., :3])) > 0.05, f"{path.name} is blank"


def _spans(ax) -> list[tuple[float, float, bool]]:
    """The axvspans of an axis: (x0, x1, hatched)."""
    from matplotlib.patches import Rectangle

    out = []
    for p in ax.patches:
        if isinstance(p, Rectangle):
            x0, x1 = p.get_x(), p.get_x() + p.get_width()
        else:
            xs = np.asarray(p.get_xy())[:, 0]
            x0, x1 = np.min(xs), np.max(xs)
        out.append((float(x0), float(x1), bool(p.get_hatch())))
    return out


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    run_dir = make_run(tmp_path_factory.mktemp("drawn"))
    return run_dir, report_figures(run_dir)


@pytest.fixture(scope="module")
def real_figs(real_run):
    return report_figures(real_run)


def test_every_figure_is_drawn_and_not_blank(drawn):
    run_dir, figs = drawn
    assert set(figs) == set(FIGURES)
    for name, fig in figs.items():
        _png_ok(run_dir / "report" / f"{name}.png", fig)


def test_stretches_without_gnss_are_shaded_apart_from_the_outages(drawn):
    _, figs = drawn
    for name in ("velocity", "errors", "gains", "specific_force"):
        spans = _spans(figs[name].axes[0])
        filled = sorted((round(a), round(b)) for a, b, h in spans if not h)
        hatched = sorted((round(a, 1), round(b, 1)) for a, b, h in spans if h)
        assert filled == [tuple(w) for w in WINDOWS], name
        assert hatched == [(100.1, 110.1)], name  # the PRED rows 100.1..110.0, to the next row


def test_gains_show_where_they_were_applied(drawn):
    _, figs = drawn
    ax = figs["gains"].axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    on = lines["applied"]
    t, k = np.asarray(on.get_xdata(), float), np.asarray(on.get_ydata(), float)
    assert np.all(np.isnan(k[~_in(t)])) and np.all(np.isfinite(k[_in(t)]))
    off = np.asarray(lines["computed, not applied"].get_ydata(), float)
    assert np.all(np.isnan(off[_in(t)]))
    assert "applied at 42 of 181 epochs" in ax.get_title()


def test_errors_skip_coarse_break_at_gaps_and_show_roll_and_pitch(drawn, tmp_path, monkeypatch):
    _, figs = drawn
    axes = figs["errors"].axes
    labels = [a.get_ylabel() for a in axes]
    assert labels == ["north [m]", "east [m]", "height [m]", "V north [m/s]", "V east [m/s]",
                      "roll [deg]", "pitch [deg]", "yaw [deg]"]  # fmt: skip
    for a in axes:
        for ln in a.get_lines():
            x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
            assert np.all(np.isnan(y[x < COARSE_END])), a.get_ylabel()  # nothing during COARSE
            assert np.isfinite(y[x >= COARSE_END]).mean() > 0.99
    # with the withheld GNSS fixes as the reference, the line stops between the outages
    run_dir = make_run(tmp_path / "nofer")
    res = yaml.safe_load((run_dir / "resolved.yaml").read_text())
    del res["inputs"]["reference"]
    (run_dir / "resolved.yaml").write_text(yaml.safe_dump(res))
    figs2 = capture_figures(monkeypatch)
    assert plot_errors(load_run(run_dir, imu=False), tmp_path / "errors.png") is not None
    err = next(ln for ln in figs2["errors"].axes[0].get_lines() if ln.get_label() == "error (forward)")
    x = np.asarray(err.get_xdata(), float)
    y = np.asarray(err.get_ydata(), float)
    between = np.flatnonzero(~np.isfinite(x) | ~np.isfinite(y))
    assert between.size == 1 and x[between[0] - 1] == 80.0 and x[between[0] + 1] == 120.0


def test_nis_gates_are_told_apart_and_rejections_sit_above_their_own(drawn):
    _, figs = drawn
    ax = figs["nis"].axes[0]
    gates = [ln for ln in ax.get_lines() if ln.get_label().startswith("gate")]
    rej = [ln for ln in ax.get_lines() if ln.get_label().startswith("rejected")]
    assert [g.get_label() for g in gates] == [f"gate, dim 6: {chi2.ppf(0.9999, 6):.1f}"]
    assert rej[0].get_label() == "rejected, dim 6 (gps)"
    assert rej[0].get_color() == gates[0].get_color()
    assert min(rej[0].get_ydata()) > gates[0].get_ydata()[0]


def test_nis_of_the_real_run_and_its_time_axis(real_run, real_figs):
    figs = real_figs
    report = json.loads((real_run / "report.json").read_text())
    t0 = float(np.loadtxt(real_run / "trajectory.csv", delimiter=",", skiprows=1, usecols=[0], max_rows=1))
    ax = figs["nis"].axes[0]
    gates = {ln.get_label(): ln for ln in ax.get_lines() if ln.get_label().startswith("gate")}
    dims = {int(lbl.split("dim ")[1].split(":")[0]) for lbl in gates}
    want = {int(np.argmin([abs(chi2.ppf(0.9999, d) - r["threshold"]) for d in range(1, 16)])) + 1
            for r in report["rejections"]}  # fmt: skip
    assert dims == want
    styles = {(g.get_color(), g.get_linestyle()) for g in gates.values()}
    assert len(styles) == len(gates)
    for name, fig in figs.items():
        for a in fig.axes:
            fmt = a.xaxis.get_major_formatter()
            if a.get_xlabel().startswith("t"):
                assert a.get_xlabel().startswith("t - t0 [s]") and f"{t0:.3f}" in a.get_xlabel(), name
                fig.canvas.draw()
                assert fmt.get_offset() == "", name  # no "+1.752003e9"
                assert max(abs(x) for x in a.get_xlim()) < 1e4, name


def test_withheld_fixes_look_the_same_in_every_figure(drawn):
    _, figs = drawn
    looks = set()
    for name in ("trajectory", "velocity", "velocity_outages"):
        for a in figs[name].axes:
            for ln in a.get_lines():
                if ln.get_label() == "GNSS fix withheld":
                    looks.add((ln.get_marker(), ln.get_color(), ln.get_linestyle()))
    assert len(looks) == 1 and next(iter(looks))[0] == "x"


def test_smoothed_errors_overlay_the_forward_ones(tmp_path, monkeypatch):
    run_dir = make_run(tmp_path)
    (run_dir / "trajectory_smoothed.csv").write_text((run_dir / "trajectory.csv").read_text())
    st = (run_dir / "states.csv").read_text().splitlines()
    (run_dir / "states_smoothed.csv").write_text("\n".join([st[0], *st[1:]]) + "\n")
    figs = capture_figures(monkeypatch)
    assert plot_errors(load_run(run_dir, imu=False), tmp_path / "errors.png") is not None
    labels = {ln.get_label() for ln in figs["errors"].axes[0].get_lines()}
    assert {"error (forward)", "±3σ (forward)", "error (smoothed)", "±3σ (smoothed)"} <= labels


def test_exported_fix_statuses_match_the_navigators_counts(real_run):
    from fusionkit.study.export import collect

    counts = json.loads((real_run / "report.json").read_text())["counts"]
    st = list(collect(real_run).fixes["status"])
    assert len(st) == counts["gps_epochs"]
    assert st.count("used") == counts["gps_used"]
    assert st.count("withheld") == counts["gps_withheld"]
    assert st.count("rejected") == counts["gps_rejected"]
