"""Physical constants, defined once: WGS-84 and standard gravity.

The bottom of the package (it imports nothing), so that compiled kernels, the numpy
Earth model (:mod:`fusionkit.nav.earth`, which re-exports these) and plugins share
one set of figures.
"""

from __future__ import annotations

#: WGS-84 semi-major axis [m].
A_WGS84: float = 6378137.0
#: WGS-84 flattening [-].
F_WGS84: float = 1.0 / 298.257223563
#: WGS-84 semi-minor axis [m].
B_WGS84: float = A_WGS84 * (1.0 - F_WGS84)
#: WGS-84 first eccentricity squared, ``f (2 - f)`` [-] (eq. 5's ``e^2`` = 0.00669438).
E2_WGS84: float = F_WGS84 * (2.0 - F_WGS84)
#: WGS-84 second eccentricity squared, ``e^2 / (1 - e^2)`` [-].
EP2_WGS84: float = E2_WGS84 / (1.0 - E2_WGS84)
#: Earth rotation rate relative to inertial space [rad/s] (eq. 4's ``w_e``).
OMEGA_IE: float = 7.292115e-5
#: WGS-84 geocentric gravitational constant (with atmosphere) [m^3/s^2].
GM_WGS84: float = 3.986004418e14
#: WGS-84 normal gravity at the equator on the ellipsoid [m/s^2].
G_EQUATOR: float = 9.7803253359
#: WGS-84 normal gravity at the poles on the ellipsoid [m/s^2].
G_POLE: float = 9.8321849378
#: Somigliana constant ``k = b g_p / (a g_e) - 1`` [-].
K_SOMIGLIANA: float = B_WGS84 * G_POLE / (A_WGS84 * G_EQUATOR) - 1.0
#: ``m = w^2 a^2 b / GM`` of the WGS-84 height correction [-].
M_WGS84: float = OMEGA_IE**2 * A_WGS84**2 * B_WGS84 / GM_WGS84
#: Standard gravity [m/s^2] (CGPM 1901): the unit of ``g`` and ``mg`` in datasheets and configs.
G0: float = 9.80665
