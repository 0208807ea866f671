"""The lazy ``njit``: kernels call kernels (across modules, before any was called), numba stays
unimported until then, the cache goes to the per-user directory, and the plain path
(``FUSIONKIT_JIT=0``) gives what the compiled path gives."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import fusionkit
from fusionkit import _jit, kernels
from fusionkit._jit import JIT_ENABLED
from fusionkit.nav import earth

MODA = """
from fusionkit._jit import njit

@njit
def sq(x):
    return x * x
"""

MODB = """
import moda
from moda import sq
from fusionkit._jit import njit

@njit
def outer(x):
    # a kernel imported by name, one reached as module.attribute, one defined further down
    return sq(x) + moda.sq(2.0) + later(x)

@njit
def later(x):
    return 1.0 + x
"""

# a third-party plugin module: it imported fusionkit's public kernels
PLUGIN = """
import math
from fusionkit.plugin import njit
from fusionkit import kernels as K
from fusionkit.kernels import radii

@njit
def north_east_scale(lat, h):
    r_m, r_p = radii(lat)
    return (r_m + h) * ((r_p + h) * math.cos(lat)) + 0.0 * K.gravity(lat, h)
"""

SCRIPT = """
import json, math, sys
import fusionkit, moda, modb, plugin_mod
before = "numba" in sys.modules
r = {"numba_before_call": before}
r["outer"] = modb.outer(3.0)
r["plugin"] = plugin_mod.north_east_scale(0.7, 120.0)
r["plugin_type"] = type(plugin_mod.north_east_scale).__name__
print(json.dumps(r))
"""


def _env(tmp_path: Path, jit: str, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "FUSIONKIT_CACHE_DIR")}
    env["FUSIONKIT_JIT"] = jit
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    env.update(extra)
    return env


def _run(tmp_path: Path, code: str, env: dict[str, str]) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("jit", ["1", "0"])
def test_a_kernel_calls_kernels_of_other_modules_before_any_was_called(tmp_path: Path, jit: str) -> None:
    (tmp_path / "moda.py").write_text(MODA)
    (tmp_path / "modb.py").write_text(MODB)
    (tmp_path / "plugin_mod.py").write_text(PLUGIN)
    r = _run(tmp_path, SCRIPT, _env(tmp_path, jit, FUSIONKIT_CACHE_DIR=str(tmp_path / "cache")))
    assert r["numba_before_call"] is False  # import fusionkit and the kernels' modules: no numba
    assert r["outer"] == 9.0 + 4.0 + 4.0
    r_m, r_p = earth.radii(0.7)
    assert r["plugin"] == pytest.approx((r_m + 120.0) * (r_p + 120.0) * np.cos(0.7), rel=1e-14)
    assert r["plugin_type"] == ("CPUDispatcher" if jit == "1" else "function")


def test_cache_goes_to_the_user_cache_dir_not_the_package(tmp_path: Path) -> None:
    pkg = Path(fusionkit.__file__).resolve().parent

    def snapshot() -> dict[str, float]:
        return {str(p): p.stat().st_mtime for p in pkg.rglob("*") if p.is_file() and p.suffix != ".pyc"}

    before = snapshot()
    cache = tmp_path / "fk-cache"
    code = "import json; from fusionkit import kernels; print(json.dumps(kernels.radii(0.3)))"
    _run(tmp_path, code, _env(tmp_path, "1", FUSIONKIT_CACHE_DIR=str(cache)))
    assert list(cache.rglob("*radii*.nbi")) and list(cache.rglob("*radii*.nbc"))
    assert snapshot() == before  # nothing written (or rewritten) under the package
    # a user's own NUMBA_CACHE_DIR wins
    own = tmp_path / "own"
    _run(tmp_path, code, _env(tmp_path, "1", FUSIONKIT_CACHE_DIR=str(cache), NUMBA_CACHE_DIR=str(own)))
    assert list(own.rglob("*radii*.nbi"))


def test_cache_dir_resolution(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("FUSIONKIT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert _jit.cache_dir() == tmp_path / "xdg" / "fusionkit" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")
    assert _jit.cache_dir() == Path.home() / ".cache" / "fusionkit" / "numba"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert _jit.cache_dir() == Path.home() / ".cache" / "fusionkit" / "numba"
    monkeypatch.setenv("FUSIONKIT_CACHE_DIR", str(tmp_path / "mine"))
    assert _jit.cache_dir() == tmp_path / "mine"


# --- the plain path gives the compiled path's bits ---------------------------------------------
EQUAL_SCRIPT = """
import json
import numpy as np
from fusionkit import kernels as K
from fusionkit.nav import strapdown
rng = np.random.default_rng(11)
out = {}
lats = rng.uniform(-1.5, 1.5, 25)
out["radii"] = [list(K.radii(float(l))) for l in lats]
out["gravity"] = [K.gravity(float(l), float(h)) for l, h in zip(lats, rng.uniform(-100, 3000, 25))]
rv = rng.normal(0, 1, (25, 3)) * np.repeat([1e-4, 1e-2, 1.0, 3.0, 1e-3], 5)[:, None]
out["quat"] = [list(K.quat_from_rotvec(*map(float, v), 1e-4)) for v in rv]
q = rng.normal(size=(10, 4))
out["dcm"] = [K.dcm_from_quat(x).tolist() + K.dcm_from_quat1(x / np.linalg.norm(x)).tolist() for x in q]
nav = np.array([0.8, 0.3, 150.0, 10.0, -3.0, 0.2, *(q[0] / np.linalg.norm(q[0]))])
F, Qc = np.empty((15, 15)), np.empty((15, 15))
K.fill_system(F, Qc, nav, np.array([0.3, -0.2, -9.8]), np.abs(rng.normal(size=(5, 3))), 0.5, True, True)
out["F"] = F.tolist()
out["Qc"] = Qc.tolist()
out["correct"] = K.correct_nav(nav, rng.normal(0, 1e-3, 15)).tolist()
n = 300
dt = np.full(n, 0.01)
dth = rng.normal(0, 1e-3, (n, 3))
dvb = rng.normal(0, 1e-2, (n, 3)) + [0.0, 0.0, -0.0981]
o = np.empty((n, 10))
end = np.empty(10)
K.propagate_kernel(nav, dt, dth, dvb, o, True, strapdown.new_carry(), 4, 4, False, end)
out["strapdown"] = o.tolist()
print(json.dumps(out))
"""


@pytest.mark.skipif(not JIT_ENABLED, reason="FUSIONKIT_JIT=0: this test compares the two paths")
def test_plain_path_equals_compiled_path(tmp_path: Path) -> None:
    compiled = _run(tmp_path, EQUAL_SCRIPT, _env(tmp_path, "1"))
    plain = _run(tmp_path, EQUAL_SCRIPT, _env(tmp_path, "0"))
    assert compiled.keys() == plain.keys()
    for key in compiled:
        np.testing.assert_array_equal(np.asarray(compiled[key]), np.asarray(plain[key]), err_msg=key)


def test_numpy_earth_model_is_the_kernels_source() -> None:
    lat = np.linspace(-1.5, 1.5, 301)
    h = np.linspace(-100.0, 5000.0, 301)
    r_m, r_p = earth.radii(lat)
    g = earth.gravity(lat, h)
    for i in range(0, 301, 7):
        km, kp = kernels.radii(float(lat[i]))
        assert km == pytest.approx(r_m[i], rel=1e-15) and kp == pytest.approx(r_p[i], rel=1e-15)
        assert kernels.gravity(float(lat[i]), float(h[i])) == pytest.approx(g[i], rel=1e-15)


def test_public_kernel_module_lists_every_kernel_it_documents() -> None:
    doc = kernels.__doc__ or ""
    for name in kernels.__all__:
        assert f"``{name}" in doc, name
        assert callable(getattr(kernels, name)) or name == "CARRY_SIZE"


def test_kernels_pickle_by_reference() -> None:
    import pickle

    f = pickle.loads(pickle.dumps(kernels.quat_mul))
    assert f(1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5) == (0.5, 0.5, 0.5, 0.5)


def test_import_fusionkit_does_not_import_numba() -> None:
    code = "import sys, fusionkit, fusionkit.plugin, fusionkit.kernels, fusionkit.nav.earth; " + (
        "print('numba' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr
