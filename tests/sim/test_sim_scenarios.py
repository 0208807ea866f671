"""Scenario files: the shipped ones, the paper drive's dynamics, and golden errors."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from fk_sim_helpers import SCENARIOS

from fusionkit.cli.main import main
from fusionkit.errors import InputError
from fusionkit.sim.trajectory import load_scenario, trajectory_for


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_scenarios_validate(path):
    sc = load_scenario(path)
    assert sc.duration_s in (180.0, 260.0, 570.0, 900.0, 1200.0, 3600.0, 86400.0)


def test_paper_drive_matches_the_papers_description(paper_scenario):
    _, blk = trajectory_for(paper_scenario)
    t = blk.t[1:]
    f = blk.dvel_b / blk.dt[:, None]
    w = blk.dtheta_b / blk.dt[:, None]
    assert blk.t[-1] == 570.0
    assert np.all(blk.speed[blk.t <= 180.0] == 0.0)  # 180 s stationary alignment
    nav = t > 180.0
    # Fig. 8: body specific forces within about +-2.5 m/s^2 along x and y
    assert 1.5 < np.abs(f[nav, 0]).max() <= 2.5 and 1.5 < np.abs(f[nav, 1]).max() <= 2.5
    assert np.degrees(np.abs(w).max()) < 20.0  # within the Sfim gyros' range
    man = (t >= 285) & (t <= 305)
    sp = blk.speed[1:][man]
    assert sp.max() - sp.min() > 10.0  # variable speed
    assert np.hypot(f[man, 0], f[man, 1]).mean() > 1.0  # manoeuvring
    cv = (t >= 418) & (t <= 438)
    sp = blk.speed[1:][cv]
    assert sp.max() - sp.min() < 0.01 and sp.min() > 10.0  # constant velocity
    assert np.hypot(f[cv, 0], f[cv, 1]).max() < 0.05
    assert abs(blk.speed[-1]) < 1e-9  # stops at the end


def _write(tmp_path, text):
    p = tmp_path / "scen.yaml"
    p.write_text(textwrap.dedent(text))
    return p


BASE = """\
    start: {lat_deg: 45, lon_deg: 10}
    segments:
      - {duration_s: 10}
      - {duration_s: %s, accel_mps2: 1.0}
      - {duration_s: 5, accel_mps2: %s}
    sensors:
      preset: %s
    """


def test_negative_duration_is_a_one_line_error_with_file_line_and_path(tmp_path):
    p = _write(tmp_path, BASE % ("-3", "0", "paper"))
    with pytest.raises(
        InputError,
        match=r"^\S*scen\.yaml:4: segments\[1\]\.duration_s: input should be "
        r"greater than 0, found -3$",
    ):
        load_scenario(p)


def test_speed_going_negative_names_the_segment(tmp_path):
    p = _write(tmp_path, BASE % ("4", "-2", "paper"))
    with pytest.raises(
        InputError,
        match=r"^\S*scen\.yaml:5: segments\[2\]\.accel_mps2: speed goes negative "
        r"\(-4\.000 m/s by t = 19\.00 s\), expected accelerations that keep "
        r"speed >= 0$",
    ):
        load_scenario(p)


def test_unknown_preset_lists_the_choices(tmp_path):
    p = _write(tmp_path, BASE % ("4", "0", "papr"))
    with pytest.raises(
        InputError,
        match=r"scen\.yaml:7: sensors\.preset: input should be 'paper', "
        r"'paper_raw', 'consumer_mems', 'tactical' or 'yardstick'",
    ):
        load_scenario(p)


def test_unknown_key_and_bad_override(tmp_path):
    p = _write(tmp_path, BASE.replace("accel_mps2: 1.0", "acel_mps2: 1.0") % ("4", "0", "paper"))
    with pytest.raises(InputError, match=r"scen\.yaml:4: segments\[1\]\.acel_mps2: unknown key"):
        load_scenario(p)
    p = _write(tmp_path, BASE % ("4", "0", "paper"))
    with pytest.raises(
        InputError,
        match=r"--set sensors\.imu\.arw_deg_per_sqrt_h=-1: "
        r"sensors\.imu\.arw_deg_per_sqrt_h: expected values >= 0",
    ):
        load_scenario(p, ["sensors.imu.arw_deg_per_sqrt_h=-1"])


def test_pitch_out_of_range_and_rates_that_do_not_divide(tmp_path):
    p = _write(
        tmp_path,
        """\
        start: {lat_deg: 45, lon_deg: 10}
        segments:
          - {duration_s: 60, pitch_rate_dps: 1.0}
        """,
    )
    with pytest.raises(
        InputError, match=r"scen\.yaml:3: segments\[0\]\.pitch_rate_dps: pitch reaches 59\.0 deg"
    ):
        load_scenario(p)
    from fusionkit.sim.simulate import simulate_drive

    p = _write(tmp_path, BASE % ("4", "0", "paper"))
    with pytest.raises(
        InputError, match=r"sensors\.gps\.rate_hz: 3 Hz, expected a rate that divides the IMU"
    ):
        simulate_drive(load_scenario(p, ["sensors.gps.rate_hz=3"]))


def test_cli_exit_code_2_and_one_line_message(tmp_path, capsys):
    p = _write(tmp_path, BASE % ("-3", "0", "paper"))
    assert main(["simulate", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "segments[1].duration_s" in err[0] and "Traceback" not in err[0]
