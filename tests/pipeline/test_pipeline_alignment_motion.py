"""Moving starts: the in-motion alignment, auto's choice, two_stage's refusal (docs/alignment.md).

Truths used: the levelling equation ``R_z R_y R_x f_b = f_n`` (analytic), the simulator's truth on a
motorway drive that begins at 25 m/s (configs/motorway_moving_start.yaml), bit-identity of `auto`
and `two_stage` on a static start, and drive_0708's RTK-fixed positions withheld over an outage of
the CI excerpt started mid-drive (configs/real/drive_0708_ci_moving.yaml).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from fk_pipeline_helpers import CONFIGS, run
from fusionkit_builtins.alignment import TwoStage, TwoStageParams, _roll_pitch

from fusionkit.cli.main import main
from fusionkit.errors import InputError
from fusionkit.nav.attitude import dcm_from_euler
from fusionkit.plugin import BuildContext, StreamData

MOVING = CONFIGS / "motorway_moving_start.yaml"
STATIC = CONFIGS / "motorway_static_start.yaml"
CI_MOVING = CONFIGS / "real" / "drive_0708_ci_moving.yaml"
SHORT = "inputs.simulate.duration_s=40"


def test_roll_pitch_solves_the_levelling_equation() -> None:
    rng = np.random.default_rng(4)
    for _ in range(200):
        rpy = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-math.pi, math.pi)])
        f_n = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), -9.8 + rng.uniform(-1, 1)])
        f_b = dcm_from_euler(rpy).T @ f_n
        roll, pitch = _roll_pitch(f_b, f_n, float(rpy[2]))
        assert abs(roll - rpy[0]) < 1e-9 and abs(pitch - rpy[1]) < 1e-9


@pytest.fixture(scope="module")
def moving_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("moving")
    return run(MOVING, out, SHORT, "output.rate_hz=10"), out


def _truth() -> StreamData:
    from fusionkit.sim.simulate import simulate_from_config
    from fusionkit.sim.trajectory import load_scenario

    sc = CONFIGS / "scenarios" / "motorway_moving_start.yaml"
    return simulate_from_config(sc, load_scenario(sc).sensors, 1, 40.0).streams["reference"]


def test_auto_aligns_a_motorway_start_in_motion(moving_run: tuple[dict, Path]) -> None:
    report, out = moving_run
    al = report["alignment"]
    assert al["method"] == "in_motion" and al["chosen_by"] == "auto"
    assert al["start_speed_mps"] == pytest.approx(25.0, abs=0.2)
    tr = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True, dtype=None, encoding=None)
    ref = _truth()
    # 10 s after the start: measured heading error 0.005 deg, tilt 0.05 deg (tactical IMU)
    k = int(np.searchsorted(ref.t, 10.0))
    j = int(np.argmin(np.abs(tr["t"] - ref.t[k])))
    err = np.array([tr["roll_deg"][j], tr["pitch_deg"][j], tr["yaw_deg"][j]]) - np.degrees(
        ref.columns["rpy_rad"][k]
    )
    err = (err + 180.0) % 360.0 - 180.0
    assert abs(err[2]) < 0.1
    assert math.hypot(err[0], err[1]) < 0.1
    # never at zero velocity: every navigating row moves at about the true speed
    nav = np.isin(tr["mode"], ["NAV", "PRED"])
    speed = np.hypot(tr["vn_mps"][nav], tr["ve_mps"][nav])
    assert nav.sum() > 300 and speed.min() > 24.0
    assert "FINE" not in set(tr["mode"])


def test_moving_start_rejects_no_gnss_in_the_first_30_s(tmp_path: Path) -> None:
    report = run(MOVING, tmp_path, "inputs.simulate.duration_s=30", "outages=[]", "output.rate_hz=1")
    c = report["counts"]
    assert c["gps_used"] >= 25
    assert c["gps_rejected"] <= 0.05 * c["gps_epochs"]
    assert c["gps_rejected"] == 0  # measured


def test_auto_on_a_static_start_is_two_stage_bit_for_bit(tmp_path: Path) -> None:
    params = "pipeline.alignment.params={coarse_s: 20, fine_s: 38, heading: gnss_course}"
    a = run(STATIC, tmp_path / "two_stage", "inputs.simulate.duration_s=90", "outages=[]", params)
    b = run(
        STATIC,
        tmp_path / "auto",
        "inputs.simulate.duration_s=90",
        "outages=[]",
        "pipeline.alignment.name=auto",
        "pipeline.alignment.params={two_stage: {coarse_s: 20, fine_s: 38, heading: gnss_course}}",
    )
    assert b["alignment"]["method"] == "two_stage" and b["alignment"]["chosen_by"] == "auto"
    assert a["counts"] == b["counts"] and a["metrics"] == b["metrics"]
    for f in ("trajectory.csv", "states.csv"):
        assert (tmp_path / "two_stage" / f).read_bytes() == (tmp_path / "auto" / f).read_bytes()


def test_two_stage_refuses_a_moving_start_with_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "run",
        str(MOVING),
        "--out",
        str(tmp_path),
        "--set",
        SHORT,
        "--set",
        "pipeline.alignment.name=two_stage",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "pipeline.alignment: two_stage needs a vehicle at rest" in lines[0]
    assert "the GNSS speed at the start is 25.04 m/s" in lines[0]
    assert "in_motion" in lines[0] and "auto" in lines[0]


def test_coarse_window_without_magnetometer_samples_is_an_error() -> None:
    t = np.arange(1, 201) * 0.01
    imu = StreamData(
        "imu",
        t,
        {"gyro_radps": np.zeros((200, 3)), "acc_mps2": np.tile([0.0, 0.0, -9.8], (200, 1))},
        "imu.csv",
    )
    tg = np.array([0.5, 1.5])
    gps = StreamData(
        "gps",
        tg,
        {
            "lat_rad": np.full(2, 0.7),
            "lon_rad": np.full(2, 0.1),
            "h_m": np.zeros(2),
            "vel_n_mps": np.zeros((2, 3)),
        },
        "gps.csv",
    )
    mag = StreamData("magnetometer", np.array([50.0, 51.0]), {"mag_uT": np.ones((2, 3))}, "mag.csv")
    al = TwoStage(TwoStageParams(heading="magnetometer"), BuildContext())
    with pytest.raises(InputError, match=r"mag.csv: alignment: no magnetometer sample in the COARSE window"):
        al.coarse(imu, gps, mag, 0.0)


def test_drive_0708_excerpt_started_mid_drive(tmp_path: Path) -> None:
    report = run(CI_MOVING, tmp_path)
    al = report["alignment"]
    assert al["method"] == "in_motion" and al["start_speed_mps"] > 5.0
    (w,) = report["metrics"]["windows"]
    # measured 8.8 m (the static start's CI run: 8.2 m over this window, docs/real-data.md)
    assert w["end_h_m"] < 11.0
    assert report["counts"]["gps_rejected"] == 0
    assert json.loads((tmp_path / "report.json").read_text())["alignment"]["method"] == "in_motion"
