"""The template third-party plugin (plugins/fusionkit-baro): installed through its own entry point,
meets fusionkit.testing's contracts, its config errors read like the core's, its demo config
validates, and its own test suite passes."""

from __future__ import annotations

import importlib.metadata as md
import subprocess
import sys
from pathlib import Path

import pytest

from fusionkit.config.loader import load_config
from fusionkit.errors import InputError
from fusionkit.manager import Registry, get_plugin_manager
from fusionkit.testing import check_plugin

ROOT = Path(__file__).resolve().parents[2]
TEMPLATE = ROOT / "plugins" / "fusionkit-baro"


@pytest.fixture
def baro():
    try:
        dist = md.distribution("fusionkit-baro")
    except md.PackageNotFoundError:
        pytest.skip("fusionkit-baro is not installed: .venv/bin/pip install -e plugins/fusionkit-baro")
    return dist


def test_the_template_is_a_separate_package():
    text = (TEMPLATE / "pyproject.toml").read_text()
    assert 'name = "fusionkit-baro"' in text
    assert '[project.entry-points.fusionkit]\nbaro = "fusionkit_baro.plugin"' in text
    assert "fusionkit" in text.split("dependencies", 1)[1].split("\n", 1)[0]
    assert (TEMPLATE / "README.md").is_file() and (TEMPLATE / "tests").is_dir()


def test_installed_template_is_found_through_its_entry_point(baro):
    import fusionkit_baro.plugin

    assert baro.version == "0.1.0"
    pm = get_plugin_manager()
    assert pm.get_plugin("baro") is fusionkit_baro.plugin
    registry = Registry(pm)
    assert str(registry.provider("aiding", "constant_height")) == "baro (fusionkit-baro 0.1.0)"
    assert str(registry.provider("damping", "constant_gain")) == "baro (fusionkit-baro 0.1.0)"
    specs = check_plugin(fusionkit_baro.plugin)
    assert {s.name for s in specs} == {"constant_height", "constant_gain", "barometer", "baro_csv"}


CONFIG = """\
inputs:
  simulate: {scenario: drive.yaml}
pipeline:
  damping:
    name: constant_gain
    params:
      k1_per_s: 20.5
  aiding:
    constant_height:
      params: {height_std_m: 0.5, modes: [PRED]}
"""


def test_template_params_are_validated_with_file_line_and_path(baro, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.yaml").write_text(CONFIG)
    with pytest.raises(InputError) as info:
        load_config("bad.yaml")
    assert str(info.value) == (
        "bad.yaml:7: pipeline.damping.params.k1_per_s: k1_per_s * dt = 20.5 at the 1 Hz update rate is "
        "unstable, expected k1_per_s < 0.5 (Table III's 20.5 reads 20.5e-3 1/s), found 20.5"
    )
    loaded = load_config("bad.yaml", ["pipeline.damping.params.k1_per_s=20.5e-3"])
    assert loaded.model.pipeline.damping.params.k1_per_s == 0.0205
    assert loaded.model.pipeline.aiding["constant_height"].params.modes == ("PRED",)
    with pytest.raises(InputError, match=r"^--set pipeline.aiding.constant_height.params.modes=\[FINE\]: "):
        load_config(
            "bad.yaml",
            ["pipeline.damping.params.k1_per_s=0.02", "pipeline.aiding.constant_height.params.modes=[FINE]"],
        )
    # blocking the template's plugin removes both components
    with pytest.raises(InputError, match=r"^bad.yaml:\d+: pipeline\."):
        load_config("bad.yaml", ["pipeline.damping.params.k1_per_s=0.02"], disable=["baro"])


def test_the_demo_config_validates(baro):
    demo = TEMPLATE / "configs" / "demo.yaml"
    parent = ROOT / "configs" / "paper_adaptive.yaml"
    assert demo.is_file()
    assert "extends: ../../../configs/paper_adaptive.yaml" in demo.read_text()
    assert parent.is_file()
    loaded = load_config(demo)
    assert loaded.model.pipeline.damping.name == "constant_gain"
    assert "constant_height" in loaded.model.pipeline.aiding


def test_the_demo_flattens_every_hill_of_its_scenario(baro):
    """constant_height assumes flat ground; the demo takes the pitch out of the paper drive by index,
    so a changed scenario must fail here rather than silently leave a hill in."""
    import yaml

    demo = yaml.safe_load((TEMPLATE / "configs" / "demo.yaml").read_text())
    scenario_file = ROOT / "configs" / "scenarios" / "paper_drive.yaml"
    assert scenario_file.is_file()
    segments = yaml.safe_load(scenario_file.read_text())["segments"]
    pitched = {i for i, seg in enumerate(segments) if seg.get("pitch_rate_dps", 0) != 0}
    flattened = set()
    for pair in demo["inputs"]["simulate"]["set"]:
        path, value = pair.split("=")
        _, index, key = path.split(".")
        assert key == "pitch_rate_dps" and float(value) == 0.0, pair
        flattened.add(int(index))
    assert flattened == pitched


def test_the_templates_own_tests_pass(baro):
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(TEMPLATE)],
        capture_output=True,
        text=True,
        cwd=str(TEMPLATE),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert " passed" in proc.stdout and "failed" not in proc.stdout
