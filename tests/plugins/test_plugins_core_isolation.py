"""The core (``fusionkit``) never imports the builtins (``fusionkit_builtins``): at run time, in the
source, and by the import-linter contract in pyproject.toml."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "fusionkit"
FORBIDDEN = "fusionkit_builtins"


def _core_modules() -> list[str]:
    names = []
    for path in sorted(CORE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names.append(".".join(parts))
    return names


def test_the_core_has_modules_to_check():
    mods = _core_modules()
    expected = {"fusionkit", "fusionkit.cli.main", "fusionkit.config.loader", "fusionkit.manager"}
    expected.add("fusionkit.plugin")
    assert expected <= set(mods)


def test_importing_every_core_module_loads_no_builtin():
    """A fresh interpreter imports every module under fusionkit/ and then finds no fusionkit_builtins
    module loaded (nor any plugin distribution's: nothing is loaded at import time)."""
    code = (
        "import importlib, sys\n"
        f"mods = {_core_modules()!r}\n"
        "for m in mods:\n"
        "    importlib.import_module(m)\n"
        f"bad = sorted(m for m in sys.modules if m == {FORBIDDEN!r} or m.startswith({FORBIDDEN + '.'!r}))\n"
        "assert not bad, bad\n"
        "assert 'fusionkit_baro' not in sys.modules\n"
        "print(len(mods))\n"
    )
    env = {**os.environ, "PYTHONWARNINGS": "error::DeprecationWarning:fusionkit"}
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=str(ROOT / "tests"),
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout.strip()) == len(_core_modules())


def _imported_names(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Call):  # importlib.import_module("...") / __import__("...")
            fn = node.func
            name = fn.attr if isinstance(fn, ast.Attribute) else fn.id if isinstance(fn, ast.Name) else ""
            if (
                name in ("import_module", "__import__")
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                out.append((node.lineno, str(node.args[0].value)))
    return out


def test_no_core_source_file_names_the_builtins_in_an_import():
    offenders = []
    checked = 0
    for path in sorted(CORE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        checked += 1
        for line, name in _imported_names(tree):
            if name == FORBIDDEN or name.startswith(FORBIDDEN + "."):
                offenders.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert checked == len(_core_modules())
    assert offenders == []


def test_the_static_check_would_catch_an_import():
    src = (
        "import os\nfrom fusionkit_builtins.aiding import Gps\n"
        "importlib.import_module('fusionkit_builtins')\n"
    )
    assert [n for _, n in _imported_names(ast.parse(src))] == [
        "os",
        "fusionkit_builtins.aiding",
        "fusionkit_builtins",
    ]


def test_import_linter_contract():
    exe = ROOT / ".venv" / "bin" / "lint-imports"
    if not exe.exists():
        pytest.skip("import-linter is not installed in .venv (extra: dev)")
    proc = subprocess.run([str(exe)], capture_output=True, text=True, cwd=str(ROOT), timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "The core never imports the builtin plugins KEPT" in proc.stdout
    assert "Builtin plugins use only the plugin API" in proc.stdout


PLUGIN_SOURCES = [
    ROOT / "plugins" / "fusionkit_builtins",
    ROOT / "plugins" / "fusionkit-baro" / "fusionkit_baro",
]


def _private_fusionkit_imports(tree: ast.AST) -> list[tuple[int, str]]:
    """``from fusionkit.x import _name`` and ``import fusionkit._x``: what a plugin must not use."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "fusionkit":
            if any(part.startswith("_") for part in node.module.split(".")):
                found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names if a.name.startswith("_")]
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "fusionkit" and any(p.startswith("_") for p in parts):
                    found.append((node.lineno, a.name))
    return found


def test_plugins_import_no_private_fusionkit_name():
    """The builtins and the template are plugins like a third party's: no fusionkit._jit, no _names."""
    offenders, checked = [], 0
    for root in PLUGIN_SOURCES:
        for path in sorted(root.rglob("*.py")):
            checked += 1
            for line, name in _private_fusionkit_imports(ast.parse(path.read_text(encoding="utf-8"))):
                offenders.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert checked > 15
    assert offenders == []


def test_the_private_import_scan_would_catch_one():
    src = (
        "from fusionkit._jit import strapdown\n"
        "from fusionkit.nav.errormodel import _nav\n"
        "import fusionkit._jit.kalman\n"
    )
    assert [n for _, n in _private_fusionkit_imports(ast.parse(src))] == [
        "fusionkit._jit",
        "fusionkit.nav.errormodel._nav",
        "fusionkit._jit.kalman",
    ]
