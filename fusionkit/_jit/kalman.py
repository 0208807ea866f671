"""Compiled kernels of the error-state filter: the 15-state system matrices and the EKF epoch.

Each kernel is written as explicit loops over float64 arrays, the matrix products spelled
out in place. The public numpy API lives in :mod:`fusionkit.nav.errormodel` and
:mod:`fusionkit.nav.kalman`; the tests hold every kernel equal to that API and to its own
plain-Python twin (``kernel.py_func``).

The Earth terms (radii of eq. 5, WGS-84 normal gravity and its height derivative) and the
quaternion algebra come from the compiled primitives of :mod:`fusionkit._jit.geo` (the numpy
functions of :mod:`fusionkit.nav.earth` and :mod:`fusionkit.nav.attitude` cost several
microseconds per scalar call, more than this whole kernel); the latitude derivatives that only
the error model needs are written here. ``tests/filter`` checks them against those modules.

State order (15): ``dVn dVe dVd phiN phiE phiD wdrN wdrE wdrD dlat dlon dh BN BE BD``.
"""

from __future__ import annotations

import math

import numpy as np

from fusionkit._jit import njit
from fusionkit._jit.geo import (
    dcm_from_quat,
    ellipsoid_w2_sin2,
    gravity_height,
    quat_from_rotvec,
    quat_mul,
    radii_w2,
    somigliana,
)
from fusionkit.constants import (
    A_WGS84,
    E2_WGS84,
    F_WGS84,
    G_EQUATOR,
    K_SOMIGLIANA,
    OMEGA_IE,
)

__all__ = ["fill_system", "discretize_taylor", "epoch_step", "correct_nav"]

_A = A_WGS84
_E2 = E2_WGS84
_F = F_WGS84
_GE = G_EQUATOR
_KS = K_SOMIGLIANA
_W = OMEGA_IE


