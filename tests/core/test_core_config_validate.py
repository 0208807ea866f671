"""``fusionkit validate`` (real plugins): every kind of shipped file, every problem at once, what a
run would need; ``fusionkit schema`` accepts every shipped config (checked with jsonschema) and
still rejects bad ones; messages point at the ``--set`` argument and suggest fixes in its units."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from fusionkit.cli.main import main
from fusionkit.config.yamlio import load_yaml

ROOT = Path(__file__).resolve().parents[2]
RUN_CONFIGS = sorted(
    [*ROOT.glob("configs/*.yaml"), *ROOT.glob("configs/real/*.yaml"), *ROOT.glob("plugins/*/configs/*.yaml")]
)
SCENARIOS = sorted(ROOT.glob("configs/scenarios/*.yaml"))
ABLATIONS = sorted(ROOT.glob("configs/ablations/*.yaml"))


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_validate_names_the_kind_of_every_shipped_file(capsys) -> None:
    files = [*RUN_CONFIGS, *SCENARIOS, *ABLATIONS]
    assert len(RUN_CONFIGS) >= 18 and len(SCENARIOS) >= 5 and len(ABLATIONS) >= 3
    code, out, err = _cli(capsys, "validate", *map(str, files))
    assert (code, err) == (0, "")
    kinds = dict(line.rsplit(": ok (", 1) for line in out.splitlines())
    for f in RUN_CONFIGS:
        assert kinds[str(f)] == "run config)"
    for f in SCENARIOS:
        assert kinds[str(f)] == "scenario)"
    assert kinds[str(ROOT / "configs/ablations/paper_table3.yaml")] == "ablation, 10 variants)"


def test_a_bad_scenario_and_a_bad_ablation_get_their_own_messages(tmp_path, capsys) -> None:
    sc = tmp_path / "sc.yaml"
    sc.write_text("start: {lat_deg: 45, lon_deg: 7, h_m: 0, heading_deg: 0}\nsegments: []\n")
    code, out, err = _cli(capsys, "validate", str(sc))
    assert code == 2 and out == ""
    assert err.startswith(f"{sc}:2: segments: list should have at least 1 item") and "inputs" not in err
    abl = tmp_path / "abl.yaml"
    abl.write_text(
        f"base: {ROOT / 'configs/paper_adaptive.yaml'}\nseeds: [1]\n"
        "variants:\n  - label: ok\n  - label: typo\n    set: [filter.gate_probabilty=0.9]\n"
    )
    code, out, err = _cli(capsys, "validate", str(abl))
    assert code == 2
    assert err.splitlines() == [
        f"{abl}: variant 'typo': --set filter.gate_probabilty=0.9: filter.gate_probabilty: "
        "unknown key, not a setting here"
    ]


def test_every_problem_of_a_run_config_at_once(tmp_path, capsys) -> None:
    """Missing files, a magnetic heading without a magnetometer, an aiding source without its
    stream, and a bad value: four lines, not the first one."""
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "inputs:\n"
        "  imu: {path: nope/imu.csv}\n"
        "  gps: {path: nope/gps.csv}\n"
        "pipeline:\n"
        "  alignment: {name: two_stage}\n"
        "  aiding:\n"
        "    gps: {}\n"
        "    odometer: {}\n"
    )
    code, out, err = _cli(capsys, "validate", str(cfg))
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"{cfg}:2: inputs.imu.path: file not found: {tmp_path / 'nope/imu.csv'}",
        f"{cfg}:3: inputs.gps.path: file not found: {tmp_path / 'nope/gps.csv'}",
        f"{cfg}:8: pipeline.aiding.odometer: plugin 'odometer' reads the odometer stream, "
        "but inputs.odometer is not given",
        f"{cfg}:5: pipeline.alignment: 'two_stage' with these params needs the magnetometer stream, "
        "but inputs.magnetometer is not given; give it or choose another heading "
        "(pipeline.alignment.params.heading: gnss_course | config | gyrocompass)",
    ]
    code, _, err = _cli(capsys, "validate", str(cfg), "--set", "filter.min_sats=-1")
    assert code == 2 and len(err.splitlines()) == 3  # the model's line, then the two files
    assert err.startswith("--set filter.min_sats=-1: filter.min_sats: input should be greater")


_SCHEMA: list[dict] = []


def _schema(capsys) -> dict:
    if not _SCHEMA:
        code, out, _ = _cli(capsys, "schema")
        assert code == 0
        _SCHEMA.append(json.loads(out))
        jsonschema.Draft202012Validator.check_schema(_SCHEMA[0])
    return _SCHEMA[0]


def _messages(errors) -> str:
    return " ".join(e.message + " " + _messages(e.context) for e in errors)


def test_schema_accepts_every_shipped_run_config(capsys) -> None:
    validator = jsonschema.Draft202012Validator(_schema(capsys))
    rejected = {}
    for path in RUN_CONFIGS:
        errors = list(validator.iter_errors(load_yaml(path).data))
        if errors:
            rejected[path.name] = errors[0].message[:200]
    assert rejected == {}
    assert any("extends" in load_yaml(p).data for p in RUN_CONFIGS)  # children are among them


@pytest.mark.parametrize(
    "config, why",
    [
        ({"seed": 1}, "'inputs' is a required property"),
        ({"inputs": {"imu": {"path": "a"}}, "filter": {"gate_probabilty": 0.9}}, "Additional properties"),
        ({"inputs": {"imu": {"path": "a"}}, "pipeline": {"damping": {"name": "adaptve"}}}, "is not valid"),
        ({"inputs": {"imu": {"path": "a"}}, "pipeline": {"damping": {"params": {"xi": 0.7}}}}, ""),
        ({"inputs": {"imu": {"path": "a"}}, "pipeline": {"aiding": {"gps": {"params": {"pos": 1}}}}}, ""),
        ({"inputs": {"imu": {"path": "a"}}, "pipeline": {"aiding": {"gnss": {}}}}, "'name' is a required"),
        ({"inputs": {"imu": {"format": "fusionkit_csv"}}}, "'path' is a required property"),
        ({"extends": "a.yaml", "filter": {"gate_probabilty": 0.9}}, "Additional properties"),
    ],
)
def test_schema_still_rejects_bad_configs(capsys, config, why) -> None:
    validator = jsonschema.Draft202012Validator(_schema(capsys))
    errors = [e for e in validator.iter_errors(config)]
    assert errors, config
    assert why in _messages(errors)


def test_schema_accepts_what_the_loader_fills_in(capsys) -> None:
    validator = jsonschema.Draft202012Validator(_schema(capsys))
    for config in [
        {"inputs": {"imu": {"path": "a"}}, "pipeline": {"damping": {"params": {"nominal_k1_per_s": 0.02}}}},
        {"inputs": {"imu": {"path": "a"}}, "pipeline": {"aiding": {"gps": {"params": {"pos_std_m": 1}}}}},
        {"extends": "a.yaml", "pipeline": {"aiding": {"odometer": None}}},
        {"extends": ["a.yaml", "b.yaml"], "inputs": {"imu": {"tag_method": "fit"}}},
    ]:
        assert list(validator.iter_errors(config)) == [], config


def test_a_model_check_points_at_the_set_argument_and_fixes_in_its_units(capsys) -> None:
    base = ROOT / "configs/paper_adaptive.yaml"
    arg = "pipeline.damping.params.maneuver_k1_per_s=20.5"
    code, _, err = _cli(capsys, "validate", str(base), "--set", arg)
    assert code == 2
    line = err.strip()
    assert line.startswith(f"--set {arg}: pipeline.damping.params: damping gains maneuver_k1_per_s=20.5, ")
    # only the value typed in Table III's units is rescaled; k2 (the default, in SI) is kept
    assert line.endswith("(maneuver_k1_per_s=0.0205)")


def test_one_line_for_a_string_where_a_number_or_list_goes_and_the_value_found(tmp_path, capsys) -> None:
    cfg = ROOT / "configs/paper_adaptive.yaml"
    code, _, err = _cli(capsys, "validate", str(cfg), "--set", "sensors.imu.arw_deg_per_sqrt_h=fast")
    assert code == 2
    assert err == (
        "--set sensors.imu.arw_deg_per_sqrt_h=fast: sensors.imu.arw_deg_per_sqrt_h: input should be a "
        "valid number or a valid list, found 'fast'\n"
    )
    code, _, err = _cli(capsys, "validate", str(cfg), "--set", "sensors.imu.arw_deg_per_sqrt_h=-0.1")
    assert err == (
        "--set sensors.imu.arw_deg_per_sqrt_h=-0.1: sensors.imu.arw_deg_per_sqrt_h: expected values >= 0 "
        "(a standard deviation, range or size), found -0.1\n"
    )
