"""Shared fixtures of the simulator tests: scenarios built in code, the paper drive."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fusionkit.sim.trajectory import Scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "configs" / "scenarios"


def make_scenario(segments: list[dict[str, Any]], **kw: Any) -> Scenario:
    """A scenario at 45 N with the given segments (and top-level fields)."""
    data: dict[str, Any] = {
        "start": {"lat_deg": 45.0, "lon_deg": 10.0, "h_m": 100.0},
        "segments": segments,
    }
    data.update(kw)
    return Scenario.model_validate(data)


