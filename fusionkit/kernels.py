"""The public, stable compiled-kernel API: numba kernels that plugins may call, from Python or from
their own ``@njit`` kernels (``from fusionkit.plugin import njit``).

Plugins import kernels from here (or as ``fusionkit.plugin.kernels``), never from
``fusionkit._jit`` (private: its layout may change between releases; the names and signatures
below will not without a deprecation). Each kernel is compiled on its first use (numba is imported
then, ``import fusionkit`` stays light) and may be called from inside another ``@njit`` kernel
before it has ever been called from Python. With ``FUSIONKIT_JIT=0`` every name here is the
plain-Python function, with the same results (``kernel.py_func`` is the plain source on both
paths). Once numba is loaded (the navigator loads it before it asks an error model for its
kernels), a name resolves to the numba dispatcher itself, so a plugin that keeps one calls
compiled code with no Python layer; before that it is the lazy kernel. All floats are float64, angles in
radians, lengths in metres, SI units throughout; nothing here uses fastmath, so a kernel gives
the same bits inline or called.

The navigation state ``nav`` is the (10,) vector ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]``
(geodetic latitude and longitude [rad], ellipsoidal height [m], NED velocity [m/s], scalar-first
``q_nb``). The 15-state error vector ``x`` is ordered
``dVn dVe dVd phiN phiE phiD wdrN wdrE wdrD dlat dlon dh BN BE BD`` (:mod:`fusionkit.nav.errormodel`).

Earth model (WGS-84; :mod:`fusionkit.nav.earth` is the numpy API over arrays)
------------------------------------------------------------------------------
``radii(lat) -> (r_m, r_p)``
    Meridian and prime-vertical radii of curvature [m] (eq. 5) at latitude ``lat`` [rad].
    Add ``h`` yourself: ``r_m + h``, ``(r_p + h) cos(lat)``.
``gravity(lat, h) -> g``
    Normal gravity [m/s^2] (Somigliana on the ellipsoid times the WGS-84 second-order height
    correction), along +D.
``ellipsoid_w2(s) -> w2`` and ``ellipsoid_w2_sin2(s2) -> w2``
    ``1 - e^2 sin^2(lat)`` from ``s = sin(lat)`` or ``s2 = sin(lat)^2`` (two spellings that may
    differ in the last bit; use either, consistently).
``radii_w2(w2) -> (r_m, r_p)``
    The radii [m] from ``w2`` (when the caller already has ``sin(lat)``).
``somigliana(s2, w) -> g0``
    Normal gravity on the ellipsoid [m/s^2], ``w = sqrt(w2)``.
``gravity_height(s2, h) -> (factor, dfactor_dh)``
    The height correction [-] and its derivative [1/m]; ``g = somigliana(s2, w) * factor``.

Attitude (scalar-first Hamilton quaternions; :mod:`fusionkit.nav.attitude` is the numpy API)
--------------------------------------------------------------------------------------------
``quat_from_rotvec(x, y, z, small2) -> (w, x, y, z)``
    Quaternion of a rotation vector [rad]; the small-angle series below ``|rv|^2 < small2``
    [rad^2] (the strapdown uses 1e-4, the error feedback 1e-6).
``rotvec_series(a2) -> (w, k)``
    The series of ``cos(a/2)`` and ``sin(a/2)/a`` in ``a2 = a^2`` [rad^2].
``quat_mul(pw, px, py, pz, qw, qx, qy, qz) -> (w, x, y, z)``
    Hamilton product ``p * q``.
``dcm_from_quat1(q) -> (3, 3)``
    ``dcm_nb`` of a unit quaternion ``q`` (4,).
``dcm_from_quat(q) -> (3, 3)``
    ``dcm_nb`` of a quaternion of any non-zero norm (divides by ``|q|^2``).

Strapdown
---------
``propagate_kernel(nav, dt, dth, dvb, out, write_out, carry, order, ratio, hold, nav_end) -> status``
    Mechanization (eqs. 1-6) over ``N`` increments: ``dt`` (N,) [s], ``dth`` / ``dvb`` (N, 3)
    body angular [rad] / velocity [m/s] increments, ``out`` (N, 10) (or (1, 10) with
    ``write_out=False``), ``carry`` (``CARRY_SIZE``,) history updated in place (zeros to start),
    ``order`` coning/sculling order 1, 2 or 4, ``ratio`` fast samples per slow update, ``hold``
    keeps ``h`` and ``vd``; ``nav_end`` (10,) receives the final state. Returns 0, or ``k + 1``
    when ``dt[k]`` is not a positive finite interval.
``CARRY_SIZE``
    Length of ``carry`` (an int).

Error-state filter
------------------
``fill_system(F, Qc, nav, f_n, qpack, vertical_gain, body_frame, full) -> None``
    Fills ``F``, ``Qc`` (15, 15) in place: the continuous error model (eq. 9, corrected) at
    ``nav``, specific force ``f_n`` (3,) NED [m/s^2], ``qpack`` (5, 3) per-axis noise figures
    (gyro / accelerometer white-noise PSD, drift / bias driving PSD, drift ``beta`` [1/s]).
``discretize_taylor(F, Qc, dt, order) -> (Phi, Qd, S)``
    (n, n) each: transition matrix, discrete process noise and the held-input matrix over
    ``dt`` [s], Taylor series to ``order``.
``epoch_step(x, P, Phi, Qd, z, H, R, gate_threshold) -> (x, P, shock, accepted)``
    Prediction ``x- = Phi x``, ``P- = Phi P Phi' + Qd``, then the gated (eq. 12) Joseph update
    with ``z`` (m,), ``H`` (m, n), ``R`` (m, m); ``m = 0`` predicts only; ``shock`` is the
    normalised innovation squared (``inf`` for a non-positive-definite innovation covariance).
``correct_nav(nav, x) -> nav``
    Feeds the navigation errors of ``x`` (15,) back into ``nav`` (eqs. 14-15, tilt reset); a
    new (10,) array.

Navigation loop
---------------
``compensate_increments(dt, gyro, acc, i0, i1, gyro_bias, acc_bias, dtheta, dvel, stats) -> None``
    Bias-compensated increments of samples ``i0..i1-1`` (``gyro`` [rad/s], ``acc`` [m/s^2]
    (N, 3)) into ``dtheta``, ``dvel`` (i1 - i0, 3); accumulates ``stats`` (10,) (see the kernel's
    docstring for the slots).
``epoch_prep(nav, stats, f_b, gyro_still, acc_still) -> (dcm_nb, f_n, still)``
    ``dcm_nb`` (3, 3), mean specific force in NED ``f_n`` (3,) [m/s^2] and the standstill flag
    of a block; ``f_b`` (3,) updated in place to the block mean.
``reset_core_states(x, gyro_cal, acc_cal) -> None``
    After feedback: zeroes the navigation errors of ``x`` and moves the gyro (6:9) and
    accelerometer (12:15) estimates into ``gyro_cal``, ``acc_cal`` (3,) in place.
"""

