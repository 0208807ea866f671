"""Attitude algebra: round trips of every X_from_Y pair, against an independent reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fusionkit.nav import attitude as att

RNG = np.random.default_rng(7)


def random_quats(n: int) -> np.ndarray:
    q = att.quat_normalize(RNG.normal(size=(n, 4)))
    # add edge cases: identity, 180 deg turns about each axis, tiny rotations, gimbal-near
    edge = np.array(
        [
            [1, 0, 0, 0],
            [0, 1, 0, 0],
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [np.cos(1e-9), np.sin(1e-9), 0, 0],
            [np.cos(np.pi / 4), 0, np.sin(np.pi / 4) - 1e-9, 0],
            [1e-12, 0.6, 0.8, 0.0],
        ],
        dtype=float,
    )
    return np.concatenate([att.quat_normalize(edge), q])


def same_rotation(p: np.ndarray, q: np.ndarray, tol: float = 1e-14) -> None:
    """Quaternions p and q describe the same rotation (q ~ -q)."""
    dot = np.abs(np.sum(p * q, axis=-1))
    np.testing.assert_allclose(dot, 1.0, atol=tol)


def to_scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def test_skew() -> None:
    a, b = RNG.normal(size=(2, 10, 3))
    np.testing.assert_allclose(att.skew(a) @ b[..., None], np.cross(a, b)[..., None], atol=1e-15)
    np.testing.assert_array_equal(att.skew(a), -np.swapaxes(att.skew(a), -1, -2))


def test_hamilton_product_and_composition() -> None:
    p, q = random_quats(50), random_quats(50)[::-1]
    # Hamilton: i*j = k
    np.testing.assert_array_equal(att.quat_multiply([0, 1, 0, 0], [0, 0, 1, 0]), [0, 0, 0, 1])
    # dcm(p*q) = dcm(p) dcm(q): q_nc = q_nb * q_bc
    np.testing.assert_allclose(
        att.dcm_from_quat(att.quat_multiply(p, q)),
        att.dcm_from_quat(p) @ att.dcm_from_quat(q),
        atol=1e-14,
    )
    same_rotation(att.quat_multiply(p, q), (to_scipy(p) * to_scipy(q)).as_quat()[:, [3, 0, 1, 2]])
    ident = att.quat_multiply(p, att.quat_conjugate(p))
    np.testing.assert_allclose(ident, np.broadcast_to([1.0, 0, 0, 0], ident.shape), atol=1e-15)


def test_rotate_matches_dcm_and_reference() -> None:
    q = random_quats(100)
    v = RNG.normal(size=(q.shape[0], 3))
    r = att.quat_rotate(q, v)
    np.testing.assert_allclose(r, np.einsum("nij,nj->ni", att.dcm_from_quat(q), v), atol=1e-14)
    np.testing.assert_allclose(r, to_scipy(q).apply(v), atol=1e-14)


def test_quat_dcm_round_trip() -> None:
    q = random_quats(2000)
    c = att.dcm_from_quat(q)
    np.testing.assert_allclose(c, to_scipy(q).as_matrix(), atol=1e-15)
    q2 = att.quat_from_dcm(c)
    assert np.all(q2[:, 0] >= 0)
    same_rotation(q2, q)
    np.testing.assert_allclose(att.dcm_from_quat(q2), c, atol=1e-15)


def test_euler_dcm_round_trip() -> None:
    n = 2000
    rpy = np.stack(
        [RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-1.5, 1.5, n), RNG.uniform(-np.pi, np.pi, n)],
        axis=-1,
    )
    c = att.dcm_from_euler(rpy)
    ref = Rotation.from_euler("ZYX", rpy[:, ::-1]).as_matrix()  # yaw, pitch, roll intrinsic
    np.testing.assert_allclose(c, ref, atol=1e-15)
    np.testing.assert_allclose(att.euler_from_dcm(c), rpy, atol=1e-12)
    np.testing.assert_allclose(att.euler_from_quat(att.quat_from_euler(rpy)), rpy, atol=1e-12)
    np.testing.assert_allclose(att.dcm_from_quat(att.quat_from_euler(rpy)), c, atol=1e-15)
    same_rotation(att.quat_from_euler(rpy), att.quat_from_dcm(c))


def test_euler_ranges_and_gimbal_lock() -> None:
    e = att.euler_from_dcm(att.dcm_from_euler([0.0, 0.0, np.pi]))
    assert e[2] == pytest.approx(-np.pi)  # yaw in [-pi, pi)
    e = att.euler_from_quat(att.quat_from_euler([0.3, -0.2, 2 * np.pi + 0.1]))
    np.testing.assert_allclose(e, [0.3, -0.2, 0.1], atol=1e-13)
    # pitch = 90 deg: roll/yaw not unique, but the DCM must round-trip
    c = att.dcm_from_euler([0.4, np.pi / 2, -0.3])
    np.testing.assert_allclose(att.dcm_from_euler(att.euler_from_dcm(c)), c, atol=1e-8)
    assert att.euler_from_dcm(c)[1] == pytest.approx(np.pi / 2)


def test_rotvec_round_trips() -> None:
    n = 2000
    axis = RNG.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = RNG.uniform(0, np.pi - 1e-6, n)
    ang[:6] = [0.0, 1e-15, 1e-9, 1e-4, 1e-3, 0.5]
    rv = axis * ang[:, None]
    q = att.quat_from_rotvec(rv)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    same_rotation(q, to_scipy_rv(rv))
    np.testing.assert_allclose(att.rotvec_from_quat(q), rv, atol=1e-14, rtol=1e-12)
    c = att.dcm_from_rotvec(rv)
    np.testing.assert_allclose(c, Rotation.from_rotvec(rv).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(att.rotvec_from_dcm(c), rv, atol=1e-10)  # ~1e-15 except near pi
    ok = ang < 3.0
    np.testing.assert_allclose(att.rotvec_from_dcm(c[ok]), rv[ok], atol=1e-14)


def to_scipy_rv(rv: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(rv).as_quat()[:, [3, 0, 1, 2]]


def test_small_angle_series_relative_accuracy() -> None:
    for a in (1e-14, 1e-10, 1e-6, 5e-4, 9.99e-4, 1.001e-3, 1e-2):
        rv = np.array([0.3, -0.5, 0.8]) / np.sqrt(0.98) * a
        q = att.quat_from_rotvec(rv)
        back = att.rotvec_from_quat(q)
        np.testing.assert_allclose(back, rv, rtol=1e-13, atol=0)
        c = att.dcm_from_rotvec(rv)
        np.testing.assert_allclose(
            c - np.eye(3), att.skew(rv) + 0.5 * att.skew(rv) @ att.skew(rv), atol=a**3 + 1e-16
        )


def test_rotvec_of_negative_quaternion() -> None:
    q = att.quat_from_rotvec([0.1, 0.2, -0.3])
    np.testing.assert_allclose(att.rotvec_from_quat(-q), [0.1, 0.2, -0.3], atol=1e-15)


def test_batch_shapes() -> None:
    q = att.quat_normalize(RNG.normal(size=(2, 3, 4)))
    assert att.dcm_from_quat(q).shape == (2, 3, 3, 3)
    assert att.quat_from_dcm(att.dcm_from_quat(q)).shape == (2, 3, 4)
    assert att.euler_from_quat(q).shape == (2, 3, 3)
    assert att.rotvec_from_quat(q).shape == (2, 3, 3)
    assert att.quat_rotate(q, np.ones(3)).shape == (2, 3, 3)
    np.testing.assert_array_equal(att.dcm_from_quat(q)[1, 2], att.dcm_from_quat(q[1, 2]))
