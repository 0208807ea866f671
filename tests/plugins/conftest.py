"""Fixtures of the plugin-loading tests: fake installed distributions on sys.path."""

from __future__ import annotations

import sys

import pytest
from fk_plugin_fakes import FakeSite

from fusionkit import manager
from fusionkit.testing import (  # noqa: F401 - fixtures are found by name
    fk_build_context,
    fk_epoch_infos,
    fk_error_model,
    fk_nav_state,
    fk_noise,
    fk_registry,
)


@pytest.fixture(autouse=True)
def _fresh_caches():
    manager._cached_registry.cache_clear()
    yield
    manager._cached_registry.cache_clear()


@pytest.fixture
def site(tmp_path, monkeypatch):
    """A :class:`FakeSite` at ``tmp_path/site``, first on sys.path; its modules are forgotten after."""
    root = tmp_path / "site"
    root.mkdir()
    monkeypatch.syspath_prepend(str(root))
    fake = FakeSite(root)
    yield fake
    for module in fake.modules:
        sys.modules.pop(module, None)