from __future__ import annotations

import importlib
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the real objects are resolved lazily by __getattr__ (numba dispatchers)
    pass

#: Where each public name lives (private modules).
_HOME = {
    **dict.fromkeys(
        (
            "dcm_from_quat",
            "dcm_from_quat1",
            "ellipsoid_w2",
            "ellipsoid_w2_sin2",
            "gravity",
            "gravity_height",
            "quat_from_rotvec",
            "quat_mul",
            "radii",
            "radii_w2",
            "rotvec_series",
            "somigliana",
        ),
        "fusionkit._jit.geo",
    ),
    **dict.fromkeys(
        ("fill_system", "discretize_taylor", "epoch_step", "correct_nav"), "fusionkit._jit.kalman"
    ),
    **dict.fromkeys(("compensate_increments", "epoch_prep", "reset_core_states"), "fusionkit._jit.navigator"),
    **dict.fromkeys(("CARRY_SIZE", "propagate_kernel"), "fusionkit._jit.strapdown"),
}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> Any:
    """The kernel ``name``: its numba dispatcher (the plain function with ``FUSIONKIT_JIT=0``)."""
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    obj = getattr(importlib.import_module(home), name)
    make = getattr(obj, "dispatcher", None)  # fusionkit._jit.njit's lazy wrapper
    if make is not None:
        if "numba" not in sys.modules:
            # stay light (a plugin imported at every command): the lazy kernel, callable from
            # Python and from numba code; it puts its dispatcher here once compiled
            return obj
        obj = make()
    globals()[name] = obj  # resolved once
    return obj


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
