"""Golden error messages of the config layer: one line, ``FILE:LINE: dotted.path: what was expected,
what was found`` (issue 2, item 6), for every kind of mistake a user makes."""

from __future__ import annotations

import pytest

import fusionkit.config.loader
from fusionkit.config.loader import load_config
from fusionkit.errors import InputError


def _message(path, overrides=()):
    with pytest.raises(InputError) as info:
        load_config(path, overrides)
    return str(info.value)


GOOD = """
inputs:
  imu: {path: data/imu.csv}
pipeline:
  imu_model: {name: spec}
  mechanization: {name: stancic_dual_rate}
  error_model: {name: stancic15, params: {frame: ned}}
  alignment: {name: two_stage, params: {fine_s: 0}}
  damping:
    name: maneuver_adaptive
    params: {k1_per_s: 0.02}
  aiding:
    gps: {params: {pos_std_m: 2.5}}
    odometer: {}
filter:
  gate_probability: 0.999
"""


def test_a_good_config_validates_with_defaults_filled_in(fakes, write):
    loaded = load_config(write("good.yaml", GOOD))
    data = loaded.data
    assert data["pipeline"]["damping"] == {
        "name": "maneuver_adaptive",
        "params": {"k1_per_s": 0.02, "k2_per_m": 12.35e-6, "f_high_mps2": 0.5},
    }
    assert data["pipeline"]["aiding"]["gps"] == {
        "name": "gps",
        "params": {"pos_std_m": 2.5, "use_velocity": True},
    }
    assert data["pipeline"]["aiding"]["odometer"]["params"]["role"] == "damping"
    assert data["pipeline"]["alignment"] == {"name": "two_stage", "params": {"coarse_s": 60.0, "fine_s": 0.0}}
    assert data["pipeline"]["error_model"]["params"] == {"frame": "ned"}
    assert data["inputs"]["imu"]["format"] == "fusionkit_csv"
    assert data["inputs"]["imu"]["path"] == str(loaded.doc.base_dir / "data" / "imu.csv")
    assert data["filter"]["gate_probability"] == 0.999
    assert loaded.model.pipeline.damping.params.k1_per_s == 0.02


def test_omitted_slots_get_their_default_component(fakes, write):
    loaded = load_config(write("good.yaml", "inputs:\n  imu: {path: imu.csv}\n"))
    pipe = loaded.model.pipeline
    assert [
        pipe.imu_model.name,
        pipe.mechanization.name,
        pipe.error_model.name,
        pipe.damping.name,
        pipe.alignment.name,
    ] == ["spec", "stancic_dual_rate", "stancic15", "maneuver_adaptive", "two_stage"]
    assert pipe.damping.params.k1_per_s == 0.0205
    assert loaded.data["pipeline"]["alignment"]["params"] == {"coarse_s": 60.0, "fine_s": 120.0}


def test_wrong_type(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          damping: {name: maneuver_adaptive, params: {k1_per_s: fast}}
        """,
    )
    assert _message(path) == (
        "bad.yaml:4: pipeline.damping.params.k1_per_s: input should be a valid number, "
        "unable to parse string as a number, found 'fast'"
    )


def test_value_out_of_range(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          damping:
            name: maneuver_adaptive
            params:
              k1_per_s: -1
        """,
    )
    assert _message(path) == (
        "bad.yaml:7: pipeline.damping.params.k1_per_s: input should be greater than or equal to 0, found -1"
    )


def test_slot_without_name_when_the_default_is_not_installed(fakes, write, monkeypatch):
    monkeypatch.setitem(fusionkit.config.loader.SLOT_DEFAULTS, "damping", "not_installed")
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          damping:
            params: {k1_per_s: 0.1}
        """,
    )
    msg = _message(path)
    # never "expected one of " with nothing after it (pydantic gives no tags for a missing tag)
    assert msg.startswith("bad.yaml:4: pipeline.damping.name: required, not given")
    assert not msg.endswith("expected one of ")


def test_slot_params_without_name_tune_the_default_plugin(fakes, write):
    path = write(
        "good.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          damping:
            params: {k1_per_s: 0.1}
        """,
    )
    loaded = load_config(path, ["pipeline.alignment.params.fine_s=30"])
    assert loaded.model.pipeline.damping.name == "maneuver_adaptive"
    assert loaded.model.pipeline.damping.params.k1_per_s == 0.1
    assert loaded.model.pipeline.alignment.params.fine_s == 30.0


def test_misspelt_key(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        filter:
          gate_probabilty: 0.999
        """,
    )
    assert _message(path) == "bad.yaml:4: filter.gate_probabilty: unknown key, not a setting here"


def test_misspelt_key_in_plugin_params(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          aiding:
            gps:
              params:
                pos_std: 3
        """,
    )
    assert _message(path) == "bad.yaml:7: pipeline.aiding.gps.params.pos_std: unknown key, not a setting here"


def test_missing_required_key(fakes, write):
    path = write(
        "bad.yaml",
        """
        seed: 3
        inputs:
          imu:
            format: fusionkit_csv
        """,
    )
    assert _message(path) == "bad.yaml:3: inputs.imu.path: required, not given"


