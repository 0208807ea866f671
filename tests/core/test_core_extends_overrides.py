"""``extends:`` chains and ``--set`` overrides (fusionkit.config.yamlio through fusionkit.config.loader)."""

from __future__ import annotations

import pytest

from fusionkit.config.loader import load_config, resolve_document
from fusionkit.config.yamlio import Document, apply_overrides, load_document, parse_override
from fusionkit.errors import InputError

BASE = """
seed: 7
inputs:
  imu: {path: data/imu.csv, time_offset_s: 0.5}
outages: [[285, 305], [418, 438]]
pipeline:
  damping:
    name: maneuver_adaptive
    params: {k1_per_s: 0.03, f_high_mps2: 2.0}
  aiding:
    gps: {params: {pos_std_m: 2.0, use_velocity: false}}
filter:
  min_sats: 5
  max_pdop: 6
"""


def _error(fn, *args):
    with pytest.raises(InputError) as info:
        fn(*args)
    return str(info.value)


# --- extends --------------------------------------------------------------------------------------
def test_child_takes_parent_values_merges_mappings_and_replaces_lists(fakes, write):
    write("base/paper.yaml", BASE)
    child = write(
        "child.yaml",
        """
        extends: base/paper.yaml
        outages: [[100, 120]]
        pipeline:
          aiding:
            gps: {params: {pos_std_m: 3.5}}
        filter:
          max_pdop: 4
        """,
    )
    data = resolve_document(child).data
    assert "extends" not in data
    assert data["seed"] == 7  # from the parent
    assert data["outages"] == [[100, 120]]  # lists replace
    assert data["filter"] == {"min_sats": 5, "max_pdop": 4}  # mappings merge
    assert data["pipeline"]["aiding"]["gps"]["params"] == {"pos_std_m": 3.5, "use_velocity": False}
    assert data["pipeline"]["damping"]["params"] == {"k1_per_s": 0.03, "f_high_mps2": 2.0}


def test_relative_paths_resolve_against_the_file_that_names_them(fakes, write, tmp_path):
    write("a/b/grand.yaml", "inputs:\n  imu: {path: imu.csv}\n  gps: {path: ../gps.csv}\n")
    write("a/parent.yaml", "extends: b/grand.yaml\ninputs:\n  odometer: {path: odo.csv}\n")
    child = write("runs/child.yaml", "extends: ../a/parent.yaml\ninputs:\n  magnetometer: {path: mag.csv}\n")
    inputs = resolve_document(child).data["inputs"]
    assert inputs["imu"]["path"] == str(tmp_path / "a" / "b" / "imu.csv")
    assert inputs["gps"]["path"] == str(tmp_path / "a" / "gps.csv")
    assert inputs["odometer"]["path"] == str(tmp_path / "a" / "odo.csv")
    assert inputs["magnetometer"]["path"] == str(tmp_path / "runs" / "mag.csv")


def test_a_null_aiding_source_removes_the_parents(fakes, write):
    write("base.yaml", BASE.replace("  aiding:\n", "  aiding:\n    odometer: {}\n"))
    child = write("child.yaml", "extends: base.yaml\npipeline:\n  aiding:\n    gps:\n")
    assert list(load_config(child).model.pipeline.aiding) == ["odometer"]


def test_several_parents_merge_in_order(fakes, write):
    write("one.yaml", "seed: 1\nfilter: {min_sats: 5}\n")
    write("two.yaml", "seed: 2\nfilter: {max_pdop: 3}\n")
    child = write("child.yaml", "extends: [one.yaml, two.yaml]\ninputs:\n  imu: {path: imu.csv}\n")
    data = resolve_document(child).data
    assert data["seed"] == 2 and data["filter"] == {"min_sats": 5, "max_pdop": 3}


def test_an_error_in_an_inherited_value_names_the_parent_file_and_line(fakes, write):
    write("base.yaml", BASE.replace("min_sats: 5", "min_sats: -5"))
    child = write("child.yaml", "extends: base.yaml\nseed: 3\n")
    assert _error(load_config, child) == (
        "base.yaml:12: filter.min_sats: input should be greater than or equal to 0, found -5"
    )


def test_an_error_in_an_overriding_value_names_the_child(fakes, write):
    write("base.yaml", BASE)
    child = write(
        "child.yaml",
        """
        extends: base.yaml
        outages:
          - [1, 2]
          - [9, 3]
        """,
    )
    assert _error(load_config, child) == "child.yaml:2: outages: outage [9.0, 3.0] ends before it starts"


