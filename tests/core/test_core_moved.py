"""The flat module paths of fusionkit 0.1 keep working, with a deprecation warning."""

import importlib
import sys

import pytest

from fusionkit._moved import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_module_path_is_the_new_module_and_warns(old):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} has moved to {MOVED[old]}"):
        module = importlib.import_module(old)
    assert module is importlib.import_module(MOVED[old])
    sys.modules.pop(old, None)


def test_old_attribute_access_through_the_alias():
    import fusionkit

    sys.modules.pop("fusionkit.earth", None)
    vars(fusionkit).pop("earth", None)
    with pytest.warns(DeprecationWarning):
        from fusionkit import earth  # noqa: F401 - the old spelling of a plugin's import
    from fusionkit.nav.earth import radii

    assert earth.radii is radii
    sys.modules.pop("fusionkit.earth", None)


def test_pipeline_alias_exposes_the_run_functions():
    sys.modules.pop("fusionkit.pipeline", None)
    with pytest.warns(DeprecationWarning):
        pipeline = importlib.import_module("fusionkit.pipeline")
    from fusionkit.engine.run import run_config

    assert pipeline.run_config is run_config
    sys.modules.pop("fusionkit.pipeline", None)
