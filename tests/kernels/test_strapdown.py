"""Strapdown mechanization (eqs. 1-6) against analytic truths."""

from __future__ import annotations

import numpy as np
import pytest

from fusionkit._jit import JIT_ENABLED
from fusionkit._jit.strapdown import propagate_kernel
from fusionkit.errors import InputError
from fusionkit.nav import attitude as att
from fusionkit.nav import earth, strapdown

from ._truth import (
    StationaryMotion,
    TangentPlaneMotion,
    circle,
    classical_coning,
    yaw_sculling,
)

LAT45 = np.radians(45.0)
CONE_COEF = {1: [], 2: [1 / 12], 4: [113 / 840, -13 / 420, 1 / 280]}


def cfg(order: int = 4, ratio: int = 4, hold: bool = False) -> strapdown.StrapdownConfig:
    return strapdown.StrapdownConfig(coning_order=order, low_rate_ratio=ratio, hold_height=hold)


def run(nav0, dt, dth, dvb, c=None) -> np.ndarray:  # noqa: ANN001
    out = np.empty((dt.shape[0], 10))
    strapdown.propagate(nav0, dt, dth, dvb, out=out, cfg=c)
    return out


def att_err(q_comp: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Nav-frame attitude error phi with C_comp = (I - [phi x]) C_true."""
    return -att.rotvec_from_quat(att.quat_multiply(q_comp, att.quat_conjugate(q_true)))


def pos_err_ned(out: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return earth.dlla_to_ned(
        out[:, 0] - truth[:, 0],
        out[:, 1] - truth[:, 1],
        out[:, 2] - truth[:, 2],
        truth[:, 0],
        truth[:, 2],
    )


def stationary_inputs(lat: float, h: float, q_nb: np.ndarray, n: int, dt: float):  # noqa: ANN201
    c_bn = att.dcm_from_quat(q_nb).T
    dth = np.tile(c_bn @ earth.omega_ie_n(lat) * dt, (n, 1))
    dvb = np.tile(-(c_bn @ earth.gravity_n(lat, h)) * dt, (n, 1))
    return np.full(n, dt), dth, dvb


# ---------------------------------------------------------------- stationary


def test_stationary_45deg_one_hour() -> None:
    """Exact Earth-rate gyro and gravity accelerometer input: < 1 mm, < 1e-9 rad in 1 h."""
    q = att.quat_from_euler([0.1, -0.05, 2.0])
    nav0 = np.concatenate([[LAT45, 0.3, 100.0, 0, 0, 0], q])
    n = 360_000  # 1 h at 100 Hz
    dt, dth, dvb = stationary_inputs(LAT45, 100.0, q, n, 0.01)
    out = run(nav0, dt, dth, dvb, cfg())  # free vertical channel
    truth = np.broadcast_to(nav0, out.shape)
    dp = pos_err_ned(out, truth)
    assert np.linalg.norm(dp, axis=1).max() < 1e-3
    assert np.abs(att_err(out[:, 6:], truth[:, 6:])).max() < 1e-9
    assert np.abs(out[:, 3:6]).max() < 1e-6


# ---------------------------------------------------------------- Schuler


def _zero_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    s = np.signbit(x)
    i = np.nonzero(s[1:] != s[:-1])[0]
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


@pytest.mark.parametrize("case", ["tilt", "velocity"])
def test_schuler_period(case: str) -> None:
    """A 1e-4 rad tilt or a 1 m/s velocity error oscillates with 2 pi sqrt(R/g) (84.4 min).

    At 45 deg the oscillation plane turns at the Foucault rate w_e sin(lat) (the +-4 %
    frequency split); the velocity is projected on that turning axis and the zero
    crossings of the projection are timed.
    """
    hs, hours = 0.1, 4.0
    n = int(hours * 3600 / hs)
    t = np.arange(1, n + 1) * hs
    dt, dth, dvb = stationary_inputs(LAT45, 0.0, np.array([1.0, 0, 0, 0]), n, hs)
    nav0 = np.array([LAT45, 0.1, 0.0, 0, 0, 0, 1.0, 0, 0, 0])
    if case == "tilt":
        nav0[6:] = att.quat_from_euler([1e-4, 0.0, 0.0])  # roll error: east channel
        theta0 = np.pi / 2
    else:
        nav0[3] = 1.0  # north velocity error
        theta0 = 0.0
    out = run(nav0, dt, dth, dvb, cfg(hold=True))
    np.testing.assert_array_equal(out[:, 2], 0.0)  # hold_height keeps h and vd
    np.testing.assert_array_equal(out[:, 5], 0.0)

    r_m, r_p = earth.radii(LAT45)
    period = 2 * np.pi * np.sqrt(np.sqrt(r_m * r_p) / earth.gravity(LAT45, 0.0))
    assert period / 60 == pytest.approx(84.45, abs=0.01)
    w_f = earth.OMEGA_IE * np.sin(LAT45)
    th = theta0 + w_f * t  # the plane turns from north towards east (clockwise from above)
    par = out[:, 3] * np.cos(th) + out[:, 4] * np.sin(th)
    perp = -out[:, 3] * np.sin(th) + out[:, 4] * np.cos(th)
    z = _zero_crossings(t, par)
    assert len(z) >= 5
    half_periods = np.diff(z)
    np.testing.assert_allclose(2 * half_periods, period, rtol=5e-3)
    # The turning plane is the Foucault rotation: with the opposite sense the motion is
    # not planar at all.
    assert np.abs(perp).max() < 0.15 * np.abs(par).max()
    th_wrong = theta0 - w_f * t
    perp_wrong = -out[:, 3] * np.sin(th_wrong) + out[:, 4] * np.cos(th_wrong)
    assert np.abs(perp_wrong).max() > 0.5 * np.abs(par).max()


# ---------------------------------------------------------------- coning / sculling


def _residual(order: int, lam: float) -> float:
    """Classical-coning error of the sliding N-sample algorithm per step, over 2 sin^2(a):
    (1 - cos l) sum_j c_j sin(j l) - (l - sin l) / 4   (docs/strapdown.md)."""
    s = sum(c * np.sin((j + 1) * lam) for j, c in enumerate(CONE_COEF[order]))
    return (1 - np.cos(lam)) * s - (lam - np.sin(lam)) / 4


@pytest.fixture(scope="module")
def coning_data():  # noqa: ANN201
    a, f_cone, hs, T = 0.01, 5.0, 0.01, 20.0
    om = 2 * np.pi * f_cone
    t = np.arange(1, int(T / hs) + 1) * hs
    q, w = classical_coning(a, om)
    motion = StationaryMotion(LAT45, 0.2, 50.0, q, w)
    dt, dth, dvb = motion.increments(t, 0.0)
    return a, om * hs, t, q(t), motion.nav0(0.0), dt, dth, dvb


def test_coning_drift_matches_analytic_error(coning_data) -> None:  # noqa: ANN001
    """Classical coning (half-angle 0.01 rad, 5 Hz, 100 Hz samples): the drift rate about
    the cone axis of each algorithm equals its analytic truncation error; the 4-sample
    algorithm is 5 orders of magnitude better than the 1-sample one."""
    a, lam, t, q_true, nav0, dt, dth, dvb = coning_data
    n = t.shape[0]
    slopes = {}
    for order in (1, 2, 4):
        out = run(nav0, dt, dth, dvb, cfg(order))
        # body-frame error (about the cone axis, body x)
        e = att.rotvec_from_quat(att.quat_multiply(att.quat_conjugate(q_true), out[:, 6:]))
        slope = (e[-1, 0] - e[n // 2 - 1, 0]) / (n - n // 2)  # per step, after start-up
        predicted = 2 * np.sin(a) ** 2 * _residual(order, lam)
        assert slope == pytest.approx(predicted, rel=0.1), order
        slopes[order] = abs(slope)
    assert slopes[1] / slopes[2] > 40
    assert slopes[1] / slopes[4] > 1e4


def test_sculling_error_matches_analytic_error() -> None:
    """Classical sculling (yaw 0.01 rad and 1 m/s^2 north, in phase, 5 Hz): the rectified
    east velocity error rate of each algorithm equals its analytic truncation error (the
    coning residual times 2 theta0 A / w, by Ignagni's duality)."""
    theta0, acc, om, hs, T = 0.01, 1.0, 2 * np.pi * 5.0, 0.01, 20.0
    t = np.arange(1, int(T / hs) + 1) * hs
    n = t.shape[0]
    motion = TangentPlaneMotion(LAT45, 0.2, 50.0, yaw_sculling(theta0, om, acc))
    dt, dth, dvb = motion.increments(t, 0.0)
    truth = motion.nav(t)
    nav0 = motion.nav(0.0)[0]
    slopes = {}
    for order in (1, 2, 4):
        out = run(nav0, dt, dth, dvb, cfg(order))
        dv = out[:, 3:6] - truth[:, 3:6]
        slope = (dv[-1, 1] - dv[n // 2 - 1, 1]) / (n - n // 2)
        predicted = 2 * theta0 * acc / om * _residual(order, om * hs)
        assert slope == pytest.approx(predicted, rel=0.1), order
        slopes[order] = abs(slope)
    assert slopes[1] / slopes[4] > 1e4


# ---------------------------------------------------------------- circle


@pytest.fixture(scope="module")
def circle_data():  # noqa: ANN201
    hs, T = 0.01, 600.0
    t = np.arange(1, int(T / hs) + 1) * hs
    motion = TangentPlaneMotion(LAT45, 0.35, 200.0, circle(100.0, 10.0))
    dt, dth, dvb = motion.increments(t, 0.0)
    return motion.nav(0.0)[0], dt, dth, dvb, motion.nav(t)


@pytest.mark.parametrize(
    ("ratio", "pos_m", "vel_mps", "att_rad"),
    [(4, 5e-4, 5e-6, 5e-9), (1, 2e-4, 1e-6, 1e-9)],
)
def test_circle_stays_within_bound(circle_data, ratio, pos_m, vel_mps, att_rad) -> None:  # noqa: ANN001
    """Constant speed (10 m/s) on a 100 m circle (0.1 rad/s, 1 m/s^2) for 10 min at 100 Hz
    from exact increments, 4-sample coning: position < 0.5 mm, velocity < 5 um/s,
    attitude < 5 nrad with the default dual rate (ratio 4)."""
    nav0, dt, dth, dvb, truth = circle_data
    out = run(nav0, dt, dth, dvb, cfg(4, ratio))
    assert np.abs(pos_err_ned(out, truth)).max() < pos_m
    assert np.abs(out[:, 3:6] - truth[:, 3:6]).max() < vel_mps
    assert np.abs(att_err(out[:, 6:], truth[:, 6:])).max() < att_rad


# ---------------------------------------------------------------- API properties


def _random_drive(n: int, seed: int = 3):  # noqa: ANN202
    rng = np.random.default_rng(seed)
    dt = 0.01 + rng.uniform(-1e-4, 1e-4, n)
    w = np.cumsum(rng.normal(0, 0.02, (n, 3)), axis=0) * 0.1 + [0, 0, 0.05]
    f = np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0) * 0.1 + [0, 0, -9.8]
    nav0 = np.concatenate(
        [[0.7, -3.14159, 250.0, 12.0, -3.0, 0.1], att.quat_from_euler([0.02, 0.01, 1.0])]
    )
    return nav0, dt, w * dt[:, None], f * dt[:, None]


@pytest.mark.parametrize("c", [cfg(4, 4), cfg(2, 3, True), cfg(1, 1), cfg(4, 7)])
def test_block_splitting_invariance(c: strapdown.StrapdownConfig) -> None:
    nav0, dt, dth, dvb = _random_drive(1500)
    whole = np.empty((1500, 10))
    end_whole, carry_whole = strapdown.propagate(nav0, dt, dth, dvb, out=whole, cfg=c)
    rng = np.random.default_rng(11)
    cuts = np.sort(rng.integers(0, 1500, 40))
    cuts = np.concatenate([[0], cuts, [1500, 1500]])
    parts = np.empty((1500, 10))
    nav, carry = nav0, None
    for i0, i1 in zip(cuts[:-1], cuts[1:]):
        nav, carry = strapdown.propagate(
            nav, dt[i0:i1], dth[i0:i1], dvb[i0:i1], out=parts[i0:i1], carry=carry, cfg=c
        )
    np.testing.assert_allclose(parts, whole, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nav, end_whole, rtol=0, atol=1e-12)
    np.testing.assert_allclose(carry, carry_whole, rtol=0, atol=1e-12)
    assert np.all(np.abs(whole[:, 1]) <= np.pi)  # longitude wrapped into [-pi, pi)


@pytest.mark.skipif(not JIT_ENABLED, reason="FUSIONKIT_JIT=0: only the plain path exists")
@pytest.mark.parametrize("c", [cfg(4, 4), cfg(2, 5, True), cfg(1, 1)])
def test_numba_equals_plain_python(c: strapdown.StrapdownConfig) -> None:
    nav0, dt, dth, dvb = _random_drive(400)
    results = []
    for kernel in (propagate_kernel, propagate_kernel.py_func):  # type: ignore[attr-defined]
        carry = strapdown.new_carry()
        nav = nav0.copy()
        outs = []
        for i0, i1 in ((0, 150), (150, 400)):
            out = np.empty((i1 - i0, 10))
            end = np.empty(10)
            status = kernel(
                nav,
                dt[i0:i1],
                dth[i0:i1],
                dvb[i0:i1],
                out,
                True,
                carry,
                c.coning_order,
                c.low_rate_ratio,
                c.hold_height,
                end,
            )
            assert status == 0
            outs.append(out)
            nav = end
        results.append((np.concatenate(outs), nav, carry))
    (o1, e1, c1), (o2, e2, c2) = results
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(e1, e2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c1, c2, rtol=0, atol=1e-12)


def test_out_none_gives_same_end_state_and_empty_block() -> None:
    nav0, dt, dth, dvb = _random_drive(200)
    out = np.empty((200, 10))
    e1, _ = strapdown.propagate(nav0, dt, dth, dvb, out=out)
    e2, _ = strapdown.propagate(nav0, dt, dth, dvb)
    np.testing.assert_array_equal(e1, e2)
    np.testing.assert_array_equal(out[-1], e1)
    carry = strapdown.new_carry()
    e3, c3 = strapdown.propagate(nav0, dt[:0], dth[:0], dvb[:0], carry=carry)
    np.testing.assert_array_equal(e3, nav0)
    assert c3 is carry and not carry.any()


def test_quaternion_stays_normalised() -> None:
    nav0, dt, dth, dvb = _random_drive(1000)
    out = run(nav0, dt, dth * 50, dvb)  # up to ~rad-sized steps: exact exponential branch
    np.testing.assert_allclose(np.linalg.norm(out[:, 6:], axis=1), 1.0, atol=1e-14)


def test_config_validation() -> None:
    for bad in (
        {"coning_order": 3},
        {"coning_order": True},
        {"low_rate_ratio": 0},
        {"low_rate_ratio": 2.5},
    ):
        with pytest.raises(InputError, match="StrapdownConfig"):
            strapdown.StrapdownConfig(**bad)  # type: ignore[arg-type]
    with pytest.raises(AttributeError):
        strapdown.StrapdownConfig().coning_order = 2  # type: ignore[misc]


def test_bad_inputs_raise_input_error() -> None:
    nav0, dt, dth, dvb = _random_drive(10)
    bad_dt = dt.copy()
    bad_dt[7] = 0.0
    with pytest.raises(InputError, match=r"dt\[7\] = 0.0"):
        strapdown.propagate(nav0, bad_dt, dth, dvb)
    bad_dt[7] = np.nan
    with pytest.raises(InputError, match=r"dt\[7\]"):
        strapdown.propagate(nav0, bad_dt, dth, dvb)
    with pytest.raises(InputError, match=r"dvel_b has shape \(9, 3\), expected \(10, 3\)"):
        strapdown.propagate(nav0, dt, dth, dvb[:9])
    with pytest.raises(InputError, match="nav has shape"):
        strapdown.propagate(nav0[:9], dt, dth, dvb)
    with pytest.raises(InputError, match="out must be"):
        strapdown.propagate(nav0, dt, dth, dvb, out=np.empty((10, 9)))
    with pytest.raises(InputError, match="carry must be"):
        strapdown.propagate(nav0, dt, dth, dvb, carry=np.zeros(3))


def test_increments_from_rates() -> None:
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.005, 0.015, 50)) + 100.0
    gyro = rng.normal(size=(50, 3))
    acc = rng.normal(size=(50, 3))
    dt, dth, dvb = strapdown.increments_from_rates(t, gyro, acc, t_prev=99.99)
    assert dt[0] == pytest.approx(t[0] - 99.99)
    np.testing.assert_allclose(dt[1:], np.diff(t))
    np.testing.assert_allclose(dth, gyro * dt[:, None])
    np.testing.assert_allclose(dvb, acc * dt[:, None])
    dt2, _, _ = strapdown.increments_from_rates(t, gyro, acc)
    assert dt2[0] == pytest.approx(t[1] - t[0])
    t_bad = t.copy()
    t_bad[20] = t_bad[19]
    with pytest.raises(InputError, match=r"t\[20\]"):
        strapdown.increments_from_rates(t_bad, gyro, acc, t_prev=99.0)
    with pytest.raises(InputError, match="shapes"):
        strapdown.increments_from_rates(t, gyro[:, :2], acc)


def test_rates_and_increments_agree_through_propagate() -> None:
    """A stationary vehicle described by rates: 60 s, drift at rounding level."""
    q = att.quat_from_euler([0.0, 0.0, -0.7])
    c_bn = att.dcm_from_quat(q).T
    t = np.arange(1, 6001) * 0.01
    gyro = np.tile(c_bn @ earth.omega_ie_n(LAT45), (6000, 1))
    acc = np.tile(-(c_bn @ earth.gravity_n(LAT45, 0.0)), (6000, 1))
    dt, dth, dvb = strapdown.increments_from_rates(t, gyro, acc, t_prev=0.0)
    nav0 = np.concatenate([[LAT45, 0.0, 0.0, 0, 0, 0], q])
    end, _ = strapdown.propagate(nav0, dt, dth, dvb)
    np.testing.assert_allclose(end, nav0, atol=1e-9)
