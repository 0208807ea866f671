"""Fixtures of the simulator tests (helpers live in fk_sim_helpers, a unique module name)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fk_sim_helpers import SCENARIOS, make_scenario  # noqa: F401 - re-exported for fixtures

from fusionkit.sim.trajectory import Scenario, load_scenario


@pytest.fixture(scope="session")
def paper_path() -> Path:
    return SCENARIOS / "paper_drive.yaml"


@pytest.fixture(scope="session")
def paper_scenario(paper_path: Path) -> Scenario:

    return load_scenario(paper_path)
