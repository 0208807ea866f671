"""Proof that the door works: a third party's plugin, written only against ``fusionkit.plugin``,
re-implements the GPS source (``tp_gps``), the damping-role odometer (``tp_odometer``) and the
15-state error model (``tp_stancic15``, not a subclass of fusionkit's), is installed as a fake
distribution (``thirdparty/fk_thirdparty-1.0.dist-info``, entry point group ``fusionkit``) and
runs the paper drive and the drive_0708 excerpt with the builtins' results to 1e-9, on the same
compiled speed path.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fusionkit import manager
from fusionkit.plugin import AidingSource, EpochContext, StreamData
from fusionkit.testing import (
    aiding_context,
    build_context,
    check_aiding_source,
    check_error_model,
    check_plugin,
    nav_state,
)

HERE = Path(__file__).resolve().parent
SITE = HERE / "thirdparty"
PACKAGE = SITE / "fk_thirdparty"
ROOT = HERE.parent.parent
PAPER = ROOT / "configs" / "paper_adaptive.yaml"
DRIVE_0708 = ROOT / "configs" / "real" / "drive_0708_ci.yaml"
JIT = os.environ.get("FUSIONKIT_JIT", "1") not in ("0", "false", "no")

#: The paper config with its three slots swapped to the copies. Setting a slot's name resets its
#: params to the plugin's defaults, so the builtin's params the config sets are given again.
PAPER_COPY = [
    "pipeline.aiding.gps.name=tp_gps",
    "pipeline.aiding.odometer.name=tp_odometer",
    "pipeline.aiding.odometer.params.role=damping",
    "pipeline.aiding.odometer.params.rate_hz=10",
    "pipeline.error_model.name=tp_stancic15",
    "pipeline.error_model.params.frame=body",
]
DRIVE_0708_COPY = [
    "pipeline.aiding.gps.name=tp_gps",
    "pipeline.aiding.gps.params.use_velocity=false",
    "pipeline.aiding.gps.params.use_file_std=true",
    "pipeline.aiding.gps.params.std_scale=3.0",
    "pipeline.aiding.gps.params.min_std_m=0.03",
]


def _forget_package() -> None:
    for name in [m for m in sys.modules if m == "fk_thirdparty" or m.startswith("fk_thirdparty.")]:
        sys.modules.pop(name)


@pytest.fixture(scope="module")
def installed():
    """``fk-thirdparty 1.0`` installed: its site directory first on sys.path, registry rebuilt."""
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(SITE))
        manager._cached_registry.cache_clear()
        import fk_thirdparty.plugin

        yield fk_thirdparty.plugin
        manager._cached_registry.cache_clear()
    _forget_package()


# --- the package is a third party's: entry point, imports -------------------------------------------
def test_the_copies_arrive_through_the_entry_point(installed):
    from fusionkit.manager import get_registry

    registry = get_registry()
    for slot, name in (("aiding", "tp_gps"), ("aiding", "tp_odometer"), ("error_model", "tp_stancic15")):
        assert name in registry.names(slot)
        provider = registry.provider(slot, name)
        assert (provider.plugin, provider.dist, provider.version) == ("thirdparty", "fk-thirdparty", "1.0")
    assert registry.pm.get_plugin("thirdparty") is installed


def test_the_package_imports_only_the_plugin_contract():
    allowed = {"fusionkit.plugin", "numpy", "pydantic", "math", "typing", "__future__"}
    seen = set()
    for path in sorted(PACKAGE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # its own modules
                    continue
                mods = [node.module or ""]
            else:
                continue
            for mod in mods:
                seen.add(mod)
                assert mod in allowed, f"{path.name} imports {mod}: only fusionkit.plugin is the door"
    assert "fusionkit.plugin" in seen


# --- the contract checks ------------------------------------------------------------------------------
def _gps_stream(n: int = 20) -> StreamData:
    rng = np.random.default_rng(7)
    t = 100.0 + np.arange(n) * 0.25
    lat = math.radians(45.0) + 1e-7 * np.arange(n)
    lon = math.radians(15.0) + 2e-7 * np.arange(n)
    h = 120.0 + 0.01 * rng.standard_normal(n)
    vel = np.tile([8.0, 6.0, -0.1], (n, 1)) + 0.02 * rng.standard_normal((n, 3))
    vel[3] = np.nan  # a fix without velocity
    lat[5] = np.nan  # a missing fix
    sats = np.full(n, 9.0)
    sats[7] = 3.0  # too few satellites
    pdop = np.full(n, 1.5)
    pdop[8] = 30.0  # too large a PDOP
    pos_std = np.abs(0.01 + 0.005 * rng.standard_normal((n, 3)))
    pos_std[2] = np.nan  # the spec's std for this one
    vel_std = np.full((n, 3), 0.02)
    quality = np.ones(n)
    quality[9] = 2.0
    cols = {
        "lat_rad": lat, "lon_rad": lon, "h_m": h, "vel_n_mps": vel, "sats": sats, "pdop": pdop,
        "pos_std_m": pos_std, "vel_std_mps": vel_std, "quality": quality,
    }  # fmt: skip
    return StreamData("gps", t, cols, "synthetic")


def _odometer_stream(n: int = 400) -> StreamData:
    t = 100.0 + np.arange(1, n + 1) * 0.01
    speed = 10.0 + 0.5 * np.sin(t) + 0.01 * np.cos(37.0 * t)
    return StreamData("odometer", t, {"speed_mps": speed}, "synthetic")


def _contexts(nav: np.ndarray) -> list[EpochContext]:
    return [
        aiding_context(nav, t=101.0),
        aiding_context(nav, t=101.37, dt_extrap=0.08, omega_ib_b=np.array([0.02, -0.01, 0.3])),
        aiding_context(nav, mode="PRED", t=102.55, dt_extrap=-0.03),
    ]


def test_contract_checks_pass_for_the_copies(installed, fk_noise):
    from fk_thirdparty.errormodel import TpStancic15
    from fk_thirdparty.gnss import TpGps, TpGpsParams
    from fk_thirdparty.odometer import TpOdometer, TpOdometerParams

    specs = check_plugin(installed, build_context())
    assert {(s.slot, s.name) for s in specs} == {
        ("aiding", "tp_gps"), ("aiding", "tp_odometer"), ("error_model", "tp_stancic15"),
    }  # fmt: skip
    nav = nav_state()
    f_n = np.array([0.3, 0.1, -9.806])
    for frame in ("body", "ned"):
        check_error_model(TpStancic15(frame), nav, f_n, fk_noise, 1.0, name=f"tp_stancic15/{frame}")
    model = TpStancic15()
    gps = TpGps(TpGpsParams(max_quality=1), build_context(lever_arm_m=(0.3, -0.2, -1.1)))
    gps.bind(_gps_stream())
    measured = 0
    for k in range(len(gps.epochs())):
        for ctx in _contexts(nav):
            measured += check_aiding_source(gps, model, nav, ctx, k=k, name="tp_gps") is not None
    assert measured > 0
    for role in ("damping", "update"):
        odo = TpOdometer(TpOdometerParams(role=role, rate_hz=10), build_context())
        odo.bind(_odometer_stream())
        for ctx in _contexts(nav):
            assert check_aiding_source(odo, model, nav, ctx, k=3, name="tp_odometer") is not None
        if role == "damping":
            assert odo.damping_measurement(nav, model, _contexts(nav)[0]) is not None


def test_a_damping_odometer_without_damping_measurement_fails_the_check(installed, fk_error_model):
    from fk_thirdparty.odometer import TpOdometer, TpOdometerParams

    members = {k: v for k, v in vars(TpOdometer).items() if k not in ("damping_measurement", "__dict__")}
    Silent = type("SilentOdometer", (AidingSource,), members)  # noqa: N806 - a class
    assert "damping_measurement" not in vars(Silent)
    odo = Silent(TpOdometerParams(role="damping"), build_context())
    odo.bind(_odometer_stream())
    nav = nav_state()
    with pytest.raises(AssertionError) as info:
        check_aiding_source(odo, fk_error_model, nav, aiding_context(nav, t=101.0), name="silent")
    msg = str(info.value)
    assert "'silent'" in msg and "role is 'damping'" in msg
    assert "damping_measurement() is not implemented" in msg


# --- the copies give the builtins' numbers, call by call ------------------------------------------------
def test_the_copies_equal_the_builtins_call_by_call(installed, fk_noise):
    from fk_thirdparty.errormodel import TpStancic15
    from fk_thirdparty.gnss import TpGps, TpGpsParams
    from fk_thirdparty.odometer import TpOdometer, TpOdometerParams
    from fusionkit_builtins.aiding.gps import Gps, GpsParams
    from fusionkit_builtins.aiding.odometer import Odometer, OdometerParams

    from fusionkit.nav.errormodel import Stancic15

    nav = nav_state()
    f_n = np.array([0.3, 0.1, -9.806])
    for frame in ("body", "ned"):
        mine, theirs = TpStancic15(frame), Stancic15(frame)
        for a, b in zip(mine.system(nav, f_n, fk_noise, 0.7), theirs.system(nav, f_n, fk_noise, 0.7)):
            assert np.array_equal(a, b)
        P0 = (fk_noise, np.array([3.0, 2.0, 5.0]), np.full(3, 0.1), np.radians([0.2, 0.3, 3.0]), nav)
        assert np.array_equal(mine.initial_covariance(*P0), theirs.initial_covariance(*P0))
        assert np.array_equal(mine.control_matrix(nav), theirs.control_matrix(nav))
        assert np.array_equal(mine.control_gain(0.2, 1e-3), theirs.control_gain(0.2, 1e-3))
        x = np.random.default_rng(3).standard_normal(15) * 1e-3
        x[9:11] *= 1e-5
        assert np.array_equal(mine.correct(nav, x), theirs.correct(nav, x))
        for a, b in zip(mine.sensor_errors(nav, x), theirs.sensor_errors(nav, x)):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-18)
        km, kt = mine.kernels(fk_noise), theirs.kernels(fk_noise)
        for a, b in zip(km.system(nav, f_n, 1.0), kt.system(nav, f_n, 1.0)):
            assert np.array_equal(a, b)
        P = theirs.initial_covariance(*P0)
        cal_m, cal_t = [np.zeros(3), np.zeros(3)], [np.zeros(3), np.zeros(3)]
        out_m = km.feedback(nav.copy(), x.copy(), P.copy(), *cal_m)
        out_t = kt.feedback(nav.copy(), x.copy(), P.copy(), *cal_t)
        for a, b in zip([*out_m, *cal_m], [*out_t, *cal_t]):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-18)
    model = Stancic15()
    for params in ({}, {"max_quality": 1, "std_scale": 3.0, "min_std_m": 0.03, "use_velocity": False},
                   {"use_file_std": False, "latency_s": 0.05, "vel_latency_s": 0.1}):  # fmt: skip
        ctx = build_context(lever_arm_m=(0.3, -0.2, -1.1), min_sats=5, max_pdop=6.0)
        mine, theirs = TpGps(TpGpsParams(**params), ctx), Gps(GpsParams(**params), ctx)
        mine.bind(_gps_stream())
        theirs.bind(_gps_stream())
        assert np.array_equal(mine.epochs(), theirs.epochs())
        for k in range(len(theirs.epochs())):
            assert _same_fix(mine.fix(k), theirs.fix(k))
            for ectx in _contexts(nav):
                _same_measurement(mine.measure(k, nav, model, ectx), theirs.measure(k, nav, model, ectx))
        assert mine.counts == theirs.counts
    for role in ("damping", "update"):
        for rate in (1.0, 10.0, 200.0):
            ctx = build_context()
            mine = TpOdometer(TpOdometerParams(role=role, rate_hz=rate), ctx)
            theirs = Odometer(OdometerParams(role=role, rate_hz=rate), ctx)
            mine.bind(_odometer_stream())
            theirs.bind(_odometer_stream())
            assert np.array_equal(mine.epochs(), theirs.epochs()) and mine.std == theirs.std
            for ectx in _contexts(nav):
                _same_measurement(
                    mine.damping_measurement(nav, model, ectx), theirs.damping_measurement(nav, model, ectx)
                )
                _same_measurement(mine.measure(2, nav, model, ectx), theirs.measure(2, nav, model, ectx))


def _same_fix(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is b
    fa, fb = dataclasses.astuple(a), dataclasses.astuple(b)
    return all(np.array_equal(u, v, equal_nan=True) for u, v in zip(fa, fb))


def _same_measurement(a: Any, b: Any) -> None:
    assert (a is None) == (b is None)
    if a is not None:
        for u, v in ((a.z, b.z), (a.H, b.H), (a.R, b.R)):
            assert u.shape == v.shape and np.array_equal(u, v)
        assert a.t == b.t


# --- whole runs: the paper drive and the drive_0708 excerpt -------------------------------------------
def _run(path: Path, overrides: list[str], out: Path) -> dict[str, Any]:
    from fusionkit.engine.run import run_config

    manager._cached_registry.cache_clear()
    return run_config(path, overrides, out)


def _printed_unit(cell: str) -> float:
    """One unit of the last digit a CSV cell prints (``44.812518673`` -> 1e-9, ``1.5e-07`` -> 1e-8)."""
    mant, _, exp = cell.lower().partition("e")
    decimals = len(mant.partition(".")[2])
    return 10.0 ** (int(exp or 0) - decimals)


def _read_csv(path: Path) -> tuple[list[str], np.ndarray, list[list[str]]]:
    """Header, the numeric columns as floats (text columns NaN) and the cells as printed."""
    lines = path.read_text(encoding="utf-8").splitlines()
    names = lines[0].split(",")
    cells = [line.split(",") for line in lines[1:]]
    numeric = []
    for j in range(len(names)):
        try:
            float(cells[0][j]) if cells else 0.0
            numeric.append(j)
        except ValueError:
            pass
    values = np.full((len(cells), len(names)), np.nan)
    if cells:
        values[:, numeric] = np.loadtxt(path, delimiter=",", skiprows=1, usecols=numeric, ndmin=2)
    return names, values, cells


def compare_csv(a: Path, b: Path, rel: float = 1e-9) -> dict[str, float]:
    """The largest difference per column of two CSVs of one run layout; asserts every cell within
    what ``rel`` allows for the printed precision: true values within ``rel`` (relative below 1,
    absolute above: 1e-9 deg of latitude, not 1e-9 of 45 deg) move a printed cell by at most one
    unit of its last digit plus that much. Text columns (``mode``) must be equal."""
    names, va, ca = _read_csv(a)
    names_b, vb, cb = _read_csv(b)
    assert names == names_b and va.shape == vb.shape, f"{a.name}: layouts differ"
    diffs = {}
    for j, col in enumerate(names):
        if np.isnan(va[:, j]).all() and len(va):
            assert [r[j] for r in ca] == [r[j] for r in cb], f"{a.name}: column {col} differs"
            continue
        d = np.abs(va[:, j] - vb[:, j])
        diffs[col] = float(np.max(d)) if d.size else 0.0
        for i in np.flatnonzero(d > 0):  # only cells that differ at all: their printed unit
            tol = max(_printed_unit(ca[i][j]), _printed_unit(cb[i][j])) + rel * min(1.0, abs(va[i, j]))
            assert d[i] <= tol * (1 + 1e-12), f"{a.name} row {i + 1} {col}: {ca[i][j]} vs {cb[i][j]}"
    return diffs


def compare_metrics(a: Any, b: Any, where: str = "metrics", rel: float = 1e-9) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for key in a:
            compare_metrics(a[key], b[key], f"{where}.{key}", rel)
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (u, v) in enumerate(zip(a, b)):
            compare_metrics(u, v, f"{where}[{i}]", rel)
    elif isinstance(a, float) and isinstance(b, (int, float)):
        assert math.isclose(a, b, rel_tol=rel, abs_tol=1e-300) or (math.isnan(a) and math.isnan(b)), where
    else:
        assert a == b, where


def test_the_csv_comparison_allows_one_printed_unit_and_nothing_more(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("t,lat_deg,s,mode\n1.0,44.812518673,1.23456789e-07,NAV\n", encoding="utf-8")
    b.write_text("t,lat_deg,s,mode\n1.0,44.812518674,1.23456790e-07,NAV\n", encoding="utf-8")
    diffs = compare_csv(a, b)  # a rounding flip of the last digit: what a 1e-9 difference can do
    assert 0 < diffs["lat_deg"] < 2e-9 and 0 < diffs["s"] < 2e-15
    b.write_text("t,lat_deg,s,mode\n1.0,44.812518676,1.23456789e-07,NAV\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="lat_deg"):
        compare_csv(a, b)
    b.write_text("t,lat_deg,s,mode\n1.0,44.812518673,1.23456789e-07,PRED\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="mode"):
        compare_csv(a, b)


def trajectory_differences(a: Path, b: Path) -> dict[str, float]:
    """Max differences of two trajectory.csv: horizontal position [m], height [m], velocity [m/s],
    attitude [deg]."""
    names, ta, _ = _read_csv(a)
    _, tb, _ = _read_csv(b)
    col = {name: j for j, name in enumerate(names)}

    def d(name: str) -> np.ndarray:
        return ta[:, col[name]] - tb[:, col[name]]

    r = 6378137.0
    dn = np.radians(d("lat_deg")) * r
    de = np.radians(d("lon_deg")) * r * np.cos(np.radians(ta[:, col["lat_deg"]]))
    dv = np.stack([d(c) for c in ("vn_mps", "ve_mps", "vd_mps")])
    datt = np.stack([(d(c) + 180.0) % 360.0 - 180.0 for c in ("roll_deg", "pitch_deg", "yaw_deg")])
    return {
        "pos_h_m": float(np.max(np.hypot(dn, de))),
        "h_m": float(np.max(np.abs(d("h_m")))),
        "vel_mps": float(np.max(np.abs(dv))),
        "att_deg": float(np.max(np.abs(datt))),
    }


def _check_runs(tmp: Path, builtin: dict[str, Any], copy: dict[str, Any]) -> dict[str, Any]:
    for name in ("trajectory.csv", "states.csv", "gains.csv"):
        compare_csv(tmp / "copy" / name, tmp / "builtin" / name)
    compare_metrics(copy["metrics"], builtin["metrics"])
    assert copy["counts"] == builtin["counts"]
    assert copy["aiding"] == builtin["aiding"]
    diffs = trajectory_differences(tmp / "copy" / "trajectory.csv", tmp / "builtin" / "trajectory.csv")
    print(f"\n{tmp.name}: copy vs builtin, max differences {diffs}")
    return diffs


def test_the_paper_drive_with_the_copies_equals_the_builtins(installed, tmp_path):
    builtin = _run(PAPER, [], tmp_path / "builtin")
    copy = _run(PAPER, PAPER_COPY, tmp_path / "copy")
    resolved = (tmp_path / "copy" / "resolved.yaml").read_text(encoding="utf-8")
    for name in ("tp_gps", "tp_odometer", "tp_stancic15"):
        assert f"name: {name}" in resolved
    gains = np.genfromtxt(tmp_path / "copy" / "gains.csv", delimiter=",", names=True)
    assert np.count_nonzero(gains["control"] == 2) > 10  # the odometer copy drove the damping
    assert builtin["counts"]["gps_withheld"] == 42  # both outages (21 fixes each)
    diffs = _check_runs(tmp_path, builtin, copy)
    assert diffs["pos_h_m"] < 1e-3 and diffs["vel_mps"] <= 1e-4 and diffs["att_deg"] <= 1e-4


def test_the_drive_0708_excerpt_with_the_gps_copy_equals_the_builtins(installed, tmp_path):
    builtin = _run(DRIVE_0708, [], tmp_path / "builtin")
    copy = _run(DRIVE_0708, DRIVE_0708_COPY, tmp_path / "copy")
    assert "name: tp_gps" in (tmp_path / "copy" / "resolved.yaml").read_text(encoding="utf-8")
    assert builtin["counts"]["gps_withheld"] > 0 and builtin["metrics"]["windows"]
    diffs = _check_runs(tmp_path, builtin, copy)
    assert diffs["pos_h_m"] < 1e-3 and diffs["vel_mps"] <= 1e-4 and diffs["att_deg"] <= 1e-4


# --- the same compiled speed path ---------------------------------------------------------------------
def _closure(fn: Any) -> list[Any]:
    return [c.cell_contents for c in (fn.__closure__ or ())]


def test_the_error_model_copy_hands_the_navigator_compiled_kernels(installed, fk_noise):
    from fk_thirdparty.errormodel import TpStancic15

    from fusionkit.plugin import kernels

    k = TpStancic15().kernels(fk_noise)
    assert k.correct is kernels.correct_nav
    assert any(c is kernels.fill_system for c in _closure(k.system))
    assert any(c is kernels.discretize_taylor for c in _closure(k.system))
    assert any(c is kernels.reset_core_states for c in _closure(k.feedback))
    if JIT:
        from numba.core.dispatcher import Dispatcher

        for fn in (k.correct, kernels.fill_system, kernels.discretize_taylor, kernels.reset_core_states):
            assert isinstance(fn, Dispatcher), fn


def test_a_plugins_own_njit_code_can_call_the_public_kernels():
    """The gap this proof found: ``fusionkit.kernels`` handed out fusionkit._jit's lazy Python
    wrappers, which numba code cannot call (and which stayed in a plugin's hot path)."""
    from fusionkit.plugin import kernels, njit

    def corrected_speed(nav: np.ndarray, x: np.ndarray) -> float:
        out = kernels.correct_nav(nav, x)
        return math.hypot(out[3], out[4])

    compiled = njit(corrected_speed)
    nav = nav_state()
    x = np.zeros(15)
    x[0:2] = [0.5, -0.25]
    want = math.hypot(nav[3] - 0.5, nav[4] + 0.25)
    assert compiled(nav, x) == pytest.approx(want, rel=1e-15)
    if JIT:
        from numba.core.dispatcher import Dispatcher

        assert isinstance(compiled.dispatcher(), Dispatcher)


def _navigator_seconds_per_epoch(overrides: list[str], inputs: Any) -> float:
    """CPU seconds per filter epoch of the navigator alone (no files) on already loaded inputs."""
    from fusionkit.config.loader import load_config
    from fusionkit.engine.assembly import assemble
    from fusionkit.engine.navigator import Navigator
    from fusionkit.engine.recorder import RunRecorder, TrajectoryWriter
    from fusionkit.engine.run import outage_windows

    loaded = load_config(PAPER, overrides)
    asm = assemble(loaded.model, loaded.registry, loaded.doc.base_dir)
    blocks = [
        StreamData(b.stream, b.t, dict(b.columns), b.source, dict(b.counts), dict(b.meta))
        for b in inputs.imu_blocks
    ]
    fresh = dataclasses.replace(inputs, imu_blocks=blocks, streams=dict(inputs.streams))
    windows = outage_windows(asm.config, fresh)
    rec = RunRecorder(None, asm.config, asm.error_model.state_names)
    nav = Navigator(asm, fresh, windows, TrajectoryWriter(None, asm.config), rec)
    c0 = time.process_time()
    report = nav.run()
    return (time.process_time() - c0) / report["counts"]["epochs"]


@pytest.mark.skipif(not JIT, reason="FUSIONKIT_JIT=0: no compiled path to compare")
def test_the_navigator_is_as_fast_with_the_error_model_copy(installed):
    from fusionkit.config.loader import load_config
    from fusionkit.engine.assembly import assemble
    from fusionkit.engine.inputs import load_inputs

    manager._cached_registry.cache_clear()
    loaded = load_config(PAPER, [])
    inputs = load_inputs(assemble(loaded.model, loaded.registry, loaded.doc.base_dir))
    inputs.imu_blocks = list(inputs.imu_blocks)  # simulated once, not timed
    variants = {"builtin": [], "copy": PAPER_COPY}
    for sets in variants.values():
        _navigator_seconds_per_epoch(sets, inputs)  # compile, warm caches
    best = {name: math.inf for name in variants}
    for _ in range(3):  # interleaved, best of 3: robust on a shared machine
        for name, sets in variants.items():
            best[name] = min(best[name], _navigator_seconds_per_epoch(sets, inputs))
    us = {name: round(v * 1e6, 1) for name, v in best.items()}
    print(f"\nnavigator CPU per epoch [us], best of 3: {us}, ratio {best['copy'] / best['builtin']:.3f}")
    assert best["copy"] <= 1.25 * best["builtin"], best
