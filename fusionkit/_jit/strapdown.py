"""Compiled strapdown kernel (eqs. 1-6); the public API is :mod:`fusionkit.nav.strapdown`.

One function, :func:`propagate_kernel`, written as an explicit scalar loop over
float64 arrays so that numba compiles it to straight-line code. With
``FUSIONKIT_JIT=0`` (or through ``propagate_kernel.py_func``) the same source
runs as plain Python: that is the reference path the tests compare against.

The algorithm, its coefficients and the carry layout are documented in
``docs/strapdown.md`` and in :mod:`fusionkit.nav.strapdown`.
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit import njit
from fusionkit._jit.geo import (
    ellipsoid_w2,
    gravity_height,
    quat_from_rotvec,
    quat_mul,
    radii_w2,
    somigliana,
)
from fusionkit.constants import A_WGS84, OMEGA_IE

#: Length of the carry vector (multi-sample history and slow-rate terms).
CARRY_SIZE = 40

# Carry layout (indices into the float64 carry vector).
C_INIT = 0  # 1.0 once the slow-rate terms have been computed
C_NG = 1  # samples already processed in the current slow (dt_l) group
C_HA = 2  # 3 previous angular increments, newest first (9 values)
C_HV = 11  # 3 previous velocity increments, newest first (9 values)
C_WIN = 20  # omega_in_n held over the group [rad/s] (3)
C_ACG = 23  # g_n - (2 omega_ie_n + omega_en_n) x V_mid held over the group [m/s^2] (3)
C_IRM = 26  # 1 / (R_M + h) at mid-group [1/m]
C_IRPC = 27  # 1 / ((R_P + h) cos lat) at mid-group [1/m]
C_VGS = 28  # velocity at the start of the current group (3)
C_EL = 31  # time elapsed in the current group [s]
C_ACC = 32  # NED acceleration estimated over the previous group [m/s^2] (3)
C_HACC = 35  # 1.0 when C_ACC is valid

#: Below this squared rotation angle [rad^2] the quaternion exponential uses its series.
SMALL2 = 1e-4

# Sliding ("current plus previous samples") coning/sculling coefficients c_j for
# phi_k = a_k + (sum_j c_j a_{k-j}) x a_k; see docs/strapdown.md for the derivation.
CONE2_1 = 1.0 / 12.0
CONE4_1 = 113.0 / 840.0
CONE4_2 = -13.0 / 420.0
CONE4_3 = 1.0 / 280.0


@njit
def propagate_kernel(  # noqa: C901, PLR0912, PLR0915 - one flat loop on purpose (speed)
    nav: np.ndarray,
    dt: np.ndarray,
    dth: np.ndarray,
    dvb: np.ndarray,
    out: np.ndarray,
    write_out: bool,
    carry: np.ndarray,
    order: int,
    ratio: int,
    hold: bool,
    nav_end: np.ndarray,
) -> int:
    """Propagate ``nav`` over ``N`` IMU increments; returns 0, or ``k + 1`` if ``dt[k]`` is bad.

    Parameters
    ----------
    nav : (10,) start state ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]``.
    dt : (N,) sample intervals [s], must be > 0.
    dth, dvb : (N, 3) angular [rad] and velocity [m/s] increments, body frame.
    out : (N, 10) or (1, 10) output rows (written only when ``write_out``).
    carry : (CARRY_SIZE,) history and slow-rate terms, updated in place.
    order : coning/sculling order 1, 2 or 4.
    ratio : fast samples per slow (Earth/Coriolis/gravity) update, >= 1.
    hold : keep ``h`` and ``vd`` fixed.
    nav_end : (10,) receives the final state.
    """
    if order == 4:
        c1 = CONE4_1
        c2 = CONE4_2
        c3 = CONE4_3
    elif order == 2:
        c1 = CONE2_1
        c2 = 0.0
        c3 = 0.0
    else:
        c1 = 0.0
        c2 = 0.0
        c3 = 0.0

    lat = nav[0]
    lon = nav[1]
    h = nav[2]
    vn = nav[3]
    ve = nav[4]
    vd = nav[5]
    qw = nav[6]
    qx = nav[7]
    qy = nav[8]
    qz = nav[9]

    init = carry[C_INIT]
    ng = int(carry[C_NG])
    a1x = carry[C_HA + 0]
    a1y = carry[C_HA + 1]
    a1z = carry[C_HA + 2]
    a2x = carry[C_HA + 3]
    a2y = carry[C_HA + 4]
    a2z = carry[C_HA + 5]
    a3x = carry[C_HA + 6]
    a3y = carry[C_HA + 7]
    a3z = carry[C_HA + 8]
    v1x = carry[C_HV + 0]
    v1y = carry[C_HV + 1]
    v1z = carry[C_HV + 2]
    v2x = carry[C_HV + 3]
    v2y = carry[C_HV + 4]
    v2z = carry[C_HV + 5]
    v3x = carry[C_HV + 6]
    v3y = carry[C_HV + 7]
    v3z = carry[C_HV + 8]
    win_n = carry[C_WIN + 0]
    win_e = carry[C_WIN + 1]
    win_d = carry[C_WIN + 2]
    acg_n = carry[C_ACG + 0]
    acg_e = carry[C_ACG + 1]
    acg_d = carry[C_ACG + 2]
    irm = carry[C_IRM]
    irpc = carry[C_IRPC]
    vgs_n = carry[C_VGS + 0]
    vgs_e = carry[C_VGS + 1]
    vgs_d = carry[C_VGS + 2]
    el = carry[C_EL]
    acc_n = carry[C_ACC + 0]
    acc_e = carry[C_ACC + 1]
    acc_d = carry[C_ACC + 2]
    hacc = carry[C_HACC]

    n = dt.shape[0]
    status = 0
    for k in range(n):
        dtk = dt[k]
        if not (dtk > 0.0 and dtk < 1e30):
            status = k + 1
            break

        # ---- slow rate (dt_l): Earth, transport, Coriolis and gravity terms (eqs. 4-6) ----
        if init == 0.0 or ng == 0:
            if init != 0.0 and el > 0.0:
                acc_n = (vn - vgs_n) / el
                acc_e = (ve - vgs_e) / el
                acc_d = (vd - vgs_d) / el
                hacc = 1.0
            vgs_n = vn
            vgs_e = ve
            vgs_d = vd
            el = 0.0
            half = 0.5 * ratio * dtk
            if init == 0.0:
                irm = 1.0 / A_WGS84
            # V and position extrapolated to the middle of the group (eq. 6 reading).
            if hacc != 0.0:
                vmn = vn + acc_n * half
                vme = ve + acc_e * half
                vmd = vd + acc_d * half
            else:
                vmn = vn
                vme = ve
                vmd = vd
            if hold:
                vmd = vd
                hm = h
            else:
                hm = h - vd * half
            latm = lat + vn * half * irm
            sl = math.sin(latm)
            cl = math.cos(latm)
            w2 = ellipsoid_w2(sl)
            rm, rp = radii_w2(w2)
            irm = 1.0 / (rm + hm)
            irp = 1.0 / (rp + hm)
            irpc = irp / cl
            wie_n = OMEGA_IE * cl
            wie_d = -OMEGA_IE * sl
            wen_n = vme * irp
            wen_e = -vmn * irm
            wen_d = -vme * sl / cl * irp
            win_n = wie_n + wen_n
            win_e = wen_e
            win_d = wie_d + wen_d
            wc_n = 2.0 * wie_n + wen_n
            wc_e = wen_e
            wc_d = 2.0 * wie_d + wen_d
            s2 = sl * sl
            g = somigliana(s2, math.sqrt(w2)) * gravity_height(s2, hm)[0]
            acg_n = -(wc_e * vmd - wc_d * vme)
            acg_e = -(wc_d * vmn - wc_n * vmd)
            acg_d = g - (wc_n * vme - wc_e * vmn)
            if hold:
                acg_d = 0.0
            init = 1.0

        # ---- fast rate (dt_h): coning, sculling, rotation compensation ----
        ax = dth[k, 0]
        ay = dth[k, 1]
        az = dth[k, 2]
        ux = dvb[k, 0]
        uy = dvb[k, 1]
        uz = dvb[k, 2]
        cax = c1 * a1x + c2 * a2x + c3 * a3x
        cay = c1 * a1y + c2 * a2y + c3 * a3y
        caz = c1 * a1z + c2 * a2z + c3 * a3z
        cvx = c1 * v1x + c2 * v2x + c3 * v3x
        cvy = c1 * v1y + c2 * v2y + c3 * v3y
        cvz = c1 * v1z + c2 * v2z + c3 * v3z
        # eq. 3: phi = a + (sum c_j a_{k-j}) x a
        px = ax + (cay * az - caz * ay)
        py = ay + (caz * ax - cax * az)
        pz = az + (cax * ay - cay * ax)
        # dv_b = u + 1/2 a x u + 1/6 a x (a x u)              (rotation compensation)
        #      + (sum c_j a_{k-j}) x u + (sum c_j u_{k-j}) x a   (sculling)
        wx = ay * uz - az * uy
        wy = az * ux - ax * uz
        wz = ax * uy - ay * ux
        dux = ux + 0.5 * wx + (ay * wz - az * wy) / 6.0
        duy = uy + 0.5 * wy + (az * wx - ax * wz) / 6.0
        duz = uz + 0.5 * wz + (ax * wy - ay * wx) / 6.0
        dux += (cay * uz - caz * uy) + (cvy * az - cvz * ay)
        duy += (caz * ux - cax * uz) + (cvz * ax - cvx * az)
        duz += (cax * uy - cay * ux) + (cvx * ay - cvy * ax)
        # To the nav frame with q_nb(t_{k-1}): r = q du q*
        tx = 2.0 * (qy * duz - qz * duy)
        ty = 2.0 * (qz * dux - qx * duz)
        tz = 2.0 * (qx * duy - qy * dux)
        rx = dux + qw * tx + (qy * tz - qz * ty)
        ry = duy + qw * ty + (qz * tx - qx * tz)
        rz = duz + qw * tz + (qx * ty - qy * tx)
        # Nav-frame rotation over the sample, zeta = omega_in_n dt; dv_n = (I - 1/2 [zeta x]) r
        zx = win_n * dtk
        zy = win_e * dtk
        zz = win_d * dtk
        dvn = rx - 0.5 * (zy * rz - zz * ry)
        dve = ry - 0.5 * (zz * rx - zx * rz)
        dvd = rz - 0.5 * (zx * ry - zy * rx)

        # ---- velocity and position (eq. 4), Coriolis/gravity pro rata of eq. 6 ----
        vn1 = vn + dvn + acg_n * dtk
        ve1 = ve + dve + acg_e * dtk
        if hold:
            vd1 = vd
        else:
            vd1 = vd + dvd + acg_d * dtk
        lat = lat + 0.5 * (vn + vn1) * dtk * irm
        lon = lon + 0.5 * (ve + ve1) * dtk * irpc
        if not hold:
            h = h - 0.5 * (vd + vd1) * dtk
        if lon >= math.pi:
            lon -= 2.0 * math.pi
        elif lon < -math.pi:
            lon += 2.0 * math.pi
        vn = vn1
        ve = ve1
        vd = vd1

        # ---- attitude: eq. 1 (body increment) then eq. 2 (nav-frame rotation) ----
        bw, bx, by, bz = quat_from_rotvec(px, py, pz, SMALL2)
        nw, nx, ny, nz = quat_mul(qw, qx, qy, qz, bw, bx, by, bz)
        # dm = conj(exp(1/2 zeta)) (negating k zeta is negating k, bit for bit)
        mw, mx, my, mz = quat_from_rotvec(zx, zy, zz, SMALL2)
        qw, qx, qy, qz = quat_mul(mw, -mx, -my, -mz, nw, nx, ny, nz)
        sc = 1.5 - 0.5 * (qw * qw + qx * qx + qy * qy + qz * qz)
        qw *= sc
        qx *= sc
        qy *= sc
        qz *= sc

        # ---- history and group bookkeeping ----
        a3x = a2x
        a3y = a2y
        a3z = a2z
        a2x = a1x
        a2y = a1y
        a2z = a1z
        a1x = ax
        a1y = ay
        a1z = az
        v3x = v2x
        v3y = v2y
        v3z = v2z
        v2x = v1x
        v2y = v1y
        v2z = v1z
        v1x = ux
        v1y = uy
        v1z = uz
        el += dtk
        ng += 1
        if ng >= ratio:
            ng = 0

        if write_out:
            out[k, 0] = lat
            out[k, 1] = lon
            out[k, 2] = h
            out[k, 3] = vn
            out[k, 4] = ve
            out[k, 5] = vd
            out[k, 6] = qw
            out[k, 7] = qx
            out[k, 8] = qy
            out[k, 9] = qz

    nav_end[0] = lat
    nav_end[1] = lon
    nav_end[2] = h
    nav_end[3] = vn
    nav_end[4] = ve
    nav_end[5] = vd
    nav_end[6] = qw
    nav_end[7] = qx
    nav_end[8] = qy
    nav_end[9] = qz

    carry[C_INIT] = init
    carry[C_NG] = ng
    carry[C_HA + 0] = a1x
    carry[C_HA + 1] = a1y
    carry[C_HA + 2] = a1z
    carry[C_HA + 3] = a2x
    carry[C_HA + 4] = a2y
    carry[C_HA + 5] = a2z
    carry[C_HA + 6] = a3x
    carry[C_HA + 7] = a3y
    carry[C_HA + 8] = a3z
    carry[C_HV + 0] = v1x
    carry[C_HV + 1] = v1y
    carry[C_HV + 2] = v1z
    carry[C_HV + 3] = v2x
    carry[C_HV + 4] = v2y
    carry[C_HV + 5] = v2z
    carry[C_HV + 6] = v3x
    carry[C_HV + 7] = v3y
    carry[C_HV + 8] = v3z
    carry[C_WIN + 0] = win_n
    carry[C_WIN + 1] = win_e
    carry[C_WIN + 2] = win_d
    carry[C_ACG + 0] = acg_n
    carry[C_ACG + 1] = acg_e
    carry[C_ACG + 2] = acg_d
    carry[C_IRM] = irm
    carry[C_IRPC] = irpc
    carry[C_VGS + 0] = vgs_n
    carry[C_VGS + 1] = vgs_e
    carry[C_VGS + 2] = vgs_d
    carry[C_EL] = el
    carry[C_ACC + 0] = acc_n
    carry[C_ACC + 1] = acc_e
    carry[C_ACC + 2] = acc_d
    carry[C_HACC] = hacc
    return status
