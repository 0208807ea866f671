"""WGS-84 Earth model: known values, internal consistency, round trips."""

from __future__ import annotations

import numpy as np
import pytest

from fusionkit.nav import attitude as att
from fusionkit.nav import earth

RNG = np.random.default_rng(20240613)


def test_constants() -> None:
    assert earth.E2_WGS84 == pytest.approx(0.00669437999014, rel=1e-12)
    assert earth.B_WGS84 == pytest.approx(6356752.314245, abs=1e-6)
    assert earth.OMEGA_IE == 7.292115e-5


def test_radii_known_values() -> None:
    a, e2 = earth.A_WGS84, earth.E2_WGS84
    r_m, r_p = earth.radii(0.0)
    assert r_m == pytest.approx(a * (1 - e2), rel=1e-15)  # 6335439.327 m
    assert r_p == pytest.approx(a, rel=1e-15)
    r_m, r_p = earth.radii(np.pi / 2)
    polar = a / np.sqrt(1 - e2)  # 6399593.626 m, both radii equal at the pole
    assert r_m == pytest.approx(polar, rel=1e-14)
    assert r_p == pytest.approx(polar, rel=1e-14)


def test_radii_are_curvatures_of_the_ellipsoid() -> None:
    """R_M + h = |d r_e / d lat|, (R_P + h) cos(lat) = |d r_e / d lon| (eq. 5 from geometry)."""
    lat = RNG.uniform(-1.4, 1.4, 50)
    lon = RNG.uniform(-3, 3, 50)
    h = RNG.uniform(-100, 5000, 50)
    d = 1e-6
    r_m, r_p = earth.radii(lat)
    dlat = (earth.lla_to_ecef(lat + d, lon, h) - earth.lla_to_ecef(lat - d, lon, h)) / (2 * d)
    dlon = (earth.lla_to_ecef(lat, lon + d, h) - earth.lla_to_ecef(lat, lon - d, h)) / (2 * d)
    np.testing.assert_allclose(np.linalg.norm(dlat, axis=-1), r_m + h, rtol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(dlon, axis=-1), (r_p + h) * np.cos(lat), rtol=1e-8)


