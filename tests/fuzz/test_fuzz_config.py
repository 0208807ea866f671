"""The config loader against mutated shipped configs and random ``--set`` overrides.

The property: :func:`~fusionkit.config.loader.load_config` either returns a validated config or
raises :class:`~fusionkit.errors.InputError` whose every line names where the problem is: the
file (``FILE:LINE: ...`` or ``FILE: ...``) or the ``--set`` argument. Never another exception.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionkit.config.loader import load_config
from fusionkit.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = [
    ROOT / "configs/paper_adaptive.yaml",
    ROOT / "configs/real/drive_0708.yaml",
    ROOT / "configs/real/drive_0708_30s.yaml",
]
KEYS = [
    "seed",
    "outages",
    "outages.0",
    "outages.0.1",
    "filter.gate_probability",
    "filter.min_sats",
    "filter.feedback",
    "inputs.imu.path",
    "inputs.imu.format",
    "inputs.imu.time_offset_s",
    "inputs.imu.mounting_rpy_deg",
    "inputs.gps.lever_arm_m",
    "inputs.simulate",
    "inputs.simulate.seed",
    "sensors.imu.arw_deg_per_sqrt_h",
    "sensors.imu.acc_bias_mg",
    "sensors.gps.pos_std_m",
    "pipeline.damping.name",
    "pipeline.damping.params.nominal_k1_per_s",
    "pipeline.aiding.gps",
    "pipeline.aiding.gps.params.std_scale",
    "pipeline.aiding.odometer",
    "pipeline.alignment.params.heading",
    "pipeline.alignment.params.coarse_s",
    "outage_protocol",
    "outage_protocol.length_s",
    "output.rate_hz",
    "pipeline.aiding[0]",
    "inputs.imu.path.x",
    "plugins.disable",
]
VALUES = st.one_of(
    st.sampled_from(
        [
            "",
            "null",
            "-1",
            "0",
            "1e308",
            ".nan",
            ".inf",
            "[]",
            "{}",
            "[1, 2]",
            "[[3, 1]]",
            "x",
            "'5'",
            "true",
            "fixed",
            "{name: fixed}",
            "[1e999]",
            "2.5e-3",
            "{a: [b",
        ]
    ),
    st.text(max_size=12),
    st.floats(allow_nan=True).map(repr),
)


def check_load(path: Path, sets: list[str]) -> str:
    try:
        load_config(path, sets)
    except InputError as exc:
        lines = str(exc).splitlines()
        assert lines, "an empty message"
        for line in lines:
            assert (
                line.startswith((str(path), path.name, "--set ")) or str(path.name) in line.split(":")[0]
            ), line
        return "error"
    return "ok"


FEW = settings(max_examples=max(3, settings().max_examples // 5))  # a load takes ~0.3 s


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
@FEW
@given(sets=st.lists(st.tuples(st.sampled_from(KEYS), VALUES).map(lambda kv: f"{kv[0]}={kv[1]}"), max_size=3))
def test_random_overrides_are_applied_or_refused_naming_the_argument(config: Path, sets: list[str]) -> None:
    check_load(config, sets)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A scratch copy of ``configs/`` beside a link to ``data/``: a mutated config is written next
    to its original's copy, so its relative paths (extends, data files) resolve as for the
    original, and nothing is ever written into the source tree."""
    root = tmp_path_factory.mktemp("tree")
    shutil.copytree(ROOT / "configs", root / "configs")
    (root / "data").symlink_to(ROOT / "data", target_is_directory=True)
    return root


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
@FEW
@given(data=st.data())
def test_mutated_configs_are_loaded_or_refused_naming_the_line(config: Path, tree: Path, data) -> None:
    text = config.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    op = data.draw(st.sampled_from(["truncate", "flip", "drop_line", "indent", "dup_line", "value"]))
    if op == "truncate":
        text = text[: data.draw(st.integers(0, len(text)))]
    elif op == "flip":
        chars = list(text)
        for _ in range(data.draw(st.integers(1, 5))):
            chars[data.draw(st.integers(0, len(chars) - 1))] = data.draw(st.characters(max_codepoint=0x2FF))
        text = "".join(chars)
    else:
        i = data.draw(st.integers(0, len(lines) - 1))
        if op == "drop_line":
            del lines[i]
        elif op == "indent":
            lines[i] = " " * data.draw(st.integers(1, 3)) + lines[i]
        elif op == "dup_line":
            lines.insert(i, lines[i])
        elif ":" in lines[i]:
            key = lines[i].split(":", 1)[0]
            lines[i] = f"{key}: {data.draw(VALUES)}\n"
        text = "".join(lines)
    # the copy's folder: relative paths (extends, data files) resolve as for the original
    with tempfile.NamedTemporaryFile(
        "w", suffix=".yaml", dir=tree / config.parent.relative_to(ROOT), delete=False, encoding="utf-8"
    ) as fh:
        fh.write(text)
    path = Path(fh.name)
    try:
        check_load(path, [])
    finally:
        path.unlink()


def test_a_list_in_plugins_disable_is_a_config_error_not_a_crash() -> None:
    """Found: ``--set plugins.disable=[[3, 1]]`` crashed the registry (AttributeError, exit 1)."""
    with pytest.raises(InputError) as info:
        load_config(CONFIGS[0], ["plugins.disable=[[3, 1]]"])
    assert str(info.value) == (
        "--set plugins.disable=[[3, 1]]: plugins.disable[0]: input should be a valid string, found [3, 1]"
    )


def test_a_control_character_is_one_line_at_its_line(tmp_path: Path) -> None:
    """Found: a control byte gave PyYAML's two-line reader error (no FILE:LINE of its own)."""
    path = tmp_path / "c.yaml"
    path.write_text("seed: 1\ninputs:\n  imu: {path: a\x1f.csv}\n")
    with pytest.raises(InputError) as info:
        load_config(path)
    assert (
        str(info.value)
        == f"{path}:3: bad YAML: unacceptable character #x001f (special characters are not allowed)"
    )
