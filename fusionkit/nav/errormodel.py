"""The 15-state INS error model of the EKF (eq. 9, derived properly), its control input
(eqs. 8, 10), discretisation and the feedback of the estimates into the INS (eqs. 13-15).

State vector (15), ``delta = computed - true`` everywhere::

    index  0    1    2    3     4     5     6     7     8     9     10    11   12  13  14
    name   dVn  dVe  dVd  phiN  phiE  phiD  wdrN  wdrE  wdrD  dlat  dlon  dh   BN  BE  BD

``dV`` [m/s] NED velocity error; ``phi`` [rad] the tilt/heading error of the
computed platform, ``dcm_nb_computed = (I - [phi x]) dcm_nb_true``; ``wdr`` [rad/s]
gyro drift (measured minus true rate); ``dlat, dlon`` [rad], ``dh`` [m]; ``B``
[m/s^2] accelerometer bias (measured minus true specific force). With the default
``frame="body"`` the six sensor states are body-axis (FRD, ``x y z``) errors
that enter through ``dcm_nb``; with ``frame="ned"`` (the paper's eq. 9) they are NED
states. The names stay ``wdrN ...``/``BN ...`` in both frames (the index is the
contract); in the body frame read N/E/D as x/y/z.

The continuous model is ``x' = F x + G w + L u`` with

- ``dV' = [f_n x] phi - [(2 w_ie + w_en) x] dV + [V x] d(2 w_ie + w_en) + dg e_D
  + C B + C w_a + u^v``
- ``phi' = -[w_in x] phi + d w_in - C wdr - C w_g + u^phi``
- ``dlat' = dVn/(R_M+h) - Vn dh/(R_M+h)^2``, ``dlon' = dVe/((R_P+h) cos lat) + ...``,
  ``dh' = -dVd``
- ``wdr' = -beta wdr + w_d`` (first-order Gauss-Markov, PSD ``2 beta A^2`` plus the
  gyro random walk), ``B' = w_b`` (random constant plus the accelerometer random walk)

(``C = dcm_nb`` in the body frame, ``I`` in NED). :func:`F_stancic` neglects, as eq. 9
does, the latitude derivatives of the radii and of gravity; :func:`F_conventional`
keeps them. See ``docs/error-model.md`` for the derivation and ``docs/paper-errata.md``
for every difference from the printed equations.

Control (eq. 10 with stable signs): ``u = [u_N^v, u_E^v, u_N^phi, u_E^phi] = -K_u x``,
``u_N^v = -k1 dVn``, ``u_E^v = -k1 dVe``, ``u_N^phi = +k2 dVe``, ``u_E^phi = -k2 dVn``,
which makes each horizontal channel ``s^2 + k1 s + g (1/R + k2)``.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from fusionkit._jit import kalman as _k
from fusionkit._jit import navigator as _nk
from fusionkit.nav import attitude, earth
from fusionkit.plugin import ErrorModel, ErrorModelKernels, ImuNoise

__all__ = [
    "STATE_NAMES",
    "IDX_VEL",
    "IDX_ATT",
    "IDX_GYRO",
    "IDX_POS",
    "IDX_ACC",
    "IDX_NAV",
    "IDX_SENSOR",
    "F_stancic",
    "F_conventional",
    "noise_psd",
    "noise_pack",
    "control_matrix",
    "control_gain",
    "control_gain_printed",
    "van_loan",
    "taylor_discretize",
    "measured_control",
    "correct",
    "apply_error",
    "nav_error",
    "apply_control",
    "nav_rates",
    "initial_covariance",
    "Stancic15",
    "Conventional15",
]

#: The 15 state names, in order (eq. 9).
STATE_NAMES: tuple[str, ...] = (
    "dVn", "dVe", "dVd", "phiN", "phiE", "phiD", "wdrN", "wdrE", "wdrD",
    "dlat", "dlon", "dh", "BN", "BE", "BD",
)  # fmt: skip
#: Index slices of the state blocks.
IDX_VEL = slice(0, 3)
IDX_ATT = slice(3, 6)
IDX_GYRO = slice(6, 9)
IDX_POS = slice(9, 12)
IDX_ACC = slice(12, 15)
#: The states the control enters (columns of L): dVn, dVe, phiN, phiE.
#: Navigation states (velocity, tilt, position) and sensor states, as index arrays.
IDX_NAV = np.array([0, 1, 2, 3, 4, 5, 9, 10, 11])
IDX_SENSOR = np.array([6, 7, 8, 12, 13, 14])

Frame = Literal["body", "ned"]


def _nav(nav: Any) -> np.ndarray:
    a = np.ascontiguousarray(nav, dtype=np.float64)
    if a.shape != (10,):
        raise ValueError(f"nav must have shape (10,), got {a.shape}")
    return a


def _vec3(v: Any, name: str) -> np.ndarray:
    try:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), (3,)))
    except ValueError:
        msg = f"{name or 'value'} must be a scalar or have shape (3,), got {v!r}"
        raise ValueError(msg) from None


# --------------------------------------------------------------------------------------
# The continuous model (numpy reference: blocks, Earth terms from fusionkit.nav.earth)
# --------------------------------------------------------------------------------------


def _earth_terms(lat: float, h: float, full: bool) -> dict[str, float]:
    r_m, r_p = (float(r) for r in earth.radii(lat))
    g = float(earth.gravity(lat, h))
    # g is quadratic in h: the central difference is exact up to rounding.
    dgdh = float(earth.gravity(lat, h + 1.0) - earth.gravity(lat, h - 1.0)) / 2.0
    if full:
        e = 1e-5
        rm1, rp1 = earth.radii(lat + e)
        rm0, rp0 = earth.radii(lat - e)
        drm = float(rm1 - rm0) / (2 * e)
        drp = float(rp1 - rp0) / (2 * e)
        dgdlat = float(earth.gravity(lat + e, h) - earth.gravity(lat - e, h)) / (2 * e)
    else:
        drm = drp = dgdlat = 0.0
    return {"r_m": r_m, "r_p": r_p, "g": g, "dgdh": dgdh, "drm": drm, "drp": drp, "dgdlat": dgdlat}


def _f_matrix(
    nav: np.ndarray,
    f_n: np.ndarray,
    beta: np.ndarray,
    body_frame: bool,
    vertical_gain: float,
    full: bool,
) -> np.ndarray:
    lat, h = float(nav[0]), float(nav[2])
    v = nav[3:6]
    vn, ve = float(v[0]), float(v[1])
    et = _earth_terms(lat, h, full)
    rm, rp = et["r_m"] + h, et["r_p"] + h
    drm, drp = et["drm"], et["drp"]
    s, c = np.sin(lat), np.cos(lat)
    t = s / c
    w_ie = earth.omega_ie_n(lat)
    w_en = earth.omega_en_n(lat, h, v)
    w_in = w_ie + w_en
    # partial derivatives, columns (lat, lon, h)
    dwie_dpos = np.zeros((3, 3))
    dwie_dpos[:, 0] = [-earth.OMEGA_IE * s, 0.0, -earth.OMEGA_IE * c]
    dwen_dv = np.array([[0.0, 1.0 / rp, 0.0], [-1.0 / rm, 0.0, 0.0], [0.0, -t / rp, 0.0]])
    dwen_dpos = np.zeros((3, 3))
    dwen_dpos[:, 0] = [
        -ve / rp**2 * drp,
        vn / rm**2 * drm,
        -ve / (rp * c * c) + ve * t / rp**2 * drp,
    ]
    dwen_dpos[:, 2] = [-ve / rp**2, vn / rm**2, ve * t / rp**2]
    sk = attitude.skew
    F = np.zeros((15, 15))
    F[0:3, 0:3] = -sk(2.0 * w_ie + w_en) + sk(v) @ dwen_dv
    F[0:3, 3:6] = sk(f_n)
    F[0:3, 9:12] = sk(v) @ (2.0 * dwie_dpos + dwen_dpos)
    F[2, 9] += et["dgdlat"]
    F[2, 11] += et["dgdh"] + vertical_gain * et["g"] / np.sqrt(et["r_m"] * et["r_p"])
    F[3:6, 0:3] = dwen_dv
    F[3:6, 3:6] = -sk(w_in)
    F[3:6, 9:12] = dwie_dpos + dwen_dpos
    F[9, 0] = 1.0 / rm
    F[10, 1] = 1.0 / (rp * c)
    F[11, 2] = -1.0
    F[9, 9] = -vn / rm**2 * drm
    F[9, 11] = -vn / rm**2
    F[10, 9] = ve * t / (rp * c) - ve / (rp**2 * c) * drp
    F[10, 11] = -ve / (rp**2 * c)
    F[6:9, 6:9] = -np.diag(beta)
    C = attitude.dcm_from_quat(nav[6:10]) if body_frame else np.eye(3)
    F[0:3, 12:15] = C
    F[3:6, 6:9] = -C
    return F


def F_stancic(  # noqa: N802 - the paper's symbol
    nav: Any,
    f_n: Any,
    beta: Any,
    body_frame: bool = True,
    vertical_gain: float = 0.0,
) -> np.ndarray:
    """Continuous system matrix of eq. 9, derived properly (numpy reference).

    Corrections to the printed eq. 9 (``docs/paper-errata.md``): the dVe row's
    second ``(2 w_e + lambda') cos(lat)`` term multiplies ``dVd``; the height term of
    the dVd row is the WGS-84 free-air gradient ``dg/dh ~ -2 g / R`` plus the optional
    vertical gain ``k g / R`` (``(k - 2) g / R_e`` in the paper, ``k = 0`` by default);
    the transport rate's D component is ``-V_E tan(lat) / (R_P + h)``. Like eq. 9 it
    neglects ``dR_M/dlat``, ``dR_P/dlat`` and ``dg/dlat`` (see :func:`F_conventional`).

    Parameters
    ----------
    nav : (10,) navigation state (linearisation point)
    f_n : (3,) specific force, NED [m/s^2]
    beta : float or (3,) inverse correlation time of the gyro drifts [1/s]
    body_frame : sensor-error states in the body frame (default) or in NED (eq. 9)
    vertical_gain : ``k`` of the height term [-]

    Returns
    -------
    F : (15, 15) [1/s and mixed units of the states]
    """
    return _f_matrix(
        _nav(nav), _vec3(f_n, "f_n"), _vec3(beta, "beta"), body_frame, vertical_gain, False
    )


def F_conventional(nav: Any, f_n: Any, beta: Any, body_frame: bool = True) -> np.ndarray:  # noqa: N802
    """The conventional phi-angle error model: the full first-order linearisation.

    The same states and dynamics as :func:`F_stancic` plus the latitude derivatives
    of ``R_M``, ``R_P`` (in the transport rate and the position rates) and of normal
    gravity, i.e. the exact Jacobian of :func:`nav_rates`; no vertical gain.

    Parameters and returns as :func:`F_stancic`.
    """
    return _f_matrix(_nav(nav), _vec3(f_n, "f_n"), _vec3(beta, "beta"), body_frame, 0.0, True)


def noise_pack(noise: ImuNoise) -> np.ndarray:
    """Per-axis noise figures packed for the kernels, shape (5, 3).

    Rows: gyro white-noise PSD [rad^2/s], accelerometer white-noise PSD
    [(m/s^2)^2/s], gyro-drift driving PSD ``2 beta A^2 + gyro_rw_psd`` [(rad/s)^2/s],
    accelerometer-bias driving PSD ``acc_rw_psd`` [(m/s^2)^2/s], drift ``beta`` [1/s].
    """
    beta = _vec3(noise.gyro_gm_beta, "beta")
    a = _vec3(noise.gyro_gm_std, "A")
    q = np.empty((5, 3))
    q[0] = _vec3(noise.gyro_psd, "gyro_psd")
    q[1] = _vec3(noise.acc_psd, "acc_psd")
    q[2] = 2.0 * beta * a * a + _vec3(noise.gyro_rw_psd, "gyro_rw_psd")
    q[3] = _vec3(noise.acc_rw_psd, "acc_rw_psd")
    q[4] = beta
    return q


def noise_psd(nav: Any, noise: ImuNoise) -> np.ndarray:
    """Continuous process-noise PSD ``Qc = G q G'`` (15, 15) of the model (numpy reference).

    ARW/VRW (``gyro_psd``, ``acc_psd``, body axes) enter the tilt and velocity rows
    through ``dcm_nb`` in both frames (they are physical body-axis noises, not states;
    printed eq. 9 omits them); the drift states are driven by ``2 beta A^2`` plus the
    gyro random walk, the bias states by the accelerometer random walk (eq. 9's
    ``B' = 0`` ignores Table II's random walk), each per state axis.
    """
    nav = _nav(nav)
    q = noise_pack(noise)
    C = attitude.dcm_from_quat(nav[6:10])
    Qc = np.zeros((15, 15))
    Qc[0:3, 0:3] = C @ np.diag(q[1]) @ C.T
    Qc[3:6, 3:6] = C @ np.diag(q[0]) @ C.T
    Qc[6:9, 6:9] = np.diag(q[2])
    Qc[12:15, 12:15] = np.diag(q[3])
    return Qc


# --------------------------------------------------------------------------------------
# Control (eqs. 8, 10)
# --------------------------------------------------------------------------------------


def control_matrix() -> np.ndarray:
    """``L`` (15, 4): ``u = [u_N^v, u_E^v, u_N^phi, u_E^phi]`` enters dVn, dVe, phiN, phiE."""
    L = np.zeros((15, 4))
    L[0, 0] = L[1, 1] = L[3, 2] = L[4, 3] = 1.0
    return L


def control_gain(k1_per_s: float, k2_per_m: float) -> np.ndarray:
    """``K_u`` (4, 15) with ``u = -K_u x``: eq. 10 with the stable signs.

    ``u_N^v = -k1 dVn``, ``u_E^v = -k1 dVe``, ``u_N^phi = +k2 dVe``, ``u_E^phi = -k2 dVn``:
    both horizontal channels become ``s^2 + k1 s + g (1/R + k2)`` (eq. 8:
    ``k1 = 2 xi w0``, ``k2 = w0^2 / g``). The printed signs (``u_N^g = -k2 dVe``,
    ``u_E^g = +k2 dVn``) give ``s^2 + k1 s + g (1/R - k2)``, unstable for
    ``k2 > 1/R`` (:func:`control_gain_printed`).
    """
    K = np.zeros((4, 15))
    K[0, 0] = k1_per_s
    K[1, 1] = k1_per_s
    K[2, 1] = -k2_per_m
    K[3, 0] = k2_per_m
    return K


def control_gain_printed(k1_per_s: float, k2_per_m: float) -> np.ndarray:
    """``K_u`` of eq. 10 with the signs as printed (unstable; for tests and the errata only)."""
    K = control_gain(k1_per_s, k2_per_m)
    K[2:4] *= -1.0
    return K


# --------------------------------------------------------------------------------------
# Discretisation
# --------------------------------------------------------------------------------------


def van_loan(F: np.ndarray, Qc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``(Phi, Qd)`` of ``x' = F x + w``, ``E[w w'] = Qc delta`` over ``dt`` (Van Loan, 1978).

    ``expm([[-F, Qc], [0, F']] dt) = [[., Phi^-1 Qd], [0, Phi']]``. The reference
    (scipy's ``expm`` of a 30x30 matrix, ~50-100 us); :func:`taylor_discretize` is the
    hot path.

    Returns
    -------
    Phi, Qd : (n, n), ``Qd`` symmetrised
    """
    from scipy.linalg import expm

    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -F
    M[:n, n:] = Qc
    M[n:, n:] = F.T
    E = expm(M * dt)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


def taylor_discretize(
    F: np.ndarray, Qc: np.ndarray, dt: float, order: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Qd)`` by the Taylor series of the exact solution, to ``dt**order`` (compiled).

    ``Phi = sum_k (F dt)^k/k!``; ``Qd = sum_k T_k dt^k/k!``, ``T_1 = Qc``,
    ``T_{k+1} = F T_k + T_k F'``. Order 2 is the familiar ``Qc dt + (F Qc + Qc F') dt^2/2``
    (equivalent to the trapezoid ``(Phi Qc Phi' + Qc) dt/2`` to that order).
    """
    Phi, Qd, _ = _k.discretize_taylor(
        np.ascontiguousarray(F, dtype=np.float64),
        np.ascontiguousarray(Qc, dtype=np.float64),
        float(dt),
        int(order),
    )
    return Phi, Qd


def measured_control(
    x: np.ndarray,
    P: np.ndarray,
    L: np.ndarray,
    K_d: np.ndarray,
    z: np.ndarray,
    H: np.ndarray,
    R: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One epoch of damping by a *measured* velocity error (PREDICTION; the navigator runs this).

    The control comes from a measurement ``z = H x + n``, ``n ~ N(0, R)`` (the odometer's
    ``V_INS - C_nb [s, 0, 0]'``): ``u = -K_d z``, applied to the INS over ``dt`` as ``L u``
    (:func:`apply_control`). The error then moves by ``L u dt = -G (H x + n)`` with
    ``G = L K_d dt``, so with ``A = I - G H``::

        x <- A x,    P <- A P A' + G R G'

    (the estimate follows the damped loop; the measured ``z`` is spent on the control,
    not on the estimate). This is "propagate with F - L K_d H and add L K_d R K_d' L' to Q"
    of the damped error model, over one epoch (docs/error-model.md).

    Parameters
    ----------
    x : (n,), P : (n, n) error state and covariance after the epoch's prediction and updates
    L : (n, p) control matrix; K_d : (p, m) the control gain's columns of the states ``z`` measures
    z : (m,), H : (m, n), R : (m, m) the damping measurement
    dt : float [s]

    Returns
    -------
    x : (n,), P : (n, n) symmetric, u : (p,) the control to apply
    """
    u = -K_d @ z
    G = (L @ K_d) * dt
    A = np.eye(x.shape[0]) - G @ H
    x = A @ x
    P = A @ P @ A.T + G @ R @ G.T
    return x, 0.5 * (P + P.T), u


# --------------------------------------------------------------------------------------
# Feedback into the INS (eqs. 13-15) and its inverse
# --------------------------------------------------------------------------------------


def correct(nav: Any, x: Any) -> np.ndarray:
    """Feed the navigation errors of ``x`` back into ``nav`` (eqs. 14-15 plus the tilt reset).

    ``[lat, lon, h] -= [dlat, dlon, dh]`` (eq. 15), ``v_n -= dV`` (eq. 14), and
    ``dcm_nb <- exp([phi x]) dcm_nb`` (``~ (I + [phi x]) dcm_nb``), i.e.
    ``q_nb <- q(phi) * q_nb``. Eq. 13 (``V_N -= g phi_E``, ``V_E += g phi_N``) is *not*
    applied: the velocity error state already contains the tilt-induced part, so
    adding it counts the tilt twice (and ``g phi`` is an acceleration, not a
    velocity); see ``docs/paper-errata.md``. The inverse is :func:`apply_error`.

    Parameters
    ----------
    nav : (10,) computed navigation state; x : (15,) error-state estimate

    Returns
    -------
    (10,) corrected state (a new array)
    """
    return _k.correct_nav(_nav(nav), np.ascontiguousarray(x, dtype=np.float64))


def apply_error(nav_true: Any, x: Any) -> np.ndarray:
    """The computed state carrying the navigation error ``x`` (inverse of :func:`correct`).

    ``pos + dpos``, ``v + dV``, ``q_nb = q(-phi) * q_nb_true``
    (``dcm_nb_computed = exp(-[phi x]) dcm_nb_true``). For tests and simulation.
    """
    nav = _nav(nav_true).copy()
    x = np.asarray(x, dtype=np.float64)
    nav[0:3] += x[9:12]
    nav[3:6] += x[0:3]
    q = attitude.quat_multiply(attitude.quat_from_rotvec(-x[3:6]), nav[6:10])
    nav[6:10] = attitude.quat_normalize(q)
    return nav


def nav_error(nav_computed: Any, nav_true: Any) -> np.ndarray:
    """The error state (15,) of a computed navigation state, sensor part zero.

    ``dpos = computed - true`` (longitude wrapped to ``[-pi, pi)``), ``dV`` likewise,
    ``phi = -rotvec(q_computed * conj(q_true))`` (so ``dcm_nb_computed =
    exp(-[phi x]) dcm_nb_true``, exact). ``correct(nav_computed, nav_error(nav_computed,
    nav_true))`` returns ``nav_true``; use it for NEES against a reference.
    """
    c = _nav(nav_computed)
    t = _nav(nav_true)
    x = np.zeros(15)
    x[0:3] = c[3:6] - t[3:6]
    dq = attitude.quat_multiply(c[6:10], attitude.quat_conjugate(t[6:10]))
    x[3:6] = -attitude.rotvec_from_quat(dq)
    x[9] = c[0] - t[0]
    x[10] = float(attitude.wrap_angle(c[1] - t[1]))
    x[11] = c[2] - t[2]
    return x


def apply_control(nav: Any, u: Any, dt: float) -> np.ndarray:
    """Apply the damping control ``u`` (4,) for ``dt`` [s] to the INS state (eq. 10 into eq. 9).

    ``dV' += u^v`` means the computed velocity moves by ``+u^v dt``:
    ``[vn, ve] += [u_N^v, u_E^v] dt``; ``phi' += u^phi`` means
    ``dcm_nb <- exp(-[dphi x]) dcm_nb`` with ``dphi = [u_N^phi, u_E^phi, 0] dt``, i.e. the
    nav frame rotated by ``-dphi``. The navigator calls this once per epoch with the
    control of :func:`measured_control` (or of the estimate, with output feedback).

    Returns
    -------
    (10,) the controlled state (a new array)
    """
    nav = _nav(nav).copy()
    nav[3] += u[0] * dt
    nav[4] += u[1] * dt
    dphi = np.array([u[2] * dt, u[3] * dt, 0.0])
    if dphi.any():
        q = attitude.quat_multiply(attitude.quat_from_rotvec(-dphi), nav[6:10])
        nav[6:10] = q / np.linalg.norm(q)
    return nav


def nav_rates(
    lat: float,
    h: float,
    vel_n: np.ndarray,
    dcm_nb: np.ndarray,
    f_b: np.ndarray,
    omega_ib_b: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous strapdown dynamics in NED (eq. 4 differentiated, and the attitude ODE).

    ``[lat, lon, h]' = [Vn/(R_M+h), Ve/((R_P+h) cos lat), -Vd]``,
    ``V' = C f_b - (2 w_ie + w_en) x V + g e_D``,
    ``C' = C [w_ib x] - [w_in x] C``, with ``fusionkit.nav.earth``'s radii, gravity and rates.

    Returns
    -------
    pos_rate : (3,) [rad/s, rad/s, m/s]; vel_rate : (3,) [m/s^2]; dcm_rate : (3, 3) [1/s]
    """
    r_m, r_p = earth.radii(lat)
    v = np.asarray(vel_n, dtype=np.float64)
    pos_rate = np.array(
        [v[0] / (r_m + h), v[1] / ((r_p + h) * np.cos(lat)), -v[2]], dtype=np.float64
    )
    w_ie = earth.omega_ie_n(lat)
    w_en = earth.omega_en_n(lat, h, v)
    vel_rate = dcm_nb @ f_b - np.cross(2.0 * w_ie + w_en, v) + earth.gravity_n(lat, h)
    dcm_rate = dcm_nb @ attitude.skew(omega_ib_b) - attitude.skew(w_ie + w_en) @ dcm_nb
    return pos_rate, vel_rate, dcm_rate


# --------------------------------------------------------------------------------------
# Initial covariance
# --------------------------------------------------------------------------------------


def initial_covariance(
    noise: ImuNoise,
    pos_std_m: Any,
    vel_std_mps: Any,
    att_std_rad: Any,
    nav: Any,
    body_frame: bool = True,
) -> np.ndarray:
    """``P0`` (15, 15) from 1-sigma NED position [m], velocity [m/s] and roll/pitch/yaw [rad].

    Position: ``dlat = dN/(R_M+h)``, ``dlon = dE/((R_P+h) cos lat)``, ``dh = -dD``.
    Attitude: Euler-angle errors map to ``phi = -M d[roll, pitch, yaw]`` with
    ``M = [Rz Ry e1, Rz e2, e3]`` (3-2-1), so ``P_phi = M diag(std^2) M'``. Sensor
    states: drift variance ``gyro_bias_std^2 + gyro_gm_std^2`` (turn-on residual and
    the Gauss-Markov part share one state), bias variance ``acc_bias_std^2``, per axis
    (``body_frame`` only names the axes; the figures are per sensor axis).
    """
    nav = _nav(nav)
    lat, h = float(nav[0]), float(nav[2])
    r_m, r_p = (float(r) for r in earth.radii(lat))
    pos = _vec3(pos_std_m, "pos_std_m")
    vel = _vec3(vel_std_mps, "vel_std_mps")
    att = _vec3(att_std_rad, "att_std_rad")
    roll, pitch, yaw = attitude.euler_from_quat(nav[6:10])
    del roll
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    M = np.array([[cy * cp, -sy, 0.0], [sy * cp, cy, 0.0], [-sp, 0.0, 1.0]])
    P = np.zeros((15, 15))
    P[0:3, 0:3] = np.diag(vel**2)
    P[3:6, 3:6] = M @ np.diag(att**2) @ M.T
    P[6:9, 6:9] = np.diag(_vec3(noise.gyro_bias_std, "") ** 2 + _vec3(noise.gyro_gm_std, "") ** 2)
    P[9, 9] = (pos[0] / (r_m + h)) ** 2
    P[10, 10] = (pos[1] / ((r_p + h) * np.cos(lat))) ** 2
    P[11, 11] = pos[2] ** 2
    P[12:15, 12:15] = np.diag(_vec3(noise.acc_bias_std, "") ** 2)
    return P


# --------------------------------------------------------------------------------------
# The ErrorModel components
# --------------------------------------------------------------------------------------


class Stancic15(ErrorModel):
    """Eq. 9 (corrected) with the eq. 10 control input: the paper's damped error model.

    Parameters
    ----------
    frame : ``"body"`` (default: sensor errors fixed in the body frame) or ``"ned"``
        (paper-faithful: drifts and biases as NED states)
    vertical_gain : ``k`` of eq. 9's ``(k - 2) g / R`` term (default 0, free inertial);
        non-zero only if the mechanisation applies the matching vertical control
    discretization : ``"taylor"`` (compiled series, default) or ``"van_loan"`` (expm)
    order : Taylor order in ``dt`` (default 5: Qd within 1e-4 of Van Loan at dt = 1 s)
    """

    n_states = 15
    state_names = STATE_NAMES
    #: Include dR/dlat, dg/dlat (the conventional full linearisation).
    _full = False
    #: The model has a control input.
    _controlled = True

    def __init__(
        self,
        frame: Frame = "body",
        vertical_gain: float = 0.0,
        discretization: Literal["taylor", "van_loan"] = "taylor",
        order: int = 5,
    ) -> None:
        if frame not in ("body", "ned"):
            raise ValueError(f"frame must be 'body' or 'ned', got {frame!r}")
        if discretization not in ("taylor", "van_loan"):
            raise ValueError(
                f"discretization must be 'taylor' or 'van_loan', got {discretization!r}"
            )
        if order < 1:
            raise ValueError(f"order must be >= 1, got {order}")
        self.frame = frame
        self.body_frame = frame == "body"
        self.vertical_gain = float(vertical_gain)
        self.discretization = discretization
        self.order = int(order)
        self._noise_key: ImuNoise | None = None
        self._qpack = np.zeros((5, 3))
        self._F = np.empty((15, 15))
        self._Qc = np.empty((15, 15))

    def _pack(self, noise: ImuNoise) -> np.ndarray:
        if noise is not self._noise_key:
            self._qpack = noise_pack(noise)
            self._noise_key = noise
        return self._qpack

    def continuous(self, nav: Any, f_n: Any, noise: ImuNoise) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``(F, Qc)`` (15, 15) at the linearisation point (compiled kernel)."""
        F = np.empty((15, 15))
        Qc = np.empty((15, 15))
        _k.fill_system(
            F, Qc, _nav(nav), _vec3(f_n, "f_n"), self._pack(noise),
            self.vertical_gain, self.body_frame, self._full,
        )  # fmt: skip
        return F, Qc

    def system(
        self, nav: np.ndarray, f_n: np.ndarray, noise: ImuNoise, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Discrete ``(Phi, Qd)`` (15, 15) over ``dt`` [s] (see the ABC); ~10 us compiled."""
        F = self._F
        Qc = self._Qc
        _k.fill_system(
            F, Qc, np.ascontiguousarray(nav, dtype=np.float64),
            np.ascontiguousarray(f_n, dtype=np.float64), self._pack(noise),
            self.vertical_gain, self.body_frame, self._full,
        )  # fmt: skip
        if self.discretization == "van_loan":
            return van_loan(F, Qc, dt)
        Phi, Qd, _ = _k.discretize_taylor(F, Qc, float(dt), self.order)
        return Phi, Qd

    def control_matrix(self, nav: np.ndarray) -> np.ndarray:
        """``L`` (15, 4), independent of ``nav``."""
        return control_matrix()

    def control_gain(self, k1_per_s: float, k2_per_m: float) -> np.ndarray:
        """``K_u`` (4, 15), ``u = -K_u x`` (stable signs, :func:`control_gain`)."""
        return control_gain(k1_per_s, k2_per_m)

    def initial_covariance(
        self,
        noise: ImuNoise,
        pos_std_m: np.ndarray,
        vel_std_mps: np.ndarray,
        att_std_rad: np.ndarray,
        nav: np.ndarray,
    ) -> np.ndarray:
        """``P0`` (15, 15), :func:`initial_covariance`."""
        return initial_covariance(noise, pos_std_m, vel_std_mps, att_std_rad, nav, self.body_frame)

    def correct(self, nav: np.ndarray, x: np.ndarray) -> np.ndarray:
        """:func:`correct` (eqs. 14-15 and the tilt reset; eq. 13 deliberately not applied)."""
        return correct(nav, x)

    def sensor_errors(self, nav: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gyro [rad/s] and accelerometer [m/s^2] errors in the body frame, each (3,).

        Subtract them from the raw rates to compensate (``delta = measured - true``).
        """
        x = np.asarray(x, dtype=np.float64)
        gyro = x[6:9].copy()
        acc = x[12:15].copy()
        if not self.body_frame:
            C = attitude.dcm_from_quat(np.asarray(nav, dtype=np.float64)[6:10])
            gyro = C.T @ gyro
            acc = C.T @ acc
        return gyro, acc

    def reset_sensor_states(self, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Zero the sensor states after moving them into the IMU compensation.

        The residual error is ``b - b_hat``: its estimate becomes 0 while its
        uncertainty (and all correlations) is that of the estimation error, which does
        not change, so ``P`` is returned unchanged (a copy).
        """
        x = np.array(x, dtype=np.float64)
        x[6:9] = 0.0
        x[12:15] = 0.0
        return x, np.array(P, dtype=np.float64)


    def kernels(self, noise: ImuNoise) -> ErrorModelKernels:
        """The compiled per-epoch path: one ``fill_system`` + Taylor call for ``(Phi, Qd)``, the
        compiled eqs. 14-15 and, with body-frame sensor states, a compiled reset.

        Falls back to the ABC's default (the methods) piece by piece where a subclass
        overrides a method, or where the discretization is Van Loan.
        """
        base = ErrorModel.kernels(self, noise)
        cls = type(self)
        own = Stancic15  # Conventional15 changes only class flags, never these methods
        system = base.system
        if self.discretization == "taylor" and cls.system is own.system:
            F, Qc, pack = self._F, self._Qc, self._pack(noise)
            vg, body, full, order = self.vertical_gain, self.body_frame, self._full, self.order
            fill, taylor = _k.fill_system, _k.discretize_taylor

            def system(nav: np.ndarray, f_n: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
                fill(F, Qc, nav, f_n, pack, vg, body, full)
                Phi, Qd, _ = taylor(F, Qc, dt, order)
                return Phi, Qd

        if cls.correct is not own.correct:
            return ErrorModelKernels(
                system, base.correct, base.sensor_errors, base.feedback, base.move_sensor_errors
            )
        correct_nav = _k.correct_nav
        feedback = base.feedback
        if (
            self.body_frame
            and cls.sensor_errors is own.sensor_errors
            and cls.reset_sensor_states is own.reset_sensor_states
        ):
            reset_states = _nk.reset_core_states

            def feedback(
                nav: np.ndarray, x: np.ndarray, P: np.ndarray, gyro_cal: np.ndarray, acc_cal: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                nav = correct_nav(nav, x)
                reset_states(x, gyro_cal, acc_cal)  # nav states zeroed, sensor states moved and zeroed
                return nav, x, P

        else:
            move = base.move_sensor_errors
            nav_idx = IDX_NAV

            def feedback(
                nav: np.ndarray, x: np.ndarray, P: np.ndarray, gyro_cal: np.ndarray, acc_cal: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                nav = correct_nav(nav, x)
                x[nav_idx] = 0.0
                x, P = move(nav, x, P, gyro_cal, acc_cal)
                return nav, x, P

        return ErrorModelKernels(system, correct_nav, base.sensor_errors, feedback, base.move_sensor_errors)


class Conventional15(Stancic15):
    """The conventional undamped 15-state phi-angle model, for comparison.

    Differences from :class:`Stancic15`, all real: no control input (``L = 0``,
    ``K_u = 0``: damping policies have no effect), the full first-order linearisation
    (the ``dR/dlat`` and ``dg/dlat`` terms eq. 9 drops; the exact Jacobian of
    :func:`nav_rates`), sensor errors always in the body frame, no vertical gain.
    """

    _full = True
    _controlled = False

    def __init__(
        self, discretization: Literal["taylor", "van_loan"] = "taylor", order: int = 5
    ) -> None:
        super().__init__("body", 0.0, discretization, order)

    def control_matrix(self, nav: np.ndarray) -> np.ndarray:
        """``L = 0`` (15, 4): no control path in the conventional model."""
        return np.zeros((15, 4))

    def control_gain(self, k1_per_s: float, k2_per_m: float) -> np.ndarray:
        """``K_u = 0`` (4, 15) whatever the gains."""
        return np.zeros((4, 15))
