"""Sensor specs: presets, overrides, SI conversions, the paper preset's reading of Tables I-II."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from fusionkit.nav.sensors import PRESETS, ImuSpec, MagnetometerSpec, SensorsSpec, vec3

DEG = math.pi / 180.0


def test_scalar_means_every_axis_list_means_per_axis():
    np.testing.assert_array_equal(vec3(2.0), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(vec3([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0])
    with pytest.raises(ValidationError, match="list of 3"):
        ImuSpec(arw_deg_per_sqrt_h=[0.1, 0.2])


def test_noise_in_si_from_datasheet_units():
    n = ImuSpec(
        arw_deg_per_sqrt_h=0.3,
        vrw_mps_per_sqrt_h=0.1,
        gyro_bias_deg_per_h=20.0,
        acc_bias_mg=3.0,
        gyro_gm_std_deg_per_h=5.0,
        gyro_gm_corr_time_s=200.0,
        gyro_rw_deg_per_h_per_sqrt_h=[1.0, 2.0, 0.0],
        acc_rw_mg_per_sqrt_h=0.6,
    ).noise()
    np.testing.assert_allclose(n.gyro_psd, (0.3 * DEG / 60.0) ** 2)  # rad^2/s
    np.testing.assert_allclose(n.acc_psd, (0.1 / 60.0) ** 2)
    np.testing.assert_allclose(n.gyro_bias_std, 20.0 * DEG / 3600.0)
    np.testing.assert_allclose(n.acc_bias_std, 3.0 * 9.80665e-3)
    np.testing.assert_allclose(n.gyro_gm_beta, 1.0 / 200.0)
    np.testing.assert_allclose(n.gyro_gm_std, 5.0 * DEG / 3600.0)
    np.testing.assert_allclose(
        n.gyro_rw_psd, (np.array([1.0, 2.0, 0.0]) * DEG / 3600.0 / 60.0) ** 2
    )
    np.testing.assert_allclose(n.acc_rw_psd, (0.6 * 9.80665e-3 / 60.0) ** 2)


def test_preset_fills_and_explicit_fields_win():
    s = SensorsSpec.model_validate(
        {"preset": "yardstick", "imu": {"acc_bias_mg": 1.0}, "gps": {"pos_std_m": [1.0, 1.0, 3.0]}}
    )
    assert s.imu.gyro_bias_deg_per_h == 20.0 and s.imu.arw_deg_per_sqrt_h == 0.3
    assert s.imu.acc_bias_mg == 1.0
    assert s.gps.pos_std_m == [1.0, 1.0, 3.0] and s.gps.rate_hz == 1.0
    assert SensorsSpec().imu.arw_deg_per_sqrt_h == 0.0  # no preset: ideal sensors


def test_every_preset_validates():
    for name in PRESETS:
        s = SensorsSpec.model_validate({"preset": name})
        assert np.all(np.isfinite(s.imu.noise().gyro_psd))


def test_paper_preset_reads_tables_one_and_two():
    s = SensorsSpec.model_validate({"preset": "paper"}).imu
    # Table II white noise = Allan deviation at tau = 1 s, deg/s/sqrt(Hz) -> deg/sqrt(h)
    np.testing.assert_allclose(
        s.arw_deg_per_sqrt_h, np.array([9.79e-4, 1.3e-2, 7.9e-4]) * 60, rtol=1e-5
    )
    np.testing.assert_allclose(
        s.vrw_mps_per_sqrt_h, np.array([6.14e-4, 7.34e-4, 2.18e-3]) * 60, rtol=1e-5
    )
    # Table II random walk: bias change per sqrt(hour)
    np.testing.assert_allclose(
        s.gyro_rw_deg_per_h_per_sqrt_h, np.array([8.4e-3, 8.71e-3, 0.0]) * 3600, rtol=1e-5
    )
    # Table I drift read as deg/s (not rad/s): 9e-3 deg/s = 32.4 deg/h turn-on drift 1-sigma
    np.testing.assert_allclose(s.gyro_bias_deg_per_h, [32.4, 18.27, 23.454], rtol=1e-5)
    # residual after lab calibration: 10 % of Table I; z gyro 1.72e-2 -> 1720 ppm
    np.testing.assert_allclose(s.gyro_scale_ppm, [649.3, 499.0, 1720.0], rtol=1e-5)
    assert s.gyro_range_deg_per_s == 20.0 and s.acc_range_mps2 == 20.0
    raw = SensorsSpec.model_validate({"preset": "paper_raw"}).imu
    assert raw.error_draw == "fixed"
    np.testing.assert_allclose(
        np.array(raw.acc_bias_mg) * 9.80665e-3, [-7.17e-3, 7.506e-3, 8.25e-2], rtol=1e-5
    )
    np.testing.assert_allclose(raw.gyro_scale_ppm, [-6493.0, -4990.0, 17200.0])
    # docs/sensors.md (how the paper's tables were read): an uncompensated z scale error of
    # 1.72 % is 1.5 deg per 90 deg turn
    assert 90.0 * raw.gyro_scale_ppm[2] * 1e-6 == pytest.approx(1.55, abs=0.01)


def test_random_draw_needs_non_negative_sigmas():
    with pytest.raises(ValidationError, match="error_draw: fixed"):
        ImuSpec(gyro_bias_deg_per_h=[-1.0, 0.0, 0.0])
    assert (
        ImuSpec(error_draw="fixed", gyro_bias_deg_per_h=[-1.0, 0.0, 0.0]).noise().gyro_bias_std[0]
        > 0
    )


def test_unknown_keys_and_presets_are_errors():
    with pytest.raises(ValidationError, match="extra"):
        SensorsSpec.model_validate({"imu": {"arw": 1.0}})
    with pytest.raises(ValidationError, match="paper"):
        SensorsSpec.model_validate({"preset": "papr"})


def test_magnetic_field_from_declination_inclination_intensity():
    m = MagnetometerSpec(declination_deg=10.0, inclination_deg=60.0, intensity_uT=50.0).field_n()
    assert np.linalg.norm(m) == pytest.approx(50.0)
    assert math.degrees(math.atan2(m[1], m[0])) == pytest.approx(10.0)
    assert math.degrees(math.atan2(m[2], math.hypot(m[0], m[1]))) == pytest.approx(60.0)
