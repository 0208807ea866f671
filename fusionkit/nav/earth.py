"""WGS-84 Earth model: radii, normal gravity, Earth and transport rates, position conversions.

Every function accepts scalars or arrays and broadcasts over leading axes;
vector results carry a trailing axis of 3 (NED or ECEF components).

Models
------
Radii (eq. 5)
    Meridian ``R_M = a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2)`` and prime vertical
    ``R_P = a / (1 - e^2 sin^2 lat)^(1/2)``.
Normal gravity
    WGS-84 Somigliana closed formula on the ellipsoid, with the WGS-84
    second-order free-air height correction (NIMA TR8350.2, eqs. 4-1 and 4-3).
    It includes the centrifugal term and points along the ellipsoid normal
    (``+D`` in NED), so it is the ``g`` of eq. 4 and eq. 6.
Rates (eq. 4)
    ``omega_ie_n = [w_e cos lat, 0, -w_e sin lat]`` and
    ``omega_en_n = [V_E/(R_P+h), -V_N/(R_M+h), -V_E tan(lat)/(R_P+h)]``; the
    paper prints the D component with the wrong sign (docs/paper-errata.md, 2).
Positions
    Geodetic ``(lat, lon, h)`` in radians and metres, ECEF in metres, local NED
    relative to a reference point (exact, through ECEF).

Examples
--------
>>> import numpy as np
>>> from fusionkit.nav import earth
>>> round(float(earth.gravity(0.0, 0.0)), 10)
9.7803253359
>>> xyz = earth.lla_to_ecef(np.radians(45.0), np.radians(20.0), 100.0)
>>> lat, lon, h = earth.ecef_to_lla(xyz)
>>> bool(abs(h - 100.0) < 1e-6)
True
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "A_WGS84",
    "B_WGS84",
    "E2_WGS84",
    "EP2_WGS84",
    "F_WGS84",
    "GM_WGS84",
    "G_EQUATOR",
    "G_POLE",
    "K_SOMIGLIANA",
    "M_WGS84",
    "OMEGA_IE",
    "dcm_ecef_to_ned",
    "dlla_to_ned",
    "ecef_to_lla",
    "gravity",
    "gravity_n",
    "lla_to_ecef",
    "lla_to_ned",
    "ned_to_dlla",
    "ned_to_lla",
    "omega_en_n",
    "omega_ie_n",
    "radii",
]

from fusionkit._jit import geo as _geo  # noqa: E402 - the compiled kernels' sources
from fusionkit._jit import plain  # noqa: E402
from fusionkit.constants import (  # noqa: E402 - the one home of the WGS-84 figures
    A_WGS84,
    B_WGS84,
    E2_WGS84,
    EP2_WGS84,
    F_WGS84,
    G_EQUATOR,
    G_POLE,
    GM_WGS84,
    K_SOMIGLIANA,
    M_WGS84,
    OMEGA_IE,
)

# The compiled kernels' arithmetic-only sources, which broadcast over arrays: one implementation
# of the radii and normal gravity for the kernels and this numpy API (fusionkit._jit.geo).
_ellipsoid_w2 = plain(_geo.ellipsoid_w2)
_ellipsoid_w2_sin2 = plain(_geo.ellipsoid_w2_sin2)
_radii_w2 = plain(_geo.radii_w2)
_somigliana = plain(_geo.somigliana)
_gravity_height = plain(_geo.gravity_height)


def _f(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def radii(lat_rad: Any) -> tuple[np.ndarray, np.ndarray]:
    """Meridian and prime-vertical radii of curvature (eq. 5).

    Parameters
    ----------
    lat_rad : array_like, shape (...)
        Geodetic latitude [rad].

    Returns
    -------
    r_m : ndarray, shape (...)
        Meridian radius ``R_M`` [m] (north-south curvature).
    r_p : ndarray, shape (...)
        Prime-vertical radius ``R_P`` [m] (east-west curvature).
    """
    return _radii_w2(_ellipsoid_w2(np.sin(_f(lat_rad))))


def gravity(lat_rad: Any, h_m: Any) -> np.ndarray:
    """Magnitude of WGS-84 normal gravity [m/s^2].

    Somigliana's closed formula on the ellipsoid,
    ``g0 = g_e (1 + k sin^2 lat) / sqrt(1 - e^2 sin^2 lat)``, times the WGS-84
    second-order height correction
    ``1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2``.

    Parameters
    ----------
    lat_rad : array_like, shape (...)
        Geodetic latitude [rad].
    h_m : array_like, shape (...)
        Ellipsoidal height [m] (valid for the lower atmosphere, |h| << a).

    Returns
    -------
    ndarray, shape (...)
        Normal gravity (gravitation plus centrifugal) along the ellipsoid normal [m/s^2].
    """
    s2 = np.sin(_f(lat_rad)) ** 2
    g0 = _somigliana(s2, np.sqrt(_ellipsoid_w2_sin2(s2)))
    return g0 * _gravity_height(s2, _f(h_m))[0]


def gravity_n(lat_rad: Any, h_m: Any) -> np.ndarray:
    """Normal gravity vector in NED, ``[0, 0, g]`` (eq. 4's ``g^N``).

    Parameters
    ----------
    lat_rad, h_m : array_like, shape (...)
        Geodetic latitude [rad] and ellipsoidal height [m].

    Returns
    -------
    ndarray, shape (..., 3)
        ``g_n`` [m/s^2], NED.
    """
    g = gravity(lat_rad, h_m)
    out = np.zeros(g.shape + (3,))
    out[..., 2] = g
    return out


def omega_ie_n(lat_rad: Any) -> np.ndarray:
    """Earth rate resolved in NED, ``[w_e cos lat, 0, -w_e sin lat]`` (eq. 4).

    Parameters
    ----------
    lat_rad : array_like, shape (...)
        Geodetic latitude [rad].

    Returns
    -------
    ndarray, shape (..., 3)
        ``omega_ie_n`` [rad/s].
    """
    lat = _f(lat_rad)
    out = np.zeros(lat.shape + (3,))
    out[..., 0] = OMEGA_IE * np.cos(lat)
    out[..., 2] = -OMEGA_IE * np.sin(lat)
    return out


def omega_en_n(lat_rad: Any, h_m: Any, vel_n: Any) -> np.ndarray:
    """Transport rate of the NED frame relative to the Earth (eq. 4, corrected D sign).

    ``omega_en_n = [V_E/(R_P+h), -V_N/(R_M+h), -V_E tan(lat)/(R_P+h)]``.

    Parameters
    ----------
    lat_rad, h_m : array_like, shape (...)
        Geodetic latitude [rad] and ellipsoidal height [m].
    vel_n : array_like, shape (..., 3)
        Velocity relative to the Earth, NED [m/s].

    Returns
    -------
    ndarray, shape (..., 3)
        ``omega_en_n`` [rad/s].
    """
    lat = _f(lat_rad)
    h = _f(h_m)
    v = _f(vel_n)
    r_m, r_p = radii(lat)
    vn = v[..., 0]
    ve = v[..., 1]
    shape = np.broadcast_shapes(lat.shape, h.shape, vn.shape)
    out = np.empty(shape + (3,))
    out[..., 0] = ve / (r_p + h)
    out[..., 1] = -vn / (r_m + h)
    out[..., 2] = -ve * np.tan(lat) / (r_p + h)
    return out


def lla_to_ecef(lat_rad: Any, lon_rad: Any, h_m: Any) -> np.ndarray:
    """Geodetic to ECEF coordinates.

    Parameters
    ----------
    lat_rad, lon_rad, h_m : array_like, shape (...)
        Geodetic latitude, longitude [rad], ellipsoidal height [m].

    Returns
    -------
    ndarray, shape (..., 3)
        ECEF position ``[x, y, z]`` [m].
    """
    lat = _f(lat_rad)
    lon = _f(lon_rad)
    h = _f(h_m)
    _, r_p = radii(lat)
    cl = np.cos(lat)
    shape = np.broadcast_shapes(lat.shape, lon.shape, h.shape)
    out = np.empty(shape + (3,))
    out[..., 0] = (r_p + h) * cl * np.cos(lon)
    out[..., 1] = (r_p + h) * cl * np.sin(lon)
    out[..., 2] = (r_p * (1.0 - E2_WGS84) + h) * np.sin(lat)
    return out


def ecef_to_lla(xyz: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF to geodetic coordinates, exact (Heikkinen's closed form plus one refinement step).

    Accurate to well below a millimetre (and 1e-11 rad) for any point outside
    a few kilometres of the Earth's centre.

    Parameters
    ----------
    xyz : array_like, shape (..., 3)
        ECEF position [m].

    Returns
    -------
    lat_rad, lon_rad, h_m : ndarray, shape (...)
        Geodetic latitude in [-pi/2, pi/2], longitude in (-pi, pi] [rad],
        ellipsoidal height [m].
    """
    p_xyz = _f(xyz)
    x = p_xyz[..., 0]
    y = p_xyz[..., 1]
    z = p_xyz[..., 2]
    a = A_WGS84
    b = B_WGS84
    e2 = E2_WGS84
    p = np.hypot(x, y)
    # Heikkinen (1982) / Zhu (1993) closed form.
    ff = 54.0 * b * b * z * z
    gg = p * p + (1.0 - e2) * z * z - e2 * (a * a - b * b)
    c = e2 * e2 * ff * p * p / (gg * gg * gg)
    s = np.cbrt(1.0 + c + np.sqrt(c * c + 2.0 * c))
    k = s + 1.0 / s + 1.0
    pp = ff / (3.0 * k * k * gg * gg)
    q = np.sqrt(1.0 + 2.0 * e2 * e2 * pp)
    arg = (
        0.5 * a * a * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z * z / (q * (1.0 + q)) - 0.5 * pp * p * p
    )
    r0 = -(pp * e2 * p) / (1.0 + q) + np.sqrt(np.maximum(arg, 0.0))
    vv = np.sqrt((p - e2 * r0) ** 2 + (1.0 - e2) * z * z)
    z0 = b * b * z / (a * vv)
    lat = np.arctan2(z + EP2_WGS84 * z0, p)
    # One fixed-point step of tan(lat) = (z + e2 R_P(lat) sin(lat)) / p (contraction ~e2)
    # removes the closed form's rounding; it is well conditioned at the poles too.
    sl = np.sin(lat)
    r_p = a / np.sqrt(1.0 - e2 * sl * sl)
    lat = np.arctan2(z + e2 * r_p * sl, p)
    sl = np.sin(lat)
    cl = np.cos(lat)
    r_p = a / np.sqrt(1.0 - e2 * sl * sl)
    # Height along the normal: use whichever projection is better conditioned.
    h = np.where(
        np.abs(cl) > 0.5,
        p / np.where(cl == 0.0, 1.0, cl) - r_p,
        z / np.where(sl == 0.0, 1.0, sl) - r_p * (1.0 - e2),
    )
    lon = np.arctan2(y, x)
    return lat, lon, h


def dcm_ecef_to_ned(lat_rad: Any, lon_rad: Any) -> np.ndarray:
    """Direction cosine matrix ``C_ne`` mapping ECEF vectors to NED: ``v_n = C_ne @ v_e``.

    Parameters
    ----------
    lat_rad, lon_rad : array_like, shape (...)
        Geodetic latitude and longitude of the NED origin [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``dcm_ne``.
    """
    lat = _f(lat_rad)
    lon = _f(lon_rad)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    shape = np.broadcast_shapes(lat.shape, lon.shape)
    c = np.empty(shape + (3, 3))
    c[..., 0, 0] = -sl * co
    c[..., 0, 1] = -sl * so
    c[..., 0, 2] = cl
    c[..., 1, 0] = -so
    c[..., 1, 1] = co
    c[..., 1, 2] = 0.0
    c[..., 2, 0] = -cl * co
    c[..., 2, 1] = -cl * so
    c[..., 2, 2] = -sl
    return c


def lla_to_ned(
    lat_rad: Any, lon_rad: Any, h_m: Any, lat0_rad: Any, lon0_rad: Any, h0_m: Any
) -> np.ndarray:
    """Local NED coordinates of points relative to a reference point (exact, via ECEF).

    Parameters
    ----------
    lat_rad, lon_rad, h_m : array_like, shape (...)
        Geodetic coordinates of the points [rad, rad, m].
    lat0_rad, lon0_rad, h0_m : array_like, shape (...)
        The reference point (origin of the local NED frame).

    Returns
    -------
    ndarray, shape (..., 3)
        ``[north, east, down]`` [m] in the NED frame at the reference point.
    """
    d_e = lla_to_ecef(lat_rad, lon_rad, h_m) - lla_to_ecef(lat0_rad, lon0_rad, h0_m)
    c_ne = dcm_ecef_to_ned(lat0_rad, lon0_rad)
    return np.einsum("...ij,...j->...i", c_ne, d_e)


def ned_to_lla(
    ned: Any, lat0_rad: Any, lon0_rad: Any, h0_m: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geodetic coordinates of local NED points (inverse of :func:`lla_to_ned`, exact).

    Parameters
    ----------
    ned : array_like, shape (..., 3)
        ``[north, east, down]`` [m] relative to the reference point.
    lat0_rad, lon0_rad, h0_m : array_like, shape (...)
        The reference point.

    Returns
    -------
    lat_rad, lon_rad, h_m : ndarray, shape (...)
    """
    c_ne = dcm_ecef_to_ned(lat0_rad, lon0_rad)
    d_e = np.einsum("...ji,...j->...i", c_ne, _f(ned))
    return ecef_to_lla(lla_to_ecef(lat0_rad, lon0_rad, h0_m) + d_e)


def dlla_to_ned(dlat_rad: Any, dlon_rad: Any, dh_m: Any, lat_rad: Any, h_m: Any) -> np.ndarray:
    """Small geodetic differences to NED metres (first order).

    ``N = dlat (R_M + h)``, ``E = dlon (R_P + h) cos(lat)``, ``D = -dh``.

    Parameters
    ----------
    dlat_rad, dlon_rad, dh_m : array_like, shape (...)
        Differences of latitude, longitude [rad] and height [m].
    lat_rad, h_m : array_like, shape (...)
        Where the differences are taken.

    Returns
    -------
    ndarray, shape (..., 3)
        ``[dN, dE, dD]`` [m].
    """
    lat = _f(lat_rad)
    h = _f(h_m)
    r_m, r_p = radii(lat)
    dn = _f(dlat_rad) * (r_m + h)
    de = _f(dlon_rad) * (r_p + h) * np.cos(lat)
    dd = -_f(dh_m)
    shape = np.broadcast_shapes(dn.shape, de.shape, dd.shape)
    out = np.empty(shape + (3,))
    out[..., 0] = dn
    out[..., 1] = de
    out[..., 2] = dd
    return out


def ned_to_dlla(d_ned: Any, lat_rad: Any, h_m: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`dlla_to_ned`: small NED offsets [m] to ``(dlat, dlon, dh)``.

    Parameters
    ----------
    d_ned : array_like, shape (..., 3)
        ``[dN, dE, dD]`` [m].
    lat_rad, h_m : array_like, shape (...)
        Where the offsets are taken.

    Returns
    -------
    dlat_rad, dlon_rad, dh_m : ndarray, shape (...)
    """
    d = _f(d_ned)
    lat = _f(lat_rad)
    h = _f(h_m)
    r_m, r_p = radii(lat)
    return d[..., 0] / (r_m + h), d[..., 1] / ((r_p + h) * np.cos(lat)), -d[..., 2]
