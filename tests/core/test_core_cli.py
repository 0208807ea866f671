"""The ``fusionkit`` command: exit codes (0 ok, 1 unexpected, 2 bad input), messages on stderr,
``--version``, ``plugins [--json]``, ``schema``, ``validate`` (fusionkit.cli.main.main with capsys)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import fusionkit
import fusionkit.cli.main
from fusionkit.cli.main import main

ROOT = Path(__file__).resolve().parents[2]

GOOD = "inputs:\n  imu: {path: imu.csv}\npipeline:\n  damping: {name: fixed}\n"
BAD = (
    "inputs:\n  imu: {path: imu.csv}\npipeline:\n  damping:\n    name: fixed\n    params: {k1_per_s: fast}\n"
)
BAD_MESSAGE = (
    "bad.yaml:6: pipeline.damping.params.k1_per_s: input should be a valid number, "
    "unable to parse string as a number, found 'fast'"
)


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_version(capsys):
    try:
        code = main(["--version"])
    except SystemExit as exc:  # argparse's version action exits
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 0
    assert out.strip() == f"fusionkit {fusionkit.__version__}"


def test_version_is_the_one_of_pyproject_and_of_the_installed_metadata():
    """One version: pyproject.toml's, the installed distribution's and ``fusionkit.__version__``
    (a release that bumps one of them and forgets another fails here)."""
    import importlib.metadata
    import re
    import tomllib

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
    assert re.fullmatch(r"\d+\.\d+\.\d+(?:(?:a|b|rc)\d+)?(?:\.dev\d+)?", declared), declared
    assert fusionkit.__version__ == declared
    assert importlib.metadata.version("fusionkit") == declared


def test_version_of_the_installed_command_matches_the_package():
    exe = ROOT / ".venv" / "bin" / "fusionkit"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "fusionkit.cli.main"]
    proc = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"fusionkit {fusionkit.__version__}"


@pytest.fixture
def write(write):
    """The core ``write`` fixture, with the IMU file the configs here name (validate checks it)."""
    write("imu.csv", "t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n")
    return write


def test_validate_ok(fakes, write, capsys):
    write("good.yaml", GOOD)
    code, out, err = _run(capsys, "validate", "good.yaml")
    assert (code, out, err) == (0, "ok (run config)\n", "")


def test_validate_several_files_names_each(fakes, write, capsys):
    write("good.yaml", GOOD)
    write("bad.yaml", BAD)
    code, out, err = _run(capsys, "validate", "good.yaml", "bad.yaml")
    assert code == 2
    assert out == "good.yaml: ok (run config)\n"
    assert err == BAD_MESSAGE + "\n"


def test_bad_input_is_one_line_on_stderr_exit_2_no_traceback(fakes, write, capsys):
    write("bad.yaml", BAD)
    code, out, err = _run(capsys, "validate", "bad.yaml")
    assert code == 2 and out == ""
    assert err == BAD_MESSAGE + "\n"


def test_bad_override_is_exit_2(fakes, write, capsys):
    write("good.yaml", GOOD)
    code, out, err = _run(capsys, "validate", "good.yaml", "--set", "filter.min_sats=-1")
    assert code == 2
    assert err == (
        "--set filter.min_sats=-1: filter.min_sats: input should be greater than or equal to 0, found -1\n"
    )
    code, _, err = _run(capsys, "validate", "good.yaml", "--set", "filter.min_sats")
    assert code == 2 and err == "--set filter.min_sats: expected dotted.path=value\n"


def test_override_fixes_a_bad_value(fakes, write, capsys):
    write("bad.yaml", BAD)
    code, out, _ = _run(capsys, "validate", "bad.yaml", "--set", "pipeline.damping.params.k1_per_s=0.02")
    assert (code, out) == (0, "ok (run config)\n")


def test_missing_config_file(fakes, write, capsys):
    code, out, err = _run(capsys, "validate", "missing.yaml")
    assert (code, out, err) == (2, "", "missing.yaml: file not found\n")


@pytest.mark.parametrize(
    "argv, start",
    [
        (["frobnicate"], "fusionkit: usage: fusionkit: argument COMMAND: invalid choice: 'frobnicate'"),
        (["run", "x.yaml"], "fusionkit: usage: fusionkit run: the following arguments are required: --out"),
        (["validate"], "fusionkit: usage: fusionkit validate: the following arguments are required: config"),
        (["plugins", "--jsn"], "fusionkit: usage: fusionkit: unrecognized arguments: --jsn"),
        (["plugins", "-p", "foo"], "-p foo: expected -p no:PLUGIN"),
    ],
)
def test_usage_errors_are_exit_2_with_one_line(fakes, capsys, argv, start):
    code, out, err = _run(capsys, *argv)
    assert code == 2
    assert err.startswith(start) and err.count("\n") == 1, err
    assert "Traceback" not in err


def test_unexpected_failure_is_exit_1_one_line_without_traceback(fakes, monkeypatch, capsys):
    def boom(args):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(fusionkit.cli.main, "cmd_plugins", boom)
    code, out, err = _run(capsys, "plugins")
    assert code == 1
    assert (
        err
        == "fusionkit: unexpected failure: RuntimeError: disk on fire (run with --debug for a traceback)\n"
    )
    with pytest.raises(RuntimeError, match="disk on fire"):  # --debug lets it through: a traceback
        main(["plugins", "--debug"])
    with pytest.raises(RuntimeError, match="disk on fire"):
        main(["--debug", "plugins"])


def test_unexpected_failure_in_a_real_process():
    code = (
        "import sys, fusionkit.cli.main as c\n"
        "def boom(args): raise RuntimeError('disk on fire')\n"
        "c.cmd_plugins = boom\n"
        "sys.exit(c.main(sys.argv[1:]))\n"
    )
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    quiet = subprocess.run(
        [sys.executable, "-c", code, "plugins"], capture_output=True, text=True, env=env, timeout=60
    )
    assert quiet.returncode == 1
    assert "Traceback" not in quiet.stderr and quiet.stderr.count("\n") == 1
    loud = subprocess.run(
        [sys.executable, "-c", code, "plugins", "--debug"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert loud.returncode == 1
    assert "Traceback (most recent call last)" in loud.stderr and "RuntimeError: disk on fire" in loud.stderr


def test_plugins_lists_every_slot_and_provider(fakes, capsys):
    code, out, err = _run(capsys, "plugins")
    assert code == 0 and err == ""
    headers = [line[:-1] for line in out.splitlines() if not line.startswith(" ")]
    assert headers == list(fusionkit.plugin.SLOTS)
    assert any(line.split()[:3] == ["fixed", "<test>", "0"] for line in out.splitlines())


def test_plugins_json(fakes, capsys):
    code, out, _ = _run(capsys, "plugins", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["fusionkit"] == fusionkit.__version__
    rows = doc["components"]
    assert {tuple(sorted(r)) for r in rows} == {
        ("distribution", "name", "plugin", "slot", "summary", "version")
    }
    assert ("damping", "fixed", "extra_fake") in {(r["slot"], r["name"], r["plugin"]) for r in rows}
    assert {r["slot"] for r in rows} == set(fusionkit.plugin.SLOTS)
    assert rows == sorted(rows, key=lambda r: (r["slot"], r["name"]))  # reproducible order


@pytest.mark.parametrize("flags", [["--disable", "extra_fake"], ["-p", "no:extra_fake"]])
def test_plugins_block_list_on_the_command_line(fakes, capsys, flags):
    code, out, _ = _run(capsys, "plugins", "--json", *flags)
    assert code == 0
    names = {(r["slot"], r["name"]) for r in json.loads(out)["components"]}
    assert ("damping", "fixed") not in names and ("damping", "maneuver_adaptive") in names


def test_validate_honours_the_block_list(fakes, write, capsys):
    write("good.yaml", GOOD)
    code, _, err = _run(capsys, "validate", "good.yaml", "--disable", "extra_fake")
    assert code == 2
    assert err == (
        "good.yaml:4: pipeline.damping.name: unknown plugin 'fixed', expected an installed damping plugin: "
        "maneuver_adaptive (<test>)\n"
    )
    write("self_blocked.yaml", GOOD + "plugins:\n  disable: [extra_fake]\n")
    code, _, err = _run(capsys, "validate", "self_blocked.yaml")
    assert code == 2 and err.startswith("self_blocked.yaml:4: pipeline.damping.name: ") and "'fixed'" in err
    code, out, _ = _run(capsys, "validate", "self_blocked.yaml", "--set", "plugins.disable=[]")
    assert (code, out) == (0, "ok (run config)\n")


def _refs(node):
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "$ref":
                yield value
            else:
                yield from _refs(value)
    elif isinstance(node, list):
        for item in node:
            yield from _refs(item)


def test_schema_is_json_schema_of_the_whole_config(fakes, capsys):
    code, out, _ = _run(capsys, "schema")
    assert code == 0
    schema = json.loads(out)
    assert schema["type"] == "object"
    assert {"inputs", "pipeline", "sensors", "filter", "output", "plugins", "outages"} <= set(
        schema["properties"]
    )
    defs = schema["$defs"]
    # inputs is required of a complete config, not of one that extends another
    assert "required" not in schema and "extends" in schema["properties"]
    assert schema["if"] == {"not": {"required": ["extends"]}}
    assert defs[schema["then"]["$ref"].split("/")[-1]]["required"] == ["inputs"]
    refs = list(_refs(schema))
    assert refs, "the schema refers to its definitions"
    for ref in refs:  # every reference resolves: a structurally valid schema
        assert ref.startswith("#/$defs/") and ref[len("#/$defs/") :] in defs, ref
    complete = defs[schema["then"]["$ref"].split("/")[-1]]
    pipeline = defs[complete["properties"]["pipeline"]["$ref"].split("/")[-1]]
    damping = pipeline["properties"]["damping"]
    # with a name: that plugin; without: the slot's default (maneuver_adaptive)
    assert damping["if"] == {"required": ["name"]}
    members = damping["then"]["oneOf"]
    tags = {defs[m["$ref"].split("/")[-1]]["properties"]["name"]["const"] for m in members}
    assert tags == {"fixed", "maneuver_adaptive"}
    assert damping["then"]["discriminator"]["propertyName"] == "name"
    assert damping["else"] == {"$ref": "#/$defs/damping_maneuver_adaptive"}
    # in a config that extends another, the parent names the plugin: any member's params
    partial = defs[schema["properties"]["pipeline"]["$ref"].split("/")[-1]]["properties"]["damping"]
    assert [m["$ref"] for m in partial["else"]["anyOf"]] == [
        "#/$defs/partial_damping_fixed",
        "#/$defs/partial_damping_maneuver_adaptive",
    ]


def test_schema_of_one_slot(fakes, capsys):
    code, out, _ = _run(capsys, "schema", "damping")
    assert code == 0
    schema = json.loads(out)
    assert len(schema["oneOf"]) == 2
    assert schema["oneOf"][1]["properties"]["k1_per_s"]["default"] == 0.0205
    code, _, err = _run(capsys, "schema", "dampng")
    assert code == 2 and err.startswith("schema dampng: unknown slot, expected one of reader, imu_model")


def test_schema_of_one_slot_titles_members_by_component_name(fakes, capsys):
    code, out, _ = _run(capsys, "schema", "damping")
    assert [m["title"] for m in json.loads(out)["oneOf"]] == ["fixed", "maneuver_adaptive"]


def test_no_command_prints_help_and_exits_2(capsys):
    code, out, _ = _run(capsys)
    assert code == 2 and "COMMAND" in out
