"""The engine: assembly, inputs, the navigator and the run (``fusionkit run``).

The names below are importable from here (lazily, so that ``import fusionkit.engine.X``
stays light); the old ``fusionkit.pipeline`` is an alias of this package.
"""

from __future__ import annotations

import importlib
from typing import Any

_PUBLIC = {
    "MODES": "fusionkit.engine.pipeline",
    "Assembled": "fusionkit.engine.pipeline",
    "assemble": "fusionkit.engine.pipeline",
    "load_inputs": "fusionkit.engine.pipeline",
    "Navigator": "fusionkit.engine.pipeline",
    "run_config": "fusionkit.engine.pipeline",
    "run_data": "fusionkit.engine.pipeline",
    "run_loaded": "fusionkit.engine.pipeline",
    "summary_lines": "fusionkit.engine.pipeline",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'fusionkit.engine' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
