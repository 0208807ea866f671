"""The `spec` imu_model plugin: registration, noise from sensors.imu, calibration, simulation."""

from __future__ import annotations

import fusionkit_builtins.imu_models as mod
import numpy as np

from fusionkit.nav.sensors import SensorsSpec
from fusionkit.plugin import BuildContext, ImuModel, Params


def _model(sensors, **params):
    (spec,) = mod.fusionkit_register_components()
    return spec.factory(spec.params(**params), BuildContext(sensors=sensors))


def test_registered_as_imu_model_spec():
    (spec,) = mod.fusionkit_register_components()
    assert (spec.slot, spec.name) == ("imu_model", "spec")
    assert issubclass(spec.params, Params) and "name" not in spec.params.model_fields
    assert isinstance(_model(SensorsSpec()), ImuModel)


def test_noise_is_the_datasheet():
    s = SensorsSpec.model_validate({"preset": "paper"})
    n = _model(s).noise()
    np.testing.assert_array_equal(n.gyro_psd, s.imu.noise().gyro_psd)
    n2 = _model(s, noise_scale=4.0).noise()
    np.testing.assert_allclose(n2.acc_psd, 4.0 * s.imu.noise().acc_psd)


def test_compensation_undoes_known_table_one_errors():
    s = SensorsSpec.model_validate(
        {
            "preset": "paper_raw",
            "imu": {
                "arw_deg_per_sqrt_h": 0,
                "vrw_mps_per_sqrt_h": 0,
                "gyro_rw_deg_per_h_per_sqrt_h": 0,
                "acc_rw_mg_per_sqrt_h": 0,
                "gyro_misalign_mrad": 0,
                "acc_misalign_mrad": 0,
                "gyro_lsb_deg_per_s": 0,
                "acc_lsb_mps2": 0,
            },
        }
    )
    m = _model(s, calibrate_from_spec=True)
    rng = np.random.default_rng(0)
    w = rng.normal(scale=0.05, size=(500, 3))  # within the 20 deg/s range
    f = rng.normal(scale=2.0, size=(500, 3)) + [0, 0, -9.8]
    t = np.arange(1, 501) * 0.01
    g, a = m.corrupt(t, w, f, np.random.default_rng(1))
    assert np.abs(g - w).max() > 1e-3  # Table I errors are there ...
    gc, ac = m.compensate(g, a)
    np.testing.assert_allclose(gc, w, atol=1e-15)  # ... and known, so removed exactly
    np.testing.assert_allclose(ac, f, atol=1e-14)
    g0, _ = _model(s).compensate(g, a)  # without calibration: untouched
    np.testing.assert_array_equal(g0, g)


def test_corrupt_keeps_state_across_blocks():
    s = SensorsSpec.model_validate({"preset": "consumer_mems"})
    w = np.random.default_rng(2).normal(size=(2000, 3))
    t = np.arange(1, 2001) * 0.01
    one = _model(s).corrupt(t, w, w, np.random.default_rng(5))
    m = _model(s)
    rng = np.random.default_rng(5)
    parts = [m.corrupt(t[i:j], w[i:j], w[i:j], rng) for i, j in ((0, 700), (700, 2000))]
    np.testing.assert_array_equal(np.vstack([p[0] for p in parts]), one[0])
