"""Fixtures of the navigator tests: shared runs of the paper drive (each run once per session).

Puts this folder on ``sys.path`` for ``fk_pipeline_helpers``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from fk_pipeline_helpers import PAPER, RATE  # noqa: E402


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``fusionkit run configs/paper_adaptive.yaml`` (seed 1) through the CLI entry point."""
    from fusionkit.cli.main import main

    out = tmp_path_factory.mktemp("paper_adaptive")
    assert main(["run", str(PAPER), "--out", str(out), "--set", RATE]) == 0
    return out


@pytest.fixture(scope="session")
def undamped_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``configs/undamped.yaml`` on the same data (seed 1)."""
    from fk_pipeline_helpers import CONFIGS, run

    out = tmp_path_factory.mktemp("undamped")
    run(CONFIGS / "undamped.yaml", out, RATE)
    return out
