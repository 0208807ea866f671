"""JSON output shared by the run directory and the ablation engine."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["jsonable"]


def jsonable(obj: Any) -> Any:
    """Plain JSON data: numpy scalars/arrays to Python, NaN/inf to None, tuples to lists.

    Strict JSON has no NaN; a missing figure (an empty outage window, say) is ``null``.
    """
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return jsonable(tolist())
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)