def test_a_misspelt_key_in_the_child_names_the_child(fakes, write):
    write("base.yaml", BASE)
    child = write(
        "child.yaml",
        """
        extends: base.yaml
        pipeline:
          damping:
            params: {k1_per_sec: 0.1}
        """,
    )
    assert _error(load_config, child) == (
        "child.yaml:4: pipeline.damping.params.k1_per_sec: unknown key, not a setting here"
    )


def test_circular_chain(fakes, write):
    write("a.yaml", "extends: b.yaml\nseed: 1\n")
    write("b.yaml", "seed: 2\nextends: c.yaml\n")
    write("c.yaml", "extends: a.yaml\n")
    assert (
        _error(load_document, "a.yaml")
        == "a.yaml:1: extends: circular chain a.yaml -> b.yaml -> c.yaml -> a.yaml"
    )


def test_a_file_extending_itself(fakes, write):
    write("self.yaml", "seed: 1\nextends: self.yaml\n")
    assert _error(load_document, "self.yaml") == "self.yaml:2: extends: circular chain self.yaml -> self.yaml"


def test_the_same_parent_twice_is_not_a_cycle(fakes, write):
    write("common.yaml", "seed: 4\n")
    write("p1.yaml", "extends: common.yaml\nfilter: {min_sats: 6}\n")
    write("p2.yaml", "extends: common.yaml\nfilter: {max_pdop: 2}\n")
    child = write("child.yaml", "extends: [p1.yaml, p2.yaml]\n")
    assert resolve_document(child).data == {"seed": 4, "filter": {"min_sats": 6, "max_pdop": 2}}


def test_missing_parent(fakes, write, tmp_path):
    write("child.yaml", "seed: 1\nextends: nowhere/base.yaml\n")
    assert _error(load_document, "child.yaml") == (
        f"child.yaml:2: extends: file not found: {tmp_path / 'nowhere' / 'base.yaml'}"
    )


def test_extends_must_name_a_file(fakes, write):
    write("child.yaml", "extends: {a: 1}\n")
    assert (
        _error(load_document, "child.yaml") == "child.yaml:1: extends: expected a file name, found {'a': 1}"
    )


# --- --set ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, path, value",
    [
        ("filter.min_sats=6", ["filter", "min_sats"], 6),
        ("outages=[[285,305]]", ["outages"], [[285, 305]]),
        ("outages=[]", ["outages"], []),
        ("description=a run, with commas", ["description"], "a run, with commas"),
        ("pipeline.damping.params.k2_per_m=1e-5", ["pipeline", "damping", "params", "k2_per_m"], 1e-5),
        ("output.states=false", ["output", "states"], False),
        ("output.rate_hz=null", ["output", "rate_hz"], None),
        ("sensors.imu.acc_bias_mg=3", ["sensors", "imu", "acc_bias_mg"], 3),
        ("sensors.imu.acc_bias_mg=[1, 2, 3.5]", ["sensors", "imu", "acc_bias_mg"], [1, 2, 3.5]),
        (
            "pipeline.aiding.gps.params.pos_std_m=1e-1",
            ["pipeline", "aiding", "gps", "params", "pos_std_m"],
            0.1,
        ),
        ("a.0.b=x", ["a", 0, "b"], "x"),
        ("a[0].b=x", ["a", 0, "b"], "x"),
        ("outages[1][0]=400", ["outages", 1, 0], 400),
        (" seed = 3", ["seed"], 3),
    ],
)
def test_parse_override(text, path, value):
    assert parse_override(text) == (path, value)


def test_exponent_floats_are_numbers_in_files_too(fakes, write):
    # PyYAML's YAML 1.1 rules read 1e-5 as the string '1e-5'; untyped fields (outage_protocol) kept it
    path = write(
        "c.yaml", "inputs:\n  imu: {path: imu.csv}\noutage_protocol: {gap_s: 3e1, length_s: 1.5E+1}\n"
    )
    loaded = load_config(path, ["outage_protocol.first_s=4e1"])
    assert loaded.model.outage_protocol == {"gap_s": 30.0, "length_s": 15.0, "first_s": 40.0}
    assert all(type(v) is float for v in loaded.model.outage_protocol.values())


def test_a_description_with_colon_space_is_a_mapping_in_yaml():
    # YAML semantics, documented in docs/config.md: quote such values
    assert parse_override("description=a: b") == (["description"], {"a": "b"})
    assert parse_override("description='a: b'") == (["description"], "a: b")


@pytest.mark.parametrize(
    "text, message",
    [
        ("seed", "--set seed: expected dotted.path=value"),
        ("filter..min_sats=3", "--set filter..min_sats=3: empty name in the dotted path"),
        ("outages=[[1,2]", "--set outages=[[1,2]: value is not valid YAML: "),
    ],
)
def test_bad_override_syntax(text, message):
    msg = _error(parse_override, text)
    assert msg.startswith(message) and "\n" not in msg