@njit
def fill_system(
    F: np.ndarray,
    Qc: np.ndarray,
    nav: np.ndarray,
    f_n: np.ndarray,
    qpack: np.ndarray,
    vertical_gain: float,
    body_frame: bool,
    full: bool,
) -> None:
    """Fill ``F`` and ``Qc`` (15, 15) in place: the continuous error model (eq. 9, corrected).

    Parameters
    ----------
    F, Qc : (15, 15) float64, overwritten
    nav : (10,) navigation state ``[lat, lon, h, vn, ve, vd, qw, qx, qy, qz]``
        (the linearisation point)
    f_n : (3,) specific force, NED [m/s^2]
    qpack : (5, 3) per-axis noise figures, rows: gyro white-noise PSD [rad^2/s],
        accelerometer white-noise PSD [(m/s^2)^2/s], gyro-drift driving PSD
        ``2 beta A^2 + rw`` [(rad/s)^2/s], accelerometer-bias driving PSD
        [(m/s^2)^2/s], drift ``beta`` [1/s]. The white noises are body-axis figures
        mapped through ``dcm_nb``; the state rows are per state axis.
    vertical_gain : the optional ``k`` of eq. 9's ``(k - 2) g / R`` height term [-]
    body_frame : sensor-error states fixed in the body frame (True) or NED (False, eq. 9)
    full : include the curvature (dR/dlat) and gravity-latitude (dg/dlat) terms
        that eq. 9 neglects (the conventional model)
    """
    for i in range(15):
        for j in range(15):
            F[i, j] = 0.0
            Qc[i, j] = 0.0
    lat = nav[0]
    h = nav[2]
    vn = nav[3]
    ve = nav[4]
    vd = nav[5]
    s = math.sin(lat)
    c = math.cos(lat)
    t = s / c
    s2 = s * s
    w2 = ellipsoid_w2_sin2(s2)
    w = math.sqrt(w2)
    r_m, r_p = radii_w2(w2)
    rm = r_m + h
    rp = r_p + h
    # WGS-84 normal gravity (earth.gravity) and its gradients
    g0 = somigliana(s2, w)
    corr, dcorr_dh = gravity_height(s2, h)
    g = g0 * corr
    dgdh = g0 * dcorr_dh
    if full:
        dg0 = _GE * (_KS / w + (1.0 + _KS * s2) * _E2 / (2.0 * w2 * w))
        dgdlat = (dg0 * corr + g0 * 4.0 * _F * h / _A) * 2.0 * s * c
        drp = r_p * _E2 * s * c / w2
        drm = 3.0 * r_m * _E2 * s * c / w2
    else:
        dgdlat = 0.0
        drp = 0.0
        drm = 0.0
    # Earth rate, transport rate (eq. 4, D sign corrected) and their partial derivatives
    wie0 = _W * c
    wie2 = -_W * s
    rho0 = ve / rp
    rho1 = -vn / rm
    rho2 = -ve * t / rp
    dwie0 = -_W * s
    dwie2 = -_W * c
    drho_lat0 = -ve / (rp * rp) * drp
    drho_lat1 = vn / (rm * rm) * drm
    drho_lat2 = -ve / (rp * c * c) + ve * t / (rp * rp) * drp
    drho_h0 = -ve / (rp * rp)
    drho_h1 = vn / (rm * rm)
    drho_h2 = ve * t / (rp * rp)
    a0 = 2.0 * wie0 + rho0
    a1 = rho1
    a2 = 2.0 * wie2 + rho2
    win0 = wie0 + rho0
    win1 = rho1
    win2 = wie2 + rho2
    # velocity vs velocity: -[(2 w_ie + w_en) x] + [v x] d(w_en)/dv
    F[0, 0] = vd / rm
    F[0, 1] = a2 - ve * t / rp
    F[0, 2] = -a1
    F[1, 0] = -a2
    F[1, 1] = (vd + vn * t) / rp
    F[1, 2] = a0
    F[2, 0] = a1 - vn / rm
    F[2, 1] = -a0 - ve / rp
    # velocity vs tilt: [f_n x]
    F[0, 4] = -f_n[2]
    F[0, 5] = f_n[1]
    F[1, 3] = f_n[2]
    F[1, 5] = -f_n[0]
    F[2, 3] = -f_n[1]
    F[2, 4] = f_n[0]
    # velocity vs position: [v x] (2 d w_ie + d w_en) + d g
    b0 = 2.0 * dwie0 + drho_lat0
    b1 = drho_lat1
    b2 = 2.0 * dwie2 + drho_lat2
    F[0, 9] = -vd * b1 + ve * b2
    F[1, 9] = vd * b0 - vn * b2
    F[2, 9] = -ve * b0 + vn * b1 + dgdlat
    F[0, 11] = -vd * drho_h1 + ve * drho_h2
    F[1, 11] = vd * drho_h0 - vn * drho_h2
    F[2, 11] = -ve * drho_h0 + vn * drho_h1 + dgdh + vertical_gain * g / math.sqrt(r_m * r_p)
    # tilt: d(w_en)/dv, -[w_in x], d(w_in)/dpos
    F[3, 1] = 1.0 / rp
    F[4, 0] = -1.0 / rm
    F[5, 1] = -t / rp
    F[3, 4] = win2
    F[3, 5] = -win1
    F[4, 3] = -win2
    F[4, 5] = win0
    F[5, 3] = win1
    F[5, 4] = -win0
    F[3, 9] = dwie0 + drho_lat0
    F[4, 9] = drho_lat1
    F[5, 9] = dwie2 + drho_lat2
    F[3, 11] = drho_h0
    F[4, 11] = drho_h1
    F[5, 11] = drho_h2
    # position
    F[9, 0] = 1.0 / rm
    F[10, 1] = 1.0 / (rp * c)
    F[11, 2] = -1.0
    F[9, 9] = -vn / (rm * rm) * drm
    F[9, 11] = -vn / (rm * rm)
    F[10, 9] = ve * t / (rp * c) - ve / (rp * rp * c) * drp
    F[10, 11] = -ve / (rp * rp * c)
    # sensor errors
    C = dcm_from_quat(nav[6:10])
    for i in range(3):
        F[6 + i, 6 + i] = -qpack[4, i]
        if body_frame:
            for j in range(3):
                F[i, 12 + j] = C[i, j]
                F[3 + i, 6 + j] = -C[i, j]
        else:
            F[i, 12 + i] = 1.0
            F[3 + i, 6 + i] = -1.0
    # continuous noise: white noises through dcm_nb, state noises diagonal
    for i in range(3):
        for j in range(3):
            sa = 0.0
            sg = 0.0
            for k in range(3):
                sa += C[i, k] * qpack[1, k] * C[j, k]
                sg += C[i, k] * qpack[0, k] * C[j, k]
            Qc[i, j] = sa
            Qc[3 + i, 3 + j] = sg
        Qc[6 + i, 6 + i] = qpack[2, i]
        Qc[12 + i, 12 + i] = qpack[3, i]


