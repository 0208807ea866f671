"""Entry-point loading through a fake installed distribution: discovery, duplicate detection naming
both providers, failing entry points naming their distribution, and the block-list everywhere."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from fk_plugin_fakes import plugin_source

from fusionkit.cli.main import main
from fusionkit.config.loader import load_config
from fusionkit.errors import PluginError
from fusionkit.manager import Provider, Registry, get_plugin_manager, get_registry


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _add_fake(site):
    """fakedist 1.0: plugin 'fake' with the damping component fake_gain."""
    site.add(
        "fakedist",
        "1.0",
        {"fake": "fakedist_plugin"},
        {"fakedist_plugin": plugin_source(("damping", "fake_gain"))},
    )


def _add_broken(site):
    """fakebroken 0.3: plugin 'broken', whose module fails to import."""
    site.add(
        "fakebroken",
        "0.3",
        {"broken": "fakebroken_plugin"},
        {"fakebroken_plugin": "raise ImportError('needs libbaro')\n"},
    )


def test_entry_points_are_discovered_without_plugins_argument(site):
    site.add(
        "fakedist",
        "1.0",
        {"fake": "fakedist_plugin"},
        {"fakedist_plugin": plugin_source(("damping", "fake_gain"), ("aiding", "fake_baro"))},
    )
    pm = get_plugin_manager()
    assert pm.get_plugin("fake") is sys.modules["fakedist_plugin"]
    registry = Registry(pm)
    assert "fake_gain" in registry.names("damping") and "fake_baro" in registry.names("aiding")
    assert registry.provider("damping", "fake_gain") == Provider("fake", "fakedist", "1.0")
    assert (
        registry.build("damping", "fake_gain", registry.get("damping", "fake_gain").params(), None).k1 == 0.1
    )


def test_the_cli_lists_the_fake_distribution(site, capsys):
    _add_fake(site)
    code, out, _ = _cli(capsys, "plugins", "--json")
    assert code == 0
    rows = [r for r in json.loads(out)["components"] if r["name"] == "fake_gain"]
    assert rows == [
        {
            "slot": "damping",
            "name": "fake_gain",
            "plugin": "fake",
            "distribution": "fakedist",
            "version": "1.0",
            "summary": "fake damping fake_gain",
        }
    ]
    code, out, _ = _cli(capsys, "plugins")
    assert any(line.split()[:3] == ["fake_gain", "fakedist", "1.0"] for line in out.splitlines())


def test_a_config_can_use_the_fake_plugin(site, tmp_path):
    _add_fake(site)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "inputs:\n  simulate: {scenario: s.yaml}\npipeline:\n  damping:\n    name: fake_gain\n"
        "    params: {gain_per_s: 0.3}\n"
    )
    loaded = load_config(cfg)
    assert loaded.model.pipeline.damping.params.gain_per_s == 0.3
    assert loaded.registry.provider("damping", "fake_gain").dist == "fakedist"


def test_duplicate_component_names_both_providers(site, capsys):
    site.add(
        "fakedist-a", "1.0", {"fake_a": "fake_a_plugin"}, {"fake_a_plugin": plugin_source(("damping", "dup"))}
    )
    site.add(
        "fakedist-b", "2.0", {"fake_b": "fake_b_plugin"}, {"fake_b_plugin": plugin_source(("damping", "dup"))}
    )
    message = (
        "damping component 'dup' is provided twice: by fake_a (fakedist-a 1.0) and by fake_b (fakedist-b 2.0)"
    )
    with pytest.raises(PluginError) as info:
        Registry(get_plugin_manager())
    assert str(info.value) == message
    code, out, err = _cli(capsys, "plugins")
    assert (code, out, err) == (2, "", message + "\n")
    # blocking either provider resolves it
    assert get_registry(disable=["fake_b"]).provider("damping", "dup").dist == "fakedist-a"
    assert get_registry(disable=["no:fake_a"]).provider("damping", "dup").dist == "fakedist-b"


def test_duplicate_of_an_installed_component_names_the_other_distribution(site):
    registry = Registry(get_plugin_manager())
    assert registry.names("aiding"), "the builtin aiding sources are installed"
    name = registry.names("aiding")[0]
    other = registry.provider("aiding", name)
    site.add(
        "fakedist",
        "1.0",
        {"zz_fake": "fakedist_plugin"},
        {"fakedist_plugin": plugin_source(("aiding", name))},
    )
    with pytest.raises(PluginError) as info:
        Registry(get_plugin_manager())
    assert (
        str(info.value)
        == f"aiding component {name!r} is provided twice: by {other} and by zz_fake (fakedist 1.0)"
    )


def test_duplicate_plugin_names_across_distributions(site):
    site.add(
        "fakedist-a", "1.0", {"fake": "fake_a_plugin"}, {"fake_a_plugin": plugin_source(("damping", "a"))}
    )
    site.add(
        "fakedist-b", "2.0", {"fake": "fake_b_plugin"}, {"fake_b_plugin": plugin_source(("damping", "b"))}
    )
    with pytest.raises(PluginError) as info:
        get_plugin_manager()
    msg = str(info.value)
    assert msg.startswith("plugin name 'fake' is registered twice: by fakedist-")
    assert "fakedist-a 1.0" in msg and "fakedist-b 2.0" in msg


def test_a_failing_entry_point_names_its_distribution_and_version(site, capsys, tmp_path):
    site.add(
        "fakebroken",
        "0.3",
        {"broken": "fakebroken_plugin"},
        {"fakebroken_plugin": "raise ImportError('needs libbaro >= 2')\n"},
    )
    message = (
        "plugin 'broken' (fakebroken_plugin) from distribution fakebroken 0.3 failed to load: "
        "ImportError: needs libbaro >= 2"
    )
    with pytest.raises(PluginError) as info:
        get_plugin_manager()
    assert str(info.value) == message
    code, out, err = _cli(capsys, "plugins")
    assert (code, err) == (2, message + "\n")
    assert "Traceback" not in err


def test_a_missing_module_and_a_failing_hook_are_reported(site):
    site.add("fakemissing", "0.1", {"missing": "no_such_module_xyz"}, {})
    with pytest.raises(PluginError) as info:
        get_plugin_manager()
    assert str(info.value) == (
        "plugin 'missing' (no_such_module_xyz) from distribution fakemissing 0.1 failed to load: "
        "ModuleNotFoundError: No module named 'no_such_module_xyz'"
    )


def test_a_hook_that_raises_names_the_provider(site):
    site.add(
        "fakeraise",
        "0.2",
        {"raiser": "fakeraise_plugin"},
        {
            "fakeraise_plugin": """
        from fusionkit.plugin import hookimpl
        @hookimpl
        def fusionkit_register_components():
            raise ValueError("bad table")
        """
        },
    )
    with pytest.raises(PluginError) as info:
        Registry(get_plugin_manager())
    assert str(info.value) == (
        "plugin raiser (fakeraise 0.2): fusionkit_register_components failed: ValueError: bad table"
    )


def test_hook_signature_mistakes_name_the_distribution(site):
    site.add(
        "fakesig",
        "0.4",
        {"sig": "fakesig_plugin"},
        {
            "fakesig_plugin": """
        from fusionkit.plugin import hookimpl
        @hookimpl
        def fusionkit_register_components(config):
            return []
        """
        },
    )
    with pytest.raises(PluginError) as info:
        get_plugin_manager()
    msg = str(info.value)
    assert msg.startswith("plugin sig (fakesig 0.4): ") and "\n" not in msg
    assert "{'config'} are declared in the hookimpl but can not be found in the hookspec" in msg


def test_a_misspelt_hook_name_is_reported_with_the_valid_ones(site):
    site.add(
        "fakespell",
        "0.5",
        {"spell": "fakespell_plugin"},
        {
            "fakespell_plugin": """
        from fusionkit.plugin import hookimpl
        @hookimpl
        def fusionkit_register_component():
            return []
        """
        },
    )
    with pytest.raises(PluginError) as info:
        get_plugin_manager()
    assert str(info.value).startswith(
        "plugin spell (fakespell 0.5): unknown hook 'fusionkit_register_component', "
        "expected one of fusionkit_register_components, "
    )


def test_a_hook_returning_a_single_record_instead_of_a_list(site):
    site.add(
        "fakeone",
        "0.6",
        {"one": "fakeone_plugin"},
        {
            "fakeone_plugin": """
        from fusionkit.plugin import ComponentSpec, Params, hookimpl
        @hookimpl
        def fusionkit_register_components():
            return ComponentSpec("damping", "x", Params, dict, "x")
        """
        },
    )
    with pytest.raises(PluginError) as info:
        Registry(get_plugin_manager())
    assert str(info.value) == (
        "plugin one (fakeone 0.6): fusionkit_register_components returned ComponentSpec, "
        "expected a list of ComponentSpec"
    )


# --- the block-list ----------------------------------------------------------------------------------
def test_disable_skips_loading_entirely(site):
    _add_broken(site)
    _add_fake(site)
    pm = get_plugin_manager(disable=["broken", "fake"])
    assert pm.get_plugin("broken") is None and pm.get_plugin("fake") is None
    assert "fakedist_plugin" not in sys.modules and "fakebroken_plugin" not in sys.modules  # never imported
    pm = get_plugin_manager(disable=["no:broken"])
    assert pm.get_plugin("fake") is sys.modules["fakedist_plugin"]


def test_registry_cache_is_per_block_list(site):
    _add_fake(site)
    assert get_registry(disable=["fake"]) is get_registry(disable=["no:fake", " fake "])
    assert get_registry() is not get_registry(disable=["fake"])
    assert "fake_gain" in get_registry().names("damping")
    assert "fake_gain" not in get_registry(disable=["fake"]).names("damping")


@pytest.mark.parametrize("flags", [["--disable", "broken"], ["-p", "no:broken"]])
def test_cli_block_list_flags(site, capsys, flags):
    _add_broken(site)
    _add_fake(site)
    assert _cli(capsys, "plugins", "--json")[0] == 2
    code, out, err = _cli(capsys, "plugins", "--json", *flags)
    assert (code, err) == (0, "")
    assert "fake_gain" in {r["name"] for r in json.loads(out)["components"]}
    code, out, _ = _cli(capsys, "plugins", "--json", *flags, "--disable", "fake")
    assert "fake_gain" not in {r["name"] for r in json.loads(out)["components"]}


def test_config_block_list(site, tmp_path, monkeypatch, capsys):
    _add_broken(site)
    _add_fake(site)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.yaml").write_text(
        "inputs:\n  simulate: {scenario: s.yaml}\npipeline:\n  damping: {name: fake_gain}\n"
        "plugins:\n  disable: [broken]\n"
    )
    # validate checks the files a run would read: the scenario must exist (and be valid)
    scenario = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "paper_drive.yaml"
    (tmp_path / "s.yaml").write_text(scenario.read_text())
    code, out, err = _cli(capsys, "validate", "c.yaml")
    assert (code, out, err) == (0, "ok (run config)\n", "")
    code, out, err = _cli(capsys, "validate", "c.yaml", "--disable", "fake")
    assert code == 2 and err.startswith("c.yaml:4: pipeline.damping") and err.count("\n") == 1
    code, _, err = _cli(capsys, "validate", "c.yaml", "--set", "plugins.disable=[]")
    assert code == 2 and "from distribution fakebroken 0.3 failed to load" in err