def test_list_indices_into_a_list_of_mappings():
    doc = Document({"a": [{"b": 1}, {"b": 2}]}, {("a",): "f.yaml:1"}, "f.yaml")
    out = apply_overrides(doc, ["a.0.b=5", "a[1].b=6", "a.2={b: 7}"])
    assert out.data == {"a": [{"b": 5}, {"b": 6}, {"b": 7}]}
    assert doc.data == {"a": [{"b": 1}, {"b": 2}]}  # the input is not modified
    assert out.locs[("a", 1, "b")] == "--set a[1].b=6"


def test_overrides_apply_in_order_and_create_missing_mappings(fakes, write):
    path = write("c.yaml", BASE)
    loaded = load_config(
        path,
        [
            "filter.min_sats=6",
            "filter.min_sats=7",
            "output.rate_hz=10",
            "outages.1.0=400",
            "outages[1][1]=410",
            "outages.2=[500, 510]",
        ],
    )
    assert loaded.model.filter.min_sats == 7
    assert loaded.model.output.rate_hz == 10.0
    assert loaded.model.outages == [(285.0, 305.0), (400.0, 410.0), (500.0, 510.0)]


def test_an_invalid_override_is_reported_against_the_set_argument(fakes, write):
    path = write("c.yaml", BASE)
    assert _error(load_config, path, ["filter.min_sats=-2"]) == (
        "--set filter.min_sats=-2: filter.min_sats: input should be greater than or equal to 0, found -2"
    )
    assert _error(load_config, path, ["filter.min_sat=2"]) == (
        "--set filter.min_sat=2: filter.min_sat: unknown key, not a setting here"
    )


def test_override_errors_in_the_path(fakes, write):
    path = write("c.yaml", BASE)
    assert (
        _error(load_config, path, ["outages.5=[1, 2]"])
        == "--set outages.5=[1, 2]: outages[5]: no such list item"
    )
    assert _error(load_config, path, ["seed.x=1"]) == "--set seed.x=1: seed is not a mapping"
    assert _error(load_config, path, ["outages.x=1"]) == "--set outages.x=1: outages.x: no such list item"


def test_a_list_index_into_a_mapping_is_an_error_naming_the_keys(fakes, write):
    # aiding sources are keyed by name (docs/config.md, "Pipeline slots"), so `aiding.0` would
    # silently add a key `0`
    path = write("c.yaml", BASE.replace("  aiding:\n", "  aiding:\n    odometer:\n"))
    assert _error(load_config, path, ["pipeline.aiding.0.params.pos_std_m=3"]) == (
        "--set pipeline.aiding.0.params.pos_std_m=3: pipeline.aiding is a mapping, not a list: "
        "name one of its keys (odometer, gps) instead of [0]"
    )


def test_setting_name_resets_params_to_the_new_plugins_defaults(fakes, write):
    path = write("c.yaml", BASE)
    loaded = load_config(path, ["pipeline.damping.name=fixed"])
    damping = loaded.model.pipeline.damping
    assert damping.name == "fixed" and damping.params.k1_per_s == 0.01  # FixedParams' default
    # without the reset the old params (f_high_mps2) would be unknown keys of `fixed`
    loaded = load_config(path, ["pipeline.damping.name=fixed", "pipeline.damping.params.k1_per_s=0.2"])
    assert loaded.model.pipeline.damping.params.k1_per_s == 0.2


def test_setting_the_same_name_keeps_params(fakes, write):
    path = write("c.yaml", BASE)
    damping = load_config(path, ["pipeline.damping.name=maneuver_adaptive"]).model.pipeline.damping
    assert damping.params.k1_per_s == 0.03 and damping.params.f_high_mps2 == 2.0


def test_setting_an_aiding_sources_name_resets_its_params(fakes, write):
    path = write("c.yaml", BASE)
    gps = load_config(path, ["pipeline.aiding.gps.name=odometer"]).model.pipeline.aiding["gps"]
    assert gps.name == "odometer" and gps.params.role == "damping"


def test_overrides_work_through_extends(fakes, write):
    write("base.yaml", BASE)
    child = write("child.yaml", "extends: base.yaml\nseed: 9\n")
    loaded = load_config(child, ["seed=11", "pipeline.aiding.gps.params.pos_std_m=0.5"])
    assert loaded.model.seed == 11
    assert loaded.model.pipeline.aiding["gps"].params.pos_std_m == 0.5
    assert loaded.model.pipeline.aiding["gps"].params.use_velocity is False  # still from the parent
