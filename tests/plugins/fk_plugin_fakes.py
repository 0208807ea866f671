"""Fake installed distributions for the plugin-loading tests (what pip leaves behind, without pip)."""

from __future__ import annotations

import textwrap
from pathlib import Path


class FakeSite:
    """A directory on sys.path holding fake installed distributions (``NAME-VERSION.dist-info`` with
    ``METADATA`` and ``entry_points.txt``) and their modules: what pip leaves behind, without pip."""

    def __init__(self, root: Path):
        self.root = root
        self.modules: list[str] = []

    def add(self, dist: str, version: str, entry_points: dict[str, str], modules: dict[str, str]) -> Path:
        info = self.root / f"{dist.replace('-', '_')}-{version}.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\nSummary: a fake fusionkit plugin\n",
            encoding="utf-8",
        )
        lines = ["[fusionkit]"] + [f"{name} = {target}" for name, target in entry_points.items()]
        (info / "entry_points.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
        for module, source in modules.items():
            (self.root / f"{module}.py").write_text(textwrap.dedent(source), encoding="utf-8")
            self.modules.append(module)
        return info


def plugin_source(*components: tuple[str, str], extra: str = "") -> str:
    """Source of a plugin module registering ``(slot, name)`` components (params with one field)."""
    specs = ",\n        ".join(
        f"ComponentSpec({slot!r}, {name!r}, P, make_{slot}, 'fake {slot} {name}')"
        for slot, name in components
    )
    return f"""
from pydantic import Field
from fusionkit.plugin import AidingSource, ComponentSpec, DampingPolicy, Params, hookimpl

class P(Params):
    gain_per_s: float = Field(0.1, ge=0)

class Damp(DampingPolicy):
    def __init__(self, params, ctx):
        self.k1 = params.gain_per_s
    def gains(self, info):
        return self.k1, 0.0

class Src(AidingSource):
    def __init__(self, params, ctx):
        pass
    def measure(self, k, nav, model, ctx):
        return None

def make_damping(params, ctx):
    return Damp(params, ctx)

def make_aiding(params, ctx):
    return Src(params, ctx)
{extra}
@hookimpl
def fusionkit_register_components():
    return [
        {specs}
    ]
"""
