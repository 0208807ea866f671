"""The realistic sensor world: each installation and environment error does what its spec says,
the ideal world is untouched by it, and the filter is not handed the truth of any of them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fusionkit.nav.attitude import dcm_from_euler
from fusionkit.nav.sensors import REALISTIC_WORLD, SensorsSpec
from fusionkit.sim.simulate import simulate_drive
from fusionkit.sim.trajectory import Scenario

_DEG = math.pi / 180.0


def _scenario(**kw: object) -> Scenario:
    base = {
        "name": "t",
        "start": {"lat_deg": 45.0, "lon_deg": 20.0, "h_m": 100.0, "heading_deg": 30.0},
        "segments": [
            {"duration_s": 60},
            {"duration_s": 10, "accel_mps2": 1.5},
            {"duration_s": 20, "yaw_rate_dps": 9},
            {"duration_s": 30},
        ],
    }
    base.update(kw)
    return Scenario.model_validate(base)


def test_the_realistic_world_fills_only_what_config_and_preset_leave_out() -> None:
    s = SensorsSpec.model_validate(
        {"preset": "paper", "world": "realistic", "gps": {"pos_corr_time_s": 60}}
    )
    assert s.gps.pos_corr_time_s == 60  # the config wins
    assert s.odometer.scale_error_pct == 0.5  # the preset's own figure
    assert s.imu.mounting_misalign_deg == REALISTIC_WORLD["imu"]["mounting_misalign_deg"]
    ideal = SensorsSpec.model_validate({"preset": "paper"})
    assert ideal.gps.pos_corr_time_s == 0 and ideal.imu.mounting_misalign_deg == 0.0
    assert ideal.magnetometer.hard_iron_std_uT == 0.0 and ideal.odometer.slip_per_mps2 == 0.0


def test_ideal_world_streams_do_not_change_with_the_new_fields_at_zero() -> None:
    sc = _scenario()
    a = simulate_drive(sc, SensorsSpec.model_validate({"preset": "paper"}), 4)
    b = simulate_drive(sc, SensorsSpec.model_validate({"preset": "paper", "world": "ideal"}), 4)
    for k in ("imu", "gps", "odometer", "magnetometer", "reference"):
        for c, v in a.streams[k].columns.items():
            assert np.array_equal(v, b.streams[k].columns[c], equal_nan=True), (k, c)


def test_gnss_error_is_gauss_markov_plus_white() -> None:
    spec = {"gps": {"rate_hz": 10, "pos_std_m": 2.0, "pos_corr_time_s": 5.0, "pos_white_std_m": 1.0}}
    sc = _scenario(segments=[{"duration_s": 600}])
    res = simulate_drive(sc, SensorsSpec.model_validate(spec), 1)
    g, ref = res.gps, res.reference
    k = np.searchsorted(ref.t, g.t - 1e-9)
    err_n = (g.columns["lat_rad"] - ref.columns["lat_rad"][k]) * 6.36e6
    var = np.var(err_n)
    assert var == pytest.approx(4.0 + 1.0, rel=0.2)
    lag = int(5.0 * 10)  # one correlation time
    rho = np.corrcoef(err_n[:-lag], err_n[lag:])[0, 1]
    assert rho == pytest.approx(4.0 * math.exp(-1.0) / 5.0, abs=0.1)
    assert SensorsSpec.model_validate(spec).gps.si().pos_std_m == pytest.approx([math.sqrt(5)] * 3)


def test_mounting_misalignment_rotates_the_imu_and_the_reference_attitude() -> None:
    mount = [0.5, -0.4, 0.3]
    spec = SensorsSpec.model_validate({"imu": {"error_draw": "fixed", "mounting_misalign_deg": mount}})
    res = simulate_drive(_scenario(), spec, 1)
    f = res.imu.columns["acc_mps2"][:1000].mean(axis=0)  # standstill: -gravity in the IMU frame
    roll, pitch = math.atan2(-f[1], -f[2]), math.atan2(f[0], math.hypot(f[1], f[2]))
    rpy_ref = res.reference.columns["rpy_rad"][500]
    assert (roll, pitch) == pytest.approx((rpy_ref[0], rpy_ref[1]), abs=1e-6)
    c_true = dcm_from_euler(np.zeros(3) + [0, 0, _scenario().start.heading_deg * _DEG])
    c_imu = dcm_from_euler(rpy_ref)
    assert c_true.T @ c_imu == pytest.approx(dcm_from_euler(np.radians(mount)), abs=1e-9)
    ev = next(e for e in res.events if e["type"] == "imu_errors")
    assert ev["mounting_rpy_rad"] == pytest.approx(np.radians(mount).tolist())


def test_odometer_slip_and_lever_arm() -> None:
    sc = _scenario()
    spec = SensorsSpec.model_validate(
        {"odometer": {"slip_per_mps2": 0.01, "lever_arm_m": [-1.0, 0.8, 0.0]}}
    )
    plain = simulate_drive(sc, SensorsSpec(), 1).odometer
    res = simulate_drive(sc, spec, 1).odometer
    t, v0, v = plain.t, plain.columns["speed_mps"], res.columns["speed_mps"]
    acc = (t > 63) & (t < 68)  # 1.5 m/s^2, straight: slip only
    assert v[acc] / v0[acc] == pytest.approx(1.0 + 0.01 * 1.5, abs=1e-6)
    turn = (t > 73) & (t < 88)  # 9 deg/s, constant speed: x . (w x l) = -w_z l_y
    assert (v - v0)[turn] == pytest.approx(-9 * _DEG * 0.8, abs=2e-3)


def test_magnetometer_iron_and_declination_error_are_drawn_and_recorded() -> None:
    spec = SensorsSpec.model_validate(
        {"magnetometer": {"declination_error_deg": 2.0, "hard_iron_std_uT": 1.0, "soft_iron_std": 0.01}}
    )
    res = simulate_drive(_scenario(), spec, 3)
    ev = next(e for e in res.events if e["type"] == "magnetometer_model")
    assert ev["declination_error_deg"] == 2.0
    assert 0 < np.linalg.norm(ev["hard_iron_uT"]) < 5.0
    field = np.array(ev["field_n_uT"])
    assert math.degrees(math.atan2(field[1], field[0])) == pytest.approx(4.5 + 2.0)
    # the stated declination (what the filter is given) is unchanged
    assert spec.magnetometer.declination_deg == 4.5


def test_imu_dropouts_remove_samples_and_vibration_scales_with_speed() -> None:
    sc = _scenario()
    spec = SensorsSpec.model_validate(
        {"imu": {"dropout_rate_per_h": 360.0, "dropout_duration_s": 0.03, "vib_acc_mps2": 0.1}}
    )
    res = simulate_drive(sc, spec, 2)
    drops = [e for e in res.events if e["type"] == "imu_dropout"]
    assert 10 <= len(drops) <= 25  # 360/h over 120 s: 12 expected
    assert len(res.imu) == len(res.reference) - 1 - 3 * len(drops)
    ideal = simulate_drive(sc, SensorsSpec(), 2)
    k = np.searchsorted(ideal.imu.t, res.imu.t)
    d = res.imu.columns["acc_mps2"] - ideal.imu.columns["acc_mps2"][k]
    still, cruise = res.imu.t < 59, res.imu.t > 92  # 15 m/s from 70 s on
    assert np.abs(d[still]).max() == 0.0
    assert np.std(d[cruise][:, 0]) == pytest.approx(0.1, rel=0.1)
