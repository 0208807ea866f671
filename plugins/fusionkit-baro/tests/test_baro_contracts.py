"""fusionkit's contract checks on both components, and loading through the entry point."""

from __future__ import annotations

import importlib.metadata as md

import pytest
from fusionkit.testing import (
    aiding_context,
    check_aiding_source,
    check_component_spec,
    check_damping_policy,
    check_plugin,
)

import fusionkit_baro.plugin


def test_every_record_meets_the_component_contract(fk_build_context):
    specs = check_plugin(fusionkit_baro.plugin, fk_build_context)
    assert sorted((s.slot, s.name) for s in specs) == [
        ("aiding", "barometer"),
        ("aiding", "constant_height"),
        ("damping", "constant_gain"),
        ("reader", "baro_csv"),
    ]


def test_constant_height_measurement_is_well_shaped(
    fk_registry, fk_build_context, fk_error_model, fk_nav_state
):
    registry = fk_registry(plugins=[fusionkit_baro.plugin])
    spec = registry.get("aiding", "constant_height")
    src = check_component_spec(spec, fk_build_context)
    src.bind(None)
    for mode in ("NAV", "PRED"):
        meas = check_aiding_source(src, fk_error_model, fk_nav_state, aiding_context(fk_nav_state, mode))
        assert meas is not None and meas.z.shape == (1,)
    assert (
        check_aiding_source(src, fk_error_model, fk_nav_state, aiding_context(fk_nav_state, "FINE")) is None
    )


def test_constant_gain_meets_the_damping_contract(fk_registry, fk_build_context, fk_epoch_infos):
    registry = fk_registry(plugins=[fusionkit_baro.plugin])
    policy = check_component_spec(registry.get("damping", "constant_gain"), fk_build_context)
    gains = check_damping_policy(policy, fk_epoch_infos)
    assert set(gains) == {(0.0205, 12.35e-6)}


def test_the_entry_point_names_this_distribution():
    try:
        dist = md.distribution("fusionkit-baro")
    except md.PackageNotFoundError:
        pytest.skip("fusionkit-baro is not installed (pip install -e plugins/fusionkit-baro)")
    eps = [ep for ep in dist.entry_points if ep.group == "fusionkit"]
    assert [(ep.name, ep.value) for ep in eps] == [("baro", "fusionkit_baro.plugin")]
    assert eps[0].load() is fusionkit_baro.plugin


def test_installed_registry_lists_both_components(fk_registry):
    try:
        md.distribution("fusionkit-baro")
    except md.PackageNotFoundError:
        pytest.skip("fusionkit-baro is not installed (pip install -e plugins/fusionkit-baro)")
    registry = fk_registry()  # the installed entry points
    assert registry.provider("aiding", "constant_height").dist == "fusionkit-baro"
    assert registry.provider("damping", "constant_gain").version == "0.1.0"
    blocked = fk_registry(disable=["baro"])
    assert "constant_height" not in blocked.names("aiding")
