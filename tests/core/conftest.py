"""Fixtures of the core tests: a deterministic installed plugin set, caches cleared per test."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from fusionkit import manager
from fusionkit.testing import fk_registry, install_plugins  # noqa: F401 - fixture

HERE = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def _fresh_caches():
    """The registry cache (lru_cache per block-list) and the config-model cache start empty."""
    manager._cached_registry.cache_clear()
    yield
    manager._cached_registry.cache_clear()


@pytest.fixture
def fakes(monkeypatch):
    """Install the fake plugins of ``fk_core_fakes`` as the plugin set the config layer and CLI see."""
    import fk_core_fakes

    install_plugins(fk_core_fakes.PLUGINS, monkeypatch.setattr)
    return fk_core_fakes


@pytest.fixture
def write(tmp_path, monkeypatch):
    """``write("name.yaml", text)`` -> Path; the working directory is tmp_path, so messages name
    files relative to it (``bad.yaml:4: ...``)."""
    monkeypatch.chdir(tmp_path)

    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
        return path

    return _write