@njit
def sparse_scaled_product(
    rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, nnz: int, fac: float, X: np.ndarray, out: np.ndarray
) -> None:
    """``out = (fac F) X`` (n, n), in place, over the ``nnz`` non-zeros ``F[rows, cols] = vals`` of F."""
    n = out.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
    for e in range(nnz):
        i = rows[e]
        v = vals[e] * fac
        kk = cols[e]
        for j in range(n):
            out[i, j] += v * X[kk, j]


@njit
def discretize_taylor(
    F: np.ndarray, Qc: np.ndarray, dt: float, order: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Qd, S)`` over ``dt`` by truncated Taylor series of the exact discretisation.

    ``Phi = sum_k (F dt)^k / k!`` and ``Qd = sum_{k>=1} T_k dt^k / k!`` with
    ``T_1 = Qc``, ``T_{k+1} = F T_k + T_k F'`` (the derivatives of
    ``exp(F s) Qc exp(F' s)`` at ``s = 0``, integrated), both to the power ``order``
    of ``dt``; ``S = int_0^dt exp(F s) ds = sum_k F^k dt^(k+1) / (k+1)!`` (to
    ``dt^(order+1)``), so that ``S L`` is the input matrix of a control held over
    ``dt``. The error model's ``F`` is sparse (60-70 of 225 entries), so every
    product runs over the non-zeros of ``F`` only.

    Parameters
    ----------
    F : (n, n) continuous system matrix [1/s]
    Qc : (n, n) continuous process-noise PSD (symmetric)
    dt : float [s]
    order : int >= 1

    Returns
    -------
    Phi, Qd, S : (n, n)
    """
    n = F.shape[0]
    nnz = 0
    rows = np.empty(n * n, dtype=np.int64)
    cols = np.empty(n * n, dtype=np.int64)
    vals = np.empty(n * n)
    for i in range(n):
        for j in range(n):
            if F[i, j] != 0.0:
                rows[nnz] = i
                cols[nnz] = j
                vals[nnz] = F[i, j]
                nnz += 1
    Phi = np.zeros((n, n))
    S = np.zeros((n, n))
    Qd = np.empty((n, n))
    Fk = np.zeros((n, n))  # (F dt)^k / k!
    Tk = np.empty((n, n))  # T_k dt^k / k!
    tmp = np.empty((n, n))
    for i in range(n):
        Fk[i, i] = 1.0
        Phi[i, i] = 1.0
        S[i, i] = dt
        for j in range(n):
            val = 0.5 * (Qc[i, j] + Qc[j, i]) * dt
            Tk[i, j] = val
            Qd[i, j] = val
    for k in range(1, order + 1):
        sparse_scaled_product(rows, cols, vals, nnz, dt / k, Fk, tmp)
        fs = dt / (k + 1)
        for i in range(n):
            for j in range(n):
                Fk[i, j] = tmp[i, j]
                Phi[i, j] += tmp[i, j]
                S[i, j] += tmp[i, j] * fs
        if k < order:
            sparse_scaled_product(rows, cols, vals, nnz, dt / (k + 1), Tk, tmp)
            for i in range(n):
                for j in range(i, n):
                    val = tmp[i, j] + tmp[j, i]
                    Tk[i, j] = val
                    Tk[j, i] = val
                    Qd[i, j] += val
                    if j != i:
                        Qd[j, i] += val
    return Phi, Qd, S


@njit
def epoch_step(
    x: np.ndarray,
    P: np.ndarray,
    Phi: np.ndarray,
    Qd: np.ndarray,
    z: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
    gate_threshold: float,
) -> tuple[np.ndarray, np.ndarray, float, bool]:
    """One filter epoch: prediction, gate (eq. 12), Joseph-form update.

    ``x- = Phi x``, ``P- = Phi P Phi' + Qd`` (the damping control enters the error state after
    the epoch, :func:`fusionkit.nav.errormodel.measured_control`); ``nu = z - H x-``,
    ``S = H P- H' + R``, ``Shock = nu' S^-1 nu``. If ``Shock <= gate_threshold``
    the update is applied, ``P+ = (I - K H) P- (I - K H)' + K R K'`` (evaluated
    as ``A = P- - K (H P-)``, ``P+ = A - (A H') K' + K R K'``, which is the same
    product, in O(n^2 m); ``H`` is used sparsely), else the prediction is returned. ``m = 0`` (empty
    ``z``) is a prediction only (``shock = 0``, ``accepted = False``); a
    non-positive-definite ``S`` is a rejection with ``shock = inf``.

    Parameters
    ----------
    x : (n,), P : (n, n), Phi : (n, n), Qd : (n, n)
    z : (m,), H : (m, n), R : (m, m), gate_threshold : float (inf = no gate)

    Returns
    -------
    x : (n,), P : (n, n), shock : float, accepted : bool
    """
    n = x.shape[0]
    m = z.shape[0]
    # --- prediction: x- = Phi x ; P- = Phi (Phi P)' + Qd (P symmetric)
    xm = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += Phi[i, k] * x[k]
        xm[i] = acc
    A = np.zeros((n, n))  # Phi P
    for i in range(n):
        for k in range(n):
            v = Phi[i, k]
            if v != 0.0:
                for j in range(n):
                    A[i, j] += v * P[k, j]
    # (loops are written as row updates over a contiguous last index, which the compiler
    # vectorises; dot-product reductions would not be, without fastmath)
    At = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            At[j, i] = A[i, j]
    Pm = np.empty((n, n))
    for i in range(n):  # Phi A' = Phi P Phi': upper triangle, mirrored (the symmetrisation)
        for j in range(i, n):
            Pm[i, j] = 0.5 * (Qd[i, j] + Qd[j, i])
        for k in range(n):
            v = Phi[i, k]
            if v != 0.0:
                for j in range(i, n):
                    Pm[i, j] += v * At[k, j]
        for j in range(i + 1, n):
            Pm[j, i] = Pm[i, j]
    if m == 0:
        return xm, Pm, 0.0, False
    # --- innovation nu = z - H x-, HP = H P-, S = HP H' + R
    nu = np.empty(m)
    HP = np.zeros((m, n))
    for r in range(m):
        acc = z[r]
        for k in range(n):
            v = H[r, k]
            if v != 0.0:
                acc -= v * xm[k]
                for j in range(n):
                    HP[r, j] += v * Pm[k, j]
        nu[r] = acc
    S = np.empty((m, m))
    for r in range(m):
        for q in range(r, m):
            acc = 0.5 * (R[r, q] + R[q, r])
            for k in range(n):
                acc += HP[r, k] * H[q, k]
            S[r, q] = acc
            S[q, r] = acc
    # --- Cholesky S = Lc Lc' and Shock = |Lc^-1 nu|^2 (eq. 12 with the inverse)
    Lc = np.zeros((m, m))
    for r in range(m):
        for q in range(r + 1):
            acc = S[r, q]
            for k in range(q):
                acc -= Lc[r, k] * Lc[q, k]
            if r == q:
                if not acc > 0.0:
                    return xm, Pm, math.inf, False
                Lc[r, r] = math.sqrt(acc)
            else:
                Lc[r, q] = acc / Lc[q, q]
    y = np.empty(m)
    shock = 0.0
    for r in range(m):
        acc = nu[r]
        for k in range(r):
            acc -= Lc[r, k] * y[k]
        y[r] = acc / Lc[r, r]
        shock += y[r] * y[r]
    if not shock <= gate_threshold:
        return xm, Pm, shock, False
    # --- gain K = P- H' S^-1 (rows: solve S k_i = HP[:, i])
    K = np.empty((n, m))
    w = np.empty(m)
    for i in range(n):
        for r in range(m):
            acc = HP[r, i]
            for k in range(r):
                acc -= Lc[r, k] * w[k]
            w[r] = acc / Lc[r, r]
        for r in range(m - 1, -1, -1):
            acc = w[r]
            for k in range(r + 1, m):
                acc -= Lc[k, r] * K[i, k]
            K[i, r] = acc / Lc[r, r]
    xp = np.empty(n)
    for i in range(n):
        acc = xm[i]
        for r in range(m):
            acc += K[i, r] * nu[r]
        xp[i] = acc
    # --- Joseph form: A = (I - K H) P- = P- - K HP ; P+ = A (I - K H)' + K R K'
    #     = A + W K' with W = K R - A H' ; symmetrised.
    for i in range(n):
        for j in range(n):
            A[i, j] = Pm[i, j]
        for r in range(m):
            v = K[i, r]
            for j in range(n):
                A[i, j] -= v * HP[r, j]
    W = np.empty((n, m))
    for i in range(n):
        for q in range(m):
            acc = 0.0
            for r in range(m):
                acc += K[i, r] * R[r, q]
            W[i, q] = acc
    for r in range(m):
        for k in range(n):
            v = H[r, k]
            if v != 0.0:
                for i in range(n):
                    W[i, r] -= A[i, k] * v
    Kt = np.empty((m, n))
    for i in range(n):
        for r in range(m):
            Kt[r, i] = K[i, r]
    for i in range(n):  # A <- A + W K'
        for r in range(m):
            v = W[i, r]
            for j in range(n):
                A[i, j] += v * Kt[r, j]
    Pp = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            val = 0.5 * (A[i, j] + A[j, i])
            Pp[i, j] = val
            Pp[j, i] = val
    return xp, Pp, shock, True


@njit
def correct_nav(nav: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Feed the navigation errors of ``x`` back into ``nav`` (eqs. 14-15 and the tilt reset).

    ``lat, lon, h -= dlat, dlon, dh``; ``v_n -= dV``; ``q_nb <- q(phi) * q_nb``
    (``dcm_nb_true = exp([phi x]) dcm_nb_computed``), normalised, ``w >= 0``.

    Parameters
    ----------
    nav : (10,), x : (15,)

    Returns
    -------
    (10,) corrected navigation state
    """
    out = np.empty(10)
    out[0] = nav[0] - x[9]
    out[1] = nav[1] - x[10]
    out[2] = nav[2] - x[11]
    out[3] = nav[3] - x[0]
    out[4] = nav[4] - x[1]
    out[5] = nav[5] - x[2]
    rw, rx, ry, rz = quat_from_rotvec(x[3], x[4], x[5], 1e-6)
    ow, ox, oy, oz = quat_mul(rw, rx, ry, rz, nav[6], nav[7], nav[8], nav[9])
    nrm = math.sqrt(ow * ow + ox * ox + oy * oy + oz * oz)
    if ow < 0.0:
        nrm = -nrm
    out[6] = ow / nrm
    out[7] = ox / nrm
    out[8] = oy / nrm
    out[9] = oz / nrm
    return out
