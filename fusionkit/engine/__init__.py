"""The engine: assembly, inputs, the navigator and the run (``fusionkit run``).

The names below are importable from here (lazily, so that ``import fusionkit.engine.X``
stays light); the old ``fusionkit.pipeline`` is an alias of this package.
"""

from __future__ import annotations

import importlib
from typing import Any

_PUBLIC = {
    "MODES": "fusionkit.engine.regimes",
    "Assembled": "fusionkit.engine.assembly",
    "assemble": "fusionkit.engine.assembly",
    "Inputs": "fusionkit.engine.inputs",
    "load_inputs": "fusionkit.engine.inputs",
    "Navigator": "fusionkit.engine.navigator",
    "run_config": "fusionkit.engine.run",
    "run_data": "fusionkit.engine.run",
    "run_loaded": "fusionkit.engine.run",
    "summary_lines": "fusionkit.engine.run",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'fusionkit.engine' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