def test_gravity_known_values() -> None:
    assert earth.gravity(0.0, 0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert earth.gravity(np.pi / 2, 0.0) == pytest.approx(9.8321849378, abs=1e-10)
    assert earth.gravity(-np.pi / 2, 0.0) == pytest.approx(9.8321849378, abs=1e-10)
    # Against the independent series form of Somigliana's formula (accurate to ~1e-7 m/s^2):
    # g = g_e (1 + 0.0053024 sin^2 lat - 0.0000058 sin^2 2 lat)
    lat = np.radians(np.arange(-90.0, 90.1, 7.5))
    series = 9.7803253359 * (1 + 0.0053024 * np.sin(lat) ** 2 - 0.0000058 * np.sin(2 * lat) ** 2)
    np.testing.assert_allclose(earth.gravity(lat, 0.0), series, atol=2e-6)


def test_gravity_height_gradient_is_free_air() -> None:
    # free-air gradient ~ -0.3086 mGal/m = -3.086e-6 1/s^2, i.e. about -2 g / R
    lat = np.radians(45.0)
    grad = (earth.gravity(lat, 10.0) - earth.gravity(lat, -10.0)) / 20.0
    assert grad == pytest.approx(-3.086e-6, rel=2e-3)
    g_n = earth.gravity_n([0.1, 0.2], [0.0, 100.0])
    assert g_n.shape == (2, 3)
    np.testing.assert_array_equal(g_n[:, :2], 0.0)
    np.testing.assert_allclose(g_n[:, 2], earth.gravity([0.1, 0.2], [0.0, 100.0]), rtol=0)


def test_omega_ie_n() -> None:
    lat = np.radians([0.0, 45.0, 90.0, -30.0])
    w = earth.omega_ie_n(lat)
    np.testing.assert_allclose(np.linalg.norm(w, axis=-1), earth.OMEGA_IE, rtol=1e-15)
    np.testing.assert_allclose(w[1], earth.OMEGA_IE * np.array([np.sqrt(0.5), 0, -np.sqrt(0.5)]))
    # The same vector as C_ne applied to ECEF [0, 0, w_e].
    lon = RNG.uniform(-3, 3, 4)
    c_ne = earth.dcm_ecef_to_ned(lat, lon)
    np.testing.assert_allclose(w, c_ne @ np.array([0, 0, earth.OMEGA_IE]), atol=1e-20)


def test_omega_en_n_is_the_rate_of_the_ned_frame() -> None:
    """omega_en_n (eq. 4, D component -V_E tan(lat)/(R_P+h)) equals the rotation rate of
    C_ne along a moving point, by finite differences of the exact frame."""
    for _ in range(20):
        lat = RNG.uniform(-1.3, 1.3)
        lon = RNG.uniform(-3, 3)
        h = RNG.uniform(0, 3000)
        v = RNG.normal(0, 50, 3)
        dt = 1e-3
        r_m, r_p = earth.radii(lat)

        def pos(s: float, lat=lat, lon=lon, h=h, v=v, r_m=r_m, r_p=r_p) -> tuple[float, float]:  # noqa: ANN001
            return (lat + v[0] / (r_m + h) * s, lon + v[1] / ((r_p + h) * np.cos(lat)) * s)

        c0 = earth.dcm_ecef_to_ned(*pos(-dt))
        c1 = earth.dcm_ecef_to_ned(*pos(dt))
        # C_n1n0 = C_ne(t1) C_en(t0) = I - [omega_en_n x] (2 dt)
        rv = att.rotvec_from_dcm(c1 @ c0.T)
        expected = -earth.omega_en_n(lat, h, v) * 2 * dt
        np.testing.assert_allclose(rv, expected, atol=1e-12 * 2 * dt * 1e3 + 1e-14)


def test_omega_en_east_motion_sign() -> None:
    w = earth.omega_en_n(np.radians(45.0), 0.0, [0.0, 10.0, 0.0])
    assert w[0] > 0 and w[2] < 0 and w[1] == 0
    assert w[2] == pytest.approx(-w[0] * np.tan(np.radians(45.0)), rel=1e-15)


def test_ecef_known_points() -> None:
    np.testing.assert_allclose(earth.lla_to_ecef(0.0, 0.0, 0.0), [earth.A_WGS84, 0, 0])
    np.testing.assert_allclose(
        earth.lla_to_ecef(np.pi / 2, 1.0, 10.0), [0, 0, earth.B_WGS84 + 10.0], atol=1e-9
    )
    lat, lon, h = earth.ecef_to_lla([0.0, 0.0, -earth.B_WGS84 - 5.0])
    assert lat == pytest.approx(-np.pi / 2) and h == pytest.approx(5.0, abs=1e-6)


def test_ecef_round_trip_mm() -> None:
    n = 20000
    lat = RNG.uniform(-np.pi / 2, np.pi / 2, n)
    lat[:4] = [np.pi / 2, -np.pi / 2, 0.0, 1e-12]
    lon = RNG.uniform(-np.pi, np.pi, n)
    h = RNG.uniform(-10e3, 1e6, n)
    la, lo, hh = earth.ecef_to_lla(earth.lla_to_ecef(lat, lon, h))
    assert np.abs(hh - h).max() < 1e-6  # far below the required millimetre
    assert np.abs(la - lat).max() < 1e-12  # ~6 micrometres
    dlon = np.angle(np.exp(1j * (lo - lon)))[4:] * np.cos(lat[4:])
    assert np.abs(dlon).max() < 1e-12
    xyz = RNG.normal(0, 4e6, (5000, 3))
    xyz *= (6.4e6 + RNG.uniform(-1e4, 1e5, 5000))[:, None] / np.linalg.norm(xyz, axis=1)[:, None]
    back = earth.lla_to_ecef(*earth.ecef_to_lla(xyz))
    assert np.abs(back - xyz).max() < 1e-3 * 1e-3


def test_dcm_ecef_to_ned() -> None:
    lat = RNG.uniform(-1.5, 1.5, 100)
    lon = RNG.uniform(-3, 3, 100)
    c = earth.dcm_ecef_to_ned(lat, lon)
    np.testing.assert_allclose(
        c @ np.swapaxes(c, -1, -2), np.broadcast_to(np.eye(3), c.shape), atol=1e-15
    )
    np.testing.assert_allclose(np.linalg.det(c), 1.0, atol=1e-14)
    # N = direction of increasing latitude, E = increasing longitude, D = down the normal.
    d = 1e-6
    north = earth.lla_to_ecef(lat + d, lon, 0.0) - earth.lla_to_ecef(lat - d, lon, 0.0)
    east = earth.lla_to_ecef(lat, lon + d, 0.0) - earth.lla_to_ecef(lat, lon - d, 0.0)
    down = earth.lla_to_ecef(lat, lon, -1.0) - earth.lla_to_ecef(lat, lon, 1.0)
    for row, vec in ((0, north), (1, east), (2, down)):
        u = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
        np.testing.assert_allclose(c[:, row, :], u, atol=1e-8)


def test_lla_ned_round_trip_and_small_difference_form() -> None:
    lat0, lon0, h0 = np.radians(44.8), np.radians(20.4), 120.0
    ned = RNG.normal(0, 2000, (500, 3))
    lat, lon, h = earth.ned_to_lla(ned, lat0, lon0, h0)
    back = earth.lla_to_ned(lat, lon, h, lat0, lon0, h0)
    np.testing.assert_allclose(back, ned, atol=1e-6)
    # First-order form agrees with the exact one to second order in the offset.
    small = RNG.normal(0, 1.0, (500, 3))
    lat, lon, h = earth.ned_to_lla(small, lat0, lon0, h0)
    approx = earth.dlla_to_ned(lat - lat0, lon - lon0, h - h0, lat0, h0)
    assert np.abs(approx - small).max() < 1e-5
    dlat, dlon, dh = earth.ned_to_dlla(approx, lat0, h0)
    np.testing.assert_allclose(dlat, lat - lat0, rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(dlon, lon - lon0, rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(dh, h - h0, rtol=1e-12, atol=1e-12)


def test_broadcasting_scalar_equals_batch() -> None:
    lat = RNG.uniform(-1, 1, (4, 5))
    h = RNG.uniform(0, 100, (4, 5))
    v = RNG.normal(0, 10, (4, 5, 3))
    batch = earth.omega_en_n(lat, h, v)
    assert batch.shape == (4, 5, 3)
    np.testing.assert_array_equal(batch[2, 3], earth.omega_en_n(lat[2, 3], h[2, 3], v[2, 3]))
    assert earth.gravity(lat, h).shape == (4, 5)
    assert earth.lla_to_ecef(lat, 0.1, h).shape == (4, 5, 3)
    assert earth.dcm_ecef_to_ned(lat, 0.2).shape == (4, 5, 3, 3)