def test_missing_top_level_section(fakes, write):
    path = write("bad.yaml", "seed: 3\n")
    assert _message(path) == "bad.yaml:1: inputs: required, not given"


def test_unknown_plugin_name_lists_the_choices(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          damping:
            name: adaptve
        """,
    )
    msg = _message(path)
    assert msg.startswith("bad.yaml:5: pipeline.damping.name: unknown plugin 'adaptve'")
    assert "fixed" in msg and "maneuver_adaptive" in msg
    assert "\n" not in msg


def test_unknown_plugin_name_lists_installed_choices_and_providers(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          damping:
            name: adaptve
        """,
    )
    assert _message(path) == (
        "bad.yaml:5: pipeline.damping.name: unknown plugin 'adaptve', "
        "expected an installed damping plugin: fixed (<test>), maneuver_adaptive (<test>)"
    )


def test_unknown_plugin_in_a_slot_with_one_provider(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          alignment: {name: one_stage}
        """,
    )
    assert _message(path) == (
        "bad.yaml:4: pipeline.alignment.name: unknown plugin 'one_stage', "
        "expected an installed alignment plugin: two_stage (<test>)"
    )


def test_unknown_reader_format_lists_the_readers(fakes, write):
    path = write("bad.yaml", "inputs:\n  imu: {path: imu.csv, format: csvx}\n")
    assert _message(path) == (
        "bad.yaml:2: inputs.imu.format: unknown plugin 'csvx', expected an installed reader plugin: "
        "fusionkit_csv (<test>)"
    )


def test_unknown_aiding_source_named_by_its_key(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        pipeline:
          aiding:
            gnss: {params: {pos_std_m: 1}}
        """,
    )
    msg = _message(path)
    assert msg.startswith("bad.yaml:5: pipeline.aiding.gnss.name: unknown plugin 'gnss'")
    assert "gps" in msg and "odometer" in msg


def test_bad_yaml(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv
        filter:
          min_sats: 4
        """,
    )
    assert _message(path) == "bad.yaml:3: bad YAML: expected ',' or '}', but got ':'"


def test_bad_yaml_indentation(fakes, write):
    path = write("bad.yaml", "inputs:\n  imu:\n    path: a.csv\n   format: x\n")
    assert _message(path) == "bad.yaml:4: bad YAML: expected <block end>, but found '<block mapping start>'"


def test_duplicate_key(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        seed: 1
        seed: 2
        """,
    )
    assert _message(path) == "bad.yaml:4: seed: duplicate key, each key once"


def test_top_level_must_be_a_mapping(fakes, write):
    path = write("bad.yaml", "- a\n- b\n")
    assert _message(path) == "bad.yaml:1: expected a mapping at the top level, found list"


def test_missing_file(fakes, write):
    write("other.yaml", "seed: 1\n")
    assert _message("nope.yaml") == "nope.yaml: file not found"


def test_every_problem_is_reported_one_per_line_in_file_order_of_fields(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        seed: many
        filter:
          min_sats: -1
          gate_probabilty: 1
        """,
    )
    lines = _message(path).splitlines()
    assert lines == [
        "bad.yaml:3: seed: input should be a valid integer, unable to parse string as an integer, "
        "found 'many'",
        "bad.yaml:5: filter.min_sats: input should be greater than or equal to 0, found -1",
        "bad.yaml:6: filter.gate_probabilty: unknown key, not a setting here",
    ]


def test_outage_that_ends_before_it_starts(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        outages: [[285, 305], [438, 418]]
        """,
    )
    assert _message(path) == "bad.yaml:3: outages: outage [438.0, 418.0] ends before it starts"


def test_wrong_type_in_a_reader_option(fakes, write):
    path = write(
        "bad.yaml",
        """
        inputs:
          imu:
            path: imu.csv
            instantaneous: sometimes
        """,
    )
    assert _message(path) == (
        "bad.yaml:4: inputs.imu.instantaneous: input should be a valid boolean, "
        "unable to interpret input, found 'sometimes'"
    )


def test_outage_protocol_may_be_a_list_of_protocols(fakes, write):
    path = write(
        "good.yaml",
        """
        inputs:
          imu: {path: imu.csv}
        outage_protocol:
          - {kind: explicit, windows: [[10, 20]]}
          - {kind: periodic, length_s: 15, gap_s: 30, offset_s: 40, end_margin_s: 30}
        """,
    )
    assert len(load_config(path).model.outage_protocol) == 2


def test_simulated_and_file_inputs_together_are_one_error_naming_both(fakes, write):
    """A simulation must never silently win over the user's files (a clean run on simulated data)."""
    imu = "  imu: {path: data/imu.csv}"
    both = GOOD.replace(imu, imu + "\n  simulate: {scenario: s.yaml}")
    path = write("both.yaml", both)
    msg = _message(path)
    assert "\n" not in msg
    assert msg.startswith("both.yaml:1: inputs: inputs.simulate and inputs.imu are both given")
    assert msg.endswith("set inputs.simulate: null (--set inputs.simulate=null)")
    # the documented way to retarget a simulating config to files
    load_config(path, ["inputs.simulate=null"])
