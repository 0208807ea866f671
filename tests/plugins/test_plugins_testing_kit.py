"""fusionkit.testing: each contract check passes real components and catches each kind of broken one
with a message naming the component and the problem."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fusionkit.nav.errormodel import Conventional15, Stancic15
from fusionkit.plugin import (
    AidingSource,
    ComponentSpec,
    DampingPolicy,
    Measurement,
    Params,
    Reader,
    StreamData,
    hookimpl,
)
from fusionkit.testing import (
    aiding_context,
    build_context,
    check_aiding_source,
    check_component_spec,
    check_damping_policy,
    check_error_model,
    check_plugin,
    check_reader,
    epoch_infos,
    imu_noise,
    nav_state,
)

NAV = nav_state()
F_N = np.array([0.4, -0.2, -9.80])


# --- helpers and fixtures ------------------------------------------------------------------------
def test_nav_state_is_a_sensible_10_state(fk_nav_state):
    assert fk_nav_state.shape == (10,) and fk_nav_state.dtype == np.float64
    assert math.degrees(fk_nav_state[0]) == pytest.approx(45.0)
    assert np.linalg.norm(fk_nav_state[6:10]) == pytest.approx(1.0, abs=1e-15)
    assert math.hypot(*fk_nav_state[3:5]) == pytest.approx(10.0)


def test_noise_comes_from_the_spec_model(fk_noise):
    # 0.3 deg/sqrt(h) ARW -> PSD (0.3 * pi/180 / 60)^2 rad^2/s
    assert fk_noise.gyro_psd == pytest.approx(np.full(3, (0.3 * math.pi / 180 / 60) ** 2))
    assert fk_noise.gyro_gm_beta == pytest.approx(np.full(3, 1 / 300))
    assert fk_noise.acc_bias_std == pytest.approx(np.full(3, 2e-3 * 9.80665), rel=1e-3)


def test_build_context(fk_build_context, tmp_path):
    assert fk_build_context.base_dir == tmp_path
    assert float(fk_build_context.sensors.gps.pos_std_m) == 2.0
    assert fk_build_context.min_sats == 4


def test_fk_registry_install_makes_load_config_see_the_plugins(fk_registry, tmp_path):
    from fusionkit.config.loader import load_config

    registry = fk_registry(plugins=[("good", GoodPlugin())], install=True)
    assert registry.names("damping") == ["good_gain"]
    cfg = tmp_path / "c.yaml"
    cfg.write_text("inputs: {simulate: {scenario: s.yaml}}\npipeline:\n  damping: {name: good_gain}\n")
    loaded = load_config(cfg)
    assert loaded.registry.names("damping") == ["good_gain"]
    assert loaded.model.pipeline.damping.params.k1_per_s == 0.02


def test_fusionkit_testing_imports_without_pytest():
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'pytest' or name.startswith('_pytest'): raise ImportError('no pytest here')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import fusionkit.testing as t\n"
        "assert t.pytest is None and not hasattr(t, 'fk_nav_state')\n"
        "t.check_damping_policy(__import__('fusionkit_baro.damping', fromlist=['x']).ConstantGain("
        "__import__('fusionkit_baro.damping', fromlist=['x']).ConstantGainParams()))\n"
        if _baro_installed()
        else "import sys\n"
        "sys.modules['pytest'] = None\n"
        "import fusionkit.testing as t\n"
        "assert t.pytest is None and not hasattr(t, 'fk_nav_state')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr


def _baro_installed() -> bool:
    try:
        import fusionkit_baro  # noqa: F401
    except ImportError:
        return False
    return True


# --- check_component_spec / check_plugin ------------------------------------------------------------
class GainParams(Params):
    k1_per_s: float = 0.02


class Gain(DampingPolicy):
    def __init__(self, params, ctx):
        self.k1 = params.k1_per_s

    def gains(self, info):
        return self.k1, 0.0


class GoodPlugin:
    @hookimpl
    def fusionkit_register_components(self):
        return [ComponentSpec("damping", "good_gain", GainParams, Gain, "a constant gain")]


def test_good_spec_and_plugin_pass():
    component = check_component_spec(ComponentSpec("damping", "good_gain", GainParams, Gain, "a gain"))
    assert isinstance(component, Gain)
    assert [s.name for s in check_plugin(GoodPlugin())] == ["good_gain"]


class NameParams(Params):
    name: str = "x"


class RequiredParams(Params):
    k1_per_s: float


class PathParams(Params):
    path: str = ""


class LooseParams(Params):
    model_config = {"extra": "allow", "frozen": True}


@pytest.mark.parametrize(
    "spec, message",
    [
        (
            ComponentSpec("dampers", "g", GainParams, Gain, "s"),
            "slot 'dampers' is not one of reader, imu_model",
        ),
        (
            ComponentSpec("damping", "my.gain", GainParams, Gain, "s"),
            "name 'my.gain' must be a non-empty string",
        ),
        (ComponentSpec("damping", "g", dict, Gain, "s"), "params is <class 'dict'>, expected a subclass"),
        (ComponentSpec("damping", "g", NameParams, Gain, "s"), "declares 'name'; the registry adds that tag"),
        (ComponentSpec("damping", "g", RequiredParams, Gain, "s"), "does not construct from defaults"),
        (ComponentSpec("damping", "g", LooseParams, Gain, "s"), "must forbid unknown keys"),
        (ComponentSpec("reader", "r", PathParams, Gain, "s"), "reader params PathParams declare ['path']"),
        (
            ComponentSpec("damping", "g", GainParams, lambda p, c: object(), "s"),
            "factory returned a object, expected an instance of fusionkit.plugin.DampingPolicy",
        ),
        (
            ComponentSpec("aiding", "g", GainParams, Gain, "s"),
            "expected an instance of fusionkit.plugin.AidingSource",
        ),
        (ComponentSpec("damping", "g", GainParams, Gain, "two\nlines"), "must be one non-empty line"),
        ("not a spec", "registered a str, expected fusionkit.plugin.ComponentSpec"),
    ],
)
def test_broken_specs_are_named_and_explained(spec, message):
    with pytest.raises(AssertionError) as info:
        check_component_spec(spec, provider="plugin fake")
    text = str(info.value)
    assert text.startswith("fusionkit.testing: component ") and message in text, text
    if isinstance(spec, ComponentSpec):
        assert f"{spec.slot}/{spec.name!r} of plugin fake" in text


def test_check_plugin_rejects_an_empty_plugin():
    class Empty:
        @hookimpl
        def fusionkit_register_components(self):
            return []

    with pytest.raises(AssertionError, match="plugin Empty: registers no components"):
        check_plugin(Empty())


# --- check_aiding_source ---------------------------------------------------------------------------------
class Fake(AidingSource):
    """Returns whatever the test configures: a height measurement by default."""

    def __init__(self, **change):
        self.change = change

    def measure(self, k, nav, model, ctx):
        H = np.zeros((1, model.n_states))
        H[0, model.index("dh")] = 1.0
        parts = {"z": np.array([nav[2] - 100.0]), "H": H, "R": np.array([[0.25]]), "source": "fake", "t": 1.0}
        parts.update(self.change)
        if "mutate" in parts:
            nav[2] += 1.0
        return Measurement(parts["z"], parts["H"], parts["R"], parts["source"], parts["t"])


def test_a_good_source_passes(fk_error_model):
    meas = check_aiding_source(Fake(), fk_error_model, NAV, aiding_context(NAV))
    assert meas.z == pytest.approx([NAV[2] - 100.0])


@pytest.mark.parametrize(
    "change, message",
    [
        ({"H": np.zeros((1, 14))}, "H has shape (1, 14), expected (1, 15) = (len(z), model.n_states)"),
        ({"R": np.eye(2)}, "R has shape (2, 2), expected (1, 1)"),
        ({"z": np.zeros((1, 1))}, "z has shape (1, 1), expected (m,) with m >= 1"),
        ({"z": np.array([np.nan])}, "z has non-finite entries"),
        ({"z": [1.0]}, "z is a list, expected a numpy array"),
        ({"R": np.array([[-1.0]])}, "R is not positive semi-definite (smallest eigenvalue -1)"),
        (
            {"z": np.zeros(2), "H": np.eye(2, 15), "R": np.array([[1.0, 0.5], [0.4, 1.0]])},
            "R is not symmetric",
        ),
        (
            {"z": np.zeros(2), "H": np.eye(2, 15), "R": np.array([[1.0, 2.0], [2.0, 1.0]])},
            "R is not positive semi-definite",
        ),
        ({"H": np.zeros((1, 15))}, "H is all zeros"),
        ({"source": ""}, "source '', expected the source's name"),
        ({"t": float("inf")}, "t inf, expected a finite time"),
        ({"mutate": True}, "measure() modified nav in place"),
        ({"H": np.zeros((1, 15), dtype=int)}, "H has dtype int64, expected float64"),
    ],
)
def test_broken_measurements_are_caught(fk_error_model, change, message):
    with pytest.raises(AssertionError) as info:
        check_aiding_source(Fake(**change), fk_error_model, NAV.copy(), aiding_context(NAV), name="fake")
    text = str(info.value)
    assert text.startswith("fusionkit.testing: aiding source 'fake' (Fake): ") and message in text, text


def test_wrong_return_type_and_bad_epochs(fk_error_model):
    class Tuple(Fake):
        def measure(self, k, nav, model, ctx):
            m = super().measure(k, nav, model, ctx)
            return m.z, m.H, m.R

    class Unsorted(Fake):
        def epochs(self):
            return np.array([2.0, 1.0])

    with pytest.raises(
        AssertionError, match=r"returned a tuple, expected fusionkit.plugin.Measurement or None"
    ):
        check_aiding_source(Tuple(), fk_error_model, NAV, aiding_context(NAV))
    with pytest.raises(AssertionError, match="epochs\\(\\) are not sorted"):
        check_aiding_source(Unsorted(), fk_error_model, NAV, aiding_context(NAV))


# --- check_error_model ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "model", [Stancic15(), Stancic15(frame="ned"), Conventional15()], ids=["body", "ned", "conv"]
)
@pytest.mark.parametrize("dt", [0.25, 1.0])
def test_the_core_error_models_pass(model, dt):
    check_error_model(model, NAV, F_N, imu_noise(), dt)


class Broken(Stancic15):
    def __init__(self, what):
        super().__init__()
        self.what = what
        if what == "names":
            self.state_names = ("dVn",) * 15
        if what == "short":
            self.state_names = self.state_names[:14]

    def system(self, nav, f_n, noise, dt):
        Phi, Qd = super().system(nav, f_n, noise, dt)
        if self.what == "asym":
            Qd = Qd.copy()
            Qd[0, 1] += 1e-3
        if self.what == "shape":
            Phi = Phi[:14, :14]
        return Phi, Qd

    def control_matrix(self, nav):
        return super().control_matrix(nav)[:, :3] if self.what == "L" else super().control_matrix(nav)

    def correct(self, nav, x):
        out = super().correct(nav, x)
        if self.what == "quat" and np.any(x):
            out[6:10] *= 1.01
        if self.what == "inplace":
            nav[0] += 0.0 if not np.any(x) else 1e-9
        return out


@pytest.mark.parametrize(
    "what, message",
    [
        ("names", "state_names repeat ['dVn']"),
        ("short", "state_names has 14 names, expected n_states = 15"),
        ("asym", "Qd is not symmetric"),
        ("shape", "Phi has shape (14, 14), expected (15, 15)"),
        ("L", "control_matrix() has shape (15, 3), expected (15, 4)"),
        ("quat", "expected a unit quaternion"),
        ("inplace", "modified nav in place"),
    ],
)
def test_broken_error_models_are_caught(what, message):
    with pytest.raises(AssertionError) as info:
        check_error_model(Broken(what), NAV.copy(), F_N, imu_noise(), 1.0, name="broken")
    text = str(info.value)
    assert text.startswith("fusionkit.testing: error model 'broken' (Broken): ") and message in text, text


# --- check_damping_policy ---------------------------------------------------------------------------------
class Policy(DampingPolicy):
    def __init__(self, kind):
        self.kind = kind
        self.n = 0

    def gains(self, info):
        self.n += 1
        if self.kind == "negative":
            return -0.01, 0.0
        if self.kind == "nan" and info.mode == "PRED":
            return float("nan"), 0.0
        if self.kind == "list":
            return [0.01, 0.0]
        if self.kind == "sticky":  # hysteresis that reset() does not forget
            return (0.02, 1e-5) if self.n > 3 else (0.01, 1e-5)
        return (0.03, 1e-5) if info.f_h_mps2 > 1.0 else (0.01, 1e-5)


def test_a_good_policy_passes():
    gains = check_damping_policy(Policy("good"))
    assert len(gains) == len(epoch_infos()) and set(gains) == {(0.03, 1e-5), (0.01, 1e-5)}


@pytest.mark.parametrize(
    "kind, message",
    [
        ("negative", "returned negative (-0.01, 0.0)"),
        ("nan", "returned non-finite (nan, 0.0) at t=9.0 (PRED)"),
        ("list", "expected a (k1, k2) tuple"),
        ("sticky", "after reset() the gains differ at epoch 0"),
    ],
)
def test_broken_policies_are_caught(kind, message):
    with pytest.raises(AssertionError) as info:
        check_damping_policy(Policy(kind), name=kind)
    text = str(info.value)
    assert text.startswith(f"fusionkit.testing: damping policy {kind!r} (Policy): ") and message in text, text


# --- check_reader -----------------------------------------------------------------------------------------
class CsvReader(Reader):
    """A tiny native-CSV reader (gps stream), with switchable mistakes."""

    streams = ("gps",)

    def __init__(self, mistake=""):
        self.mistake = mistake

    def read(self, path, stream):
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        t = np.array([float(r["t"]) for r in rows])
        lat = np.array([float(r["lat_deg"]) for r in rows])
        lon = np.array([float(r["lon_deg"]) for r in rows])
        if self.mistake != "degrees":
            lat, lon = np.radians(lat), np.radians(lon)
        if self.mistake == "backwards":
            t = t[::-1].copy()
        cols = {"lat_rad": lat, "lon_rad": lon, "h_m": np.array([float(r["h_m"]) for r in rows])}
        if self.mistake == "missing":
            del cols["h_m"]
        if self.mistake == "shape":
            cols["vel_n_mps"] = np.zeros((len(t), 2))
        return StreamData(stream, t, cols, str(path))

    def iter_blocks(self, path, stream, block_rows=1 << 16):
        data = self.read(path, stream)
        step = block_rows if self.mistake != "big_blocks" else block_rows * 2
        for i in range(0, len(data), step):
            block = data.select(np.arange(len(data)) // step == i // step)
            if self.mistake == "lossy" and i == 0:
                continue
            yield block


@pytest.fixture
def gps_csv(tmp_path) -> Path:
    path = tmp_path / "gps.csv"
    lines = ["t,lat_deg,lon_deg,h_m"] + [
        f"{10 + i},{45 + 1e-5 * i},{15.0},{120 + 0.1 * i}" for i in range(20)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_good_reader_passes(gps_csv):
    data = check_reader(CsvReader(), gps_csv, "gps")
    assert len(data) == 20 and data.columns["lat_rad"][0] == pytest.approx(math.radians(45.0))


@pytest.mark.parametrize(
    "mistake, message",
    [
        ("degrees", "lat_rad outside +-pi/2: degrees not converted to radians?"),
        ("backwards", "t is not strictly increasing"),
        ("missing", "column 'h_m' missing"),
        ("shape", "column 'vel_n_mps' has shape (20, 2), expected (20, 3)"),
        ("lossy", "blocks do not add up to read()"),
        ("big_blocks", "has 14 rows, expected at most block_rows = 7"),
    ],
)
def test_broken_readers_are_caught(gps_csv, mistake, message):
    with pytest.raises(AssertionError) as info:
        check_reader(CsvReader(mistake), gps_csv, "gps", name="csv")
    text = str(info.value)
    assert text.startswith("fusionkit.testing: reader 'csv' (CsvReader): ") and message in text, text


def test_a_reader_asked_for_a_stream_it_does_not_carry(gps_csv):
    with pytest.raises(AssertionError, match=r"does not carry stream 'imu' \(streams = \('gps',\)\)"):
        check_reader(CsvReader(), gps_csv, "imu")


def test_build_context_defaults_give_components_what_they_need():
    ctx = build_context(lever_arm_m=[0.1, 0.0, -0.5], stream="gps")
    assert ctx.lever_arm_m == (0.1, 0.0, -0.5) and ctx.stream == "gps" and ctx.min_sats == 4
    # a plugin sees no outage schedule: withheld fixes never reach it
    assert not hasattr(ctx, "outages")


def test_the_old_options_dict_still_reads_but_warns():
    ctx = build_context(lever_arm_m=(0.1, 0.0, -0.5))
    with pytest.warns(DeprecationWarning, match="BuildContext.options is deprecated"):
        assert ctx.options["lever_arm_m"] == (0.1, 0.0, -0.5)


def test_the_old_mapping_access_to_the_epoch_context_still_reads_but_warns(fk_nav_state):
    ctx = aiding_context(fk_nav_state, mode="PRED", t=12.5)
    with pytest.warns(DeprecationWarning, match=r'EpochContext\["mode"\] is deprecated'):
        assert ctx["mode"] == "PRED"
    with pytest.warns(DeprecationWarning):
        assert ctx.get("t") == 12.5
