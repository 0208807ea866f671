"""The navigation loop's compiled helpers equal their plain definitions (fusionkit/_jit/navigator.py)."""

from __future__ import annotations

import numpy as np
import pytest

from fusionkit._jit import JIT_ENABLED
from fusionkit._jit import navigator as nk
from fusionkit.nav import attitude


def _plain(kernel):
    return getattr(kernel, "py_func", kernel)


def test_dcm_from_quat1_matches_attitude():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = attitude.quat_normalize(rng.normal(size=4))
        np.testing.assert_allclose(nk.dcm_from_quat1(q), attitude.dcm_from_quat(q), atol=1e-15)


def test_compensate_increments_is_rate_minus_bias_times_dt_with_block_stats():
    rng = np.random.default_rng(4)
    n = 50
    dt = np.full(n, 0.01) + rng.uniform(0, 1e-4, n)
    gyro = rng.normal(0, 0.1, (n, 3))
    acc = rng.normal(0, 1.0, (n, 3)) + [0, 0, -9.8]
    gb, ab = np.array([0.01, -0.02, 0.005]), np.array([0.05, 0.0, -0.1])
    dtheta, dvel, stats = np.empty((30, 3)), np.empty((30, 3)), np.zeros(10)
    nk.compensate_increments(dt, gyro, acc, 10, 40, gb, ab, dtheta, dvel, stats)
    sl = slice(10, 40)
    np.testing.assert_allclose(dtheta, (gyro[sl] - gb) * dt[sl, None], rtol=0, atol=1e-15)
    np.testing.assert_allclose(dvel, (acc[sl] - ab) * dt[sl, None], rtol=0, atol=1e-14)
    np.testing.assert_allclose(stats[0:3], dvel.sum(axis=0), atol=1e-12)
    assert stats[3] == pytest.approx(dt[sl].sum())
    assert stats[4] == pytest.approx(np.abs(gyro[sl]).max())
    assert stats[5] == pytest.approx(np.abs(gyro[sl, 2]).max())
    assert stats[8] == 30
    assert stats[9] == pytest.approx(np.hypot(acc[sl, 0], acc[sl, 1]).max())


def test_reset_core_states_moves_sensor_errors_into_the_calibration():
    x = np.arange(1.0, 16.0)
    g, a = np.array([1.0, 2.0, 3.0]), np.array([-1.0, 0.0, 1.0])
    nk.reset_core_states(x, g, a)
    assert not x.any()
    np.testing.assert_array_equal(g, [1 + 7, 2 + 8, 3 + 9])
    np.testing.assert_array_equal(a, [-1 + 13, 0 + 14, 1 + 15])


@pytest.mark.skipif(not JIT_ENABLED, reason="FUSIONKIT_JIT=0: nothing compiled to compare")
def test_compiled_equals_plain():
    rng = np.random.default_rng(5)
    q = attitude.quat_normalize(rng.normal(size=4))
    np.testing.assert_array_equal(nk.dcm_from_quat1(q), _plain(nk.dcm_from_quat1)(q))
    x1 = rng.normal(size=15)
    x2 = x1.copy()
    g1, a1, g2, a2 = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    nk.reset_core_states(x1, g1, a1)
    _plain(nk.reset_core_states)(x2, g2, a2)
    np.testing.assert_array_equal(g1, g2)
    np.testing.assert_array_equal(a1, a2)


def test_epoch_prep_gives_the_dcm_the_nav_frame_force_and_the_standstill_flag():
    rng = np.random.default_rng(6)
    q = attitude.quat_normalize(rng.normal(size=4))
    nav = np.concatenate([[0.7, 0.3, 100.0, 1.0, 2.0, 0.0], q])
    stats = np.zeros(10)
    stats[0:3] = [0.1, -0.2, -9.8]
    stats[3] = 1.0
    stats[4] = 0.001
    stats[6], stats[7], stats[8] = 100 * 9.8, 100 * 9.8**2, 100
    f_b = np.zeros(3)
    dcm, f_n, still = nk.epoch_prep(nav, stats, f_b, 0.01, 0.05)
    np.testing.assert_allclose(dcm, attitude.dcm_from_quat(q), atol=1e-15)
    np.testing.assert_allclose(f_b, [0.1, -0.2, -9.8])
    np.testing.assert_allclose(f_n, attitude.dcm_from_quat(q) @ f_b, atol=1e-14)
    assert still
    stats[4] = 0.5  # turning: not a standstill
    assert not nk.epoch_prep(nav, stats, f_b, 0.01, 0.05)[2]
    empty = np.zeros(10)
    f_keep = np.array([1.0, 2.0, 3.0])
    nk.epoch_prep(nav, empty, f_keep, 0.01, 0.05)  # no samples: the previous mean force is kept
    np.testing.assert_array_equal(f_keep, [1.0, 2.0, 3.0])
