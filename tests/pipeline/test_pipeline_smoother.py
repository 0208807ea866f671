"""The ``smoother`` slot end to end on the simulated paper drive (seeded, small).

- With ``pipeline.smoother: {name: rts}`` the forward results do not move (trajectory.csv and
  states.csv byte for byte), ``trajectory_smoothed.csv`` has exactly trajectory.csv's columns, rows
  and modes, ``states_smoothed.csv`` states.csv's header, ``metrics_smoothed`` the structure of
  ``metrics``; the store is removed unless ``keep_store``.
- Against the simulator's truth: the smoothed error over the manoeuvring outage is well below the
  forward one, and the smoothed NEES (position, velocity; from states_smoothed.csv's sigmas, like
  test_pipeline_consistency.py) sits in its chi-square band, in NAV and in PRED.
- A third party's smoother (``tests/plugins/smoother_site``, installed through its entry point)
  arrives through the same slot.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import (
    CONFIGS,
    PAPER,
    RATE,
    W_MAN,
    Traj,
    errors,
    ned_sigmas,
    read_table,
    read_trajectory,
    run,
)

from fusionkit import manager
from fusionkit.eval.metrics import chi2_band

SEEDS = (1, 2, 3)
DURATION = "inputs.simulate.duration_s=330"  # alignment, 100 s of NAV, the manoeuvring outage
RTS = "pipeline.smoother.name=rts"
SITE = Path(__file__).resolve().parents[1] / "plugins" / "smoother_site"


def _smoothed(run_dir: Path) -> Traj:
    """trajectory_smoothed.csv read like trajectory.csv."""
    alias = run_dir / "smoothed_view"
    alias.mkdir(exist_ok=True)
    target = alias / "trajectory.csv"
    if not target.exists():
        target.symlink_to(run_dir / "trajectory_smoothed.csv")
    return read_trajectory(alias)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, dict]]:
    out = {}
    d = tmp_path_factory.mktemp("fwd_seed1")
    out["off"] = (d, run(PAPER, d, "seed=1", DURATION, RATE, "output.gains=false"))
    for s in SEEDS:
        d = tmp_path_factory.mktemp(f"rts_seed{s}")
        out[f"rts{s}"] = (d, run(PAPER, d, f"seed={s}", DURATION, RATE, "output.gains=false", RTS))
    return out


def test_the_forward_pass_does_not_move_and_the_files_match(
    runs: dict[str, tuple[Path, dict]],
) -> None:
    off, r_off = runs["off"]
    on, r_on = runs["rts1"]
    for name in ("trajectory.csv", "states.csv"):
        assert (off / name).read_bytes() == (on / name).read_bytes(), name
    assert r_on["metrics"] == r_off["metrics"] and r_on["counts"] == r_off["counts"]
    fwd, sm = read_trajectory(on), _smoothed(on)
    assert sm.header == fwd.header
    assert np.array_equal(sm.t, fwd.t) and np.array_equal(sm.mode, fwd.mode)
    st, ss = read_table(on / "states.csv"), read_table(on / "states_smoothed.csv")
    assert list(ss) == list(st) and np.array_equal(ss["t"], st["t"])
    m, ms = r_on["metrics"], r_on["metrics_smoothed"]
    assert set(ms) == set(m) and set(ms["windows"][0]) == set(m["windows"][0])
    assert r_on["smoother"]["name"] == "rts" and r_on["smoother"]["epochs"] == r_on["counts"]["epochs"]
    assert not (on / "smoother_store").exists()
    assert "smoother" not in r_off and "metrics_smoothed" not in r_off
    # COARSE rows are the alignment's: not changed
    coarse = fwd.mode == "COARSE"
    assert np.array_equal(sm.lat[coarse], fwd.lat[coarse])


def test_the_smoothed_outage_error_is_well_below_the_forward_one(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """Undamped (configs/undamped.yaml), where the forward error grows over the outage: the smoothed
    max horizontal error is a fraction of the forward one (measured 0.12-0.27 on these seeds).
    With damping the forward error stays near the GNSS averaging floor and the smoother has little
    to remove (docs/results.md, "Smoothing")."""
    for s in SEEDS:
        d = tmp_path_factory.mktemp(f"undamped_rts{s}")
        rep = run(CONFIGS / "undamped.yaml", d, f"seed={s}", DURATION, RATE, RTS)
        fwd, sm = read_trajectory(d), _smoothed(d)
        inside = (fwd.t >= W_MAN[0]) & (fwd.t <= W_MAN[1])
        ef, es = errors(fwd)["horiz"][inside], errors(sm)["horiz"][inside]
        msg = f"seed {s}: max {es.max():.2f} m smoothed, {ef.max():.2f} m forward"
        assert es.max() < 0.35 * ef.max(), msg
        # the report scores the same thing
        w = rep["metrics_smoothed"]["windows"][0]
        assert abs(w["max_h_m"] - es.max()) < 0.05


def _nees(run_dir: Path, mode: str) -> tuple[float, float, int]:
    tr = _smoothed(run_dir)
    st = read_table(run_dir / "states_smoothed.csv")
    last = np.r_[st["t"][1:] != st["t"][:-1], True]
    st = {k: v[last] for k, v in st.items()}
    row = np.searchsorted(tr.t, st["t"] + 0.005)  # first row after the epoch: its final state
    keep = row < len(tr.t)
    row, st = row[keep], {k: v[keep] for k, v in st.items()}
    sel = tr.mode[row] == mode
    row, st = row[sel], {k: v[sel] for k, v in st.items()}
    sub = Traj(tr.header, tr.t[row], tr.lat[row], tr.lon[row], tr.h[row], tr.vel[row], tr.rpy_deg[row],
               tr.mode[row])  # fmt: skip
    e = errors(sub)
    s_pos = ned_sigmas(st, sub.lat, sub.h)
    s_vel = np.column_stack([st["sigma_dVn"], st["sigma_dVe"], st["sigma_dVd"]])
    return (float(np.mean(np.sum((e["ned"] / s_pos) ** 2, axis=1))),
            float(np.mean(np.sum((e["vel"] / s_vel) ** 2, axis=1))), len(row))  # fmt: skip


@pytest.mark.parametrize("mode", ["NAV", "PRED"])
def test_smoothed_nees_in_its_band(runs: dict[str, tuple[Path, dict]], mode: str) -> None:
    values = np.array([_nees(runs[f"rts{s}"][0], mode) for s in SEEDS])
    assert values[:, 2].min() > (100 if mode == "NAV" else 15)
    lo, hi = chi2_band(3, len(SEEDS), 0.95)
    pos, vel = values[:, 0].mean(), values[:, 1].mean()
    print(f"{mode}: smoothed NEES position {pos:.2f}, velocity {vel:.2f}, band [{lo:.2f}, {hi:.2f}]")
    assert lo < pos < hi, f"position NEES {pos:.2f} outside [{lo:.2f}, {hi:.2f}] ({values[:, 0]})"
    assert lo < vel < hi, f"velocity NEES {vel:.2f} outside [{lo:.2f}, {hi:.2f}] ({values[:, 1]})"


def test_keep_store_keeps_the_history(tmp_path: Path) -> None:
    keep = "pipeline.smoother.params.keep_store=true"
    rep = run(PAPER, tmp_path, "inputs.simulate.duration_s=200", RATE, RTS, keep)
    store = tmp_path / "smoother_store"
    assert rep["smoother"]["store_kept"] == str(store)
    assert (store / "epochs.f64").stat().st_size > 0 and (store / "rows.f64").stat().st_size > 0


@pytest.fixture
def tp_installed():
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(SITE))
        manager._cached_registry.cache_clear()
        yield
        manager._cached_registry.cache_clear()
    for name in [m for m in sys.modules if m == "fk_tpsmoother"]:
        sys.modules.pop(name)


def test_a_third_party_smoother_arrives_through_the_slot(tp_installed: None, tmp_path: Path) -> None:
    from fusionkit.cli.main import main

    assert main(["plugins", "--json"]) == 0
    reg = manager.get_registry()
    assert "tp_prior" in reg.names("smoother")
    assert reg.provider("smoother", "tp_prior").dist == "fk-tpsmoother"
    rep = run(PAPER, tmp_path, "inputs.simulate.duration_s=200", RATE, "pipeline.smoother.name=tp_prior")
    assert rep["smoother"]["name"] == "tp_prior"
    fwd, sm = read_trajectory(tmp_path), _smoothed(tmp_path)
    # the forward prior as the "smoothed" estimate: the forward trajectory again
    assert np.max(np.abs(sm.lat - fwd.lat)) < 1e-10 and np.max(np.abs(sm.vel - fwd.vel)) < 1e-4
    assert json.loads((tmp_path / "report.json").read_text())["metrics_smoothed"] == rep["metrics_smoothed"]
