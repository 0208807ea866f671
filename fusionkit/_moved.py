"""Old module paths of fusionkit 0.1 (a flat package) keep importing, with a deprecation warning.

``import fusionkit.earth`` gives the module :mod:`fusionkit.nav.earth` itself (one module
object, so state and monkeypatching are shared) and warns once with the new path.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from collections.abc import Sequence
from types import ModuleType

#: old dotted name -> new dotted name
MOVED: dict[str, str] = {
    "fusionkit.earth": "fusionkit.nav.earth",
    "fusionkit.attitude": "fusionkit.nav.attitude",
    "fusionkit.strapdown": "fusionkit.nav.strapdown",
    "fusionkit.errormodel": "fusionkit.nav.errormodel",
    "fusionkit.kalman": "fusionkit.nav.kalman",
    "fusionkit.damping": "fusionkit.nav.damping",
    "fusionkit.sensors": "fusionkit.nav.sensors",
    "fusionkit.csvio": "fusionkit.io.csvio",
    "fusionkit.textout": "fusionkit.io.textout",
    "fusionkit.timescale": "fusionkit.io.timescale",
    "fusionkit.yamlio": "fusionkit.config.yamlio",
    "fusionkit.trajectory": "fusionkit.sim.trajectory",
    "fusionkit.simulate": "fusionkit.sim.simulate",
    "fusionkit.pipeline": "fusionkit.engine",
    "fusionkit.metrics": "fusionkit.eval.metrics",
    "fusionkit.protocols": "fusionkit.eval.protocols",
    "fusionkit.allan": "fusionkit.eval.allan",
    "fusionkit.ablate": "fusionkit.study.ablate",
    "fusionkit.report": "fusionkit.study.report",
    "fusionkit.bench": "fusionkit.study.bench",
    "fusionkit.benchcli": "fusionkit.cli.bench",
}


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(
        self, fullname: str, path: Sequence[str] | None = None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        new = MOVED[spec.name]
        warnings.warn(
            f"{spec.name} has moved to {new}; the old name will be removed in fusionkit 0.3",
            DeprecationWarning,
            stacklevel=2,
        )
        module = importlib.import_module(new)
        sys.modules[spec.name] = module
        return module

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module is the new one, already imported."""


def install() -> None:
    """Put the alias finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.append(_Alias())
