"""Sensor datasheet specifications: the one home of every sensor figure.

Both the filter's process/measurement noise (Q, R) and the simulator's truth are
built from these models, so a filter tuned from ``sensors:`` describes exactly
the sensors the simulator corrupts the truth with.

Fields are in datasheet units named in the field (``arw_deg_per_sqrt_h``,
``acc_bias_mg``); a scalar means "the same on every axis", a 3-list is per axis
(body FRD for the IMU and magnetometer, NED for GPS position/velocity). The
``si()`` / ``noise()`` methods convert to SI arrays of shape (3,).

Presets
-------
``sensors.preset: NAME`` fills every field the config leaves out from a named
preset (explicit fields win, section by section): ``paper`` (Tables I-II of the
paper, residuals after calibration), ``paper_raw`` (Table I uncompensated),
``consumer_mems``, ``tactical`` and ``yardstick`` (the KF-GINS comparison set).
How the paper's tables were read is written down in ``docs/sensors.md``.

Examples
--------
>>> from fusionkit.nav.sensors import SensorsSpec
>>> s = SensorsSpec.model_validate({"preset": "yardstick", "imu": {"acc_bias_mg": 1.0}})
>>> s.imu.gyro_bias_deg_per_h, s.imu.acc_bias_mg
(20.0, 1.0)
>>> round(float(s.imu.noise().gyro_psd[0] ** 0.5 * 60 * 180 / 3.141592653589793), 6)
0.3
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from fusionkit import constants
from fusionkit.plugin import ImuNoise

__all__ = [
    "G0",
    "PRESETS",
    "REALISTIC_WORLD",
    "Vec3",
    "ImuSpec",
    "GpsSpec",
    "OdometerSpec",
    "MagnetometerSpec",
    "SensorsSpec",
    "GpsSI",
    "OdometerSI",
    "MagnetometerSI",
    "vec3",
    "preset_names",
]

#: Standard gravity [m/s^2], the ``g`` of ``mg`` (1 mg = 9.80665e-3 m/s^2).
G0: float = constants.G0
_DEG = math.pi / 180.0
_MG = G0 * 1e-3

_SPEC = ConfigDict(extra="forbid", frozen=True)


def _check_vec3(v: float | list[float]) -> float | list[float]:
    if isinstance(v, list):
        if len(v) != 3:
            raise ValueError(f"expected a number or a list of 3 numbers, found a list of {len(v)}")
        if not all(math.isfinite(x) for x in v):
            raise ValueError("expected finite numbers")
    elif not math.isfinite(v):
        raise ValueError("expected a finite number")
    return v


def _check_nonneg(v: float | list[float]) -> float | list[float]:
    vals = v if isinstance(v, list) else [v]
    if any(x < 0 for x in vals):
        raise ValueError("expected values >= 0 (a standard deviation, range or size)")
    return v


#: A number for all three axes, or a list of three (per axis).
Vec3 = Annotated[float | list[float], AfterValidator(_check_vec3)]
#: A non-negative :data:`Vec3` (standard deviations, coefficients).
NonNegVec3 = Annotated[
    float | list[float], AfterValidator(_check_vec3), AfterValidator(_check_nonneg)
]

Matrix3 = Annotated[
    list[Annotated[list[float], Field(min_length=3, max_length=3)]],
    Field(min_length=3, max_length=3),
]


def vec3(v: float | list[float] | tuple[float, ...] | np.ndarray, scale: float = 1.0) -> np.ndarray:
    """A :data:`Vec3` value as a float64 array of shape (3,), times ``scale``."""
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(3, float(a))
    return a * scale


class ImuSpec(BaseModel):
    """IMU datasheet figures (body FRD axes x, y, z).

    Error model of the measured rate (per axis, sensors' frame = body frame)::

        w_m = (I + S_g + M_g) w + b_g + b_gm(t) + b_rw(t) + n_g,    then saturate, quantise
        f_m = (I + S_a + M_a) f + b_a + b_arw(t) + n_a

    ``S`` diagonal scale-factor errors, ``M`` off-diagonal misalignment /
    non-orthogonality, ``b`` turn-on bias, ``b_gm`` first-order Gauss-Markov drift
    (eq. 9: ``db/dt = -beta b + A sqrt(2 beta) w``), ``b_rw`` bias random walk, ``n``
    white noise (ARW/VRW).
    """

    model_config = _SPEC

    rate_hz: float = Field(default=100.0, gt=0, description="sample rate [Hz]")
    arw_deg_per_sqrt_h: NonNegVec3 = Field(
        default=0.0, description="gyro angle random walk (white rate noise)"
    )
    vrw_mps_per_sqrt_h: NonNegVec3 = Field(
        default=0.0, description="accelerometer velocity random walk"
    )
    error_draw: Literal["random", "fixed"] = Field(
        default="random",
        description="random: bias and scale-factor fields are 1-sigma, drawn per seed; "
        "fixed: they are the signed values themselves",
    )
    gyro_bias_deg_per_h: Vec3 = Field(
        default=0.0, description="gyro turn-on bias (1-sigma, or the value)"
    )
    acc_bias_mg: Vec3 = Field(
        default=0.0, description="accelerometer turn-on bias (1-sigma, or the value)"
    )
    gyro_scale_ppm: Vec3 = Field(
        default=0.0, description="gyro scale-factor error (1-sigma, or the value)"
    )
    acc_scale_ppm: Vec3 = Field(default=0.0, description="accelerometer scale-factor error")
    gyro_misalign_mrad: NonNegVec3 = Field(
        default=0.0,
        description="1-sigma of each off-diagonal gyro misalignment / non-orthogonality element, "
        "per sensing axis (row)",
    )
    acc_misalign_mrad: NonNegVec3 = Field(
        default=0.0, description="the same for the accelerometers"
    )
    gyro_misalign_matrix_mrad: Matrix3 | None = Field(
        default=None,
        description="explicit off-diagonal gyro misalignment [mrad] (diagonal ignored); "
        "overrides gyro_misalign_mrad",
    )
    acc_misalign_matrix_mrad: Matrix3 | None = Field(
        default=None, description="the same for accelerometers"
    )
    gyro_gm_std_deg_per_h: NonNegVec3 = Field(
        default=0.0, description="Gauss-Markov drift steady-state 1-sigma (eq. 9 A)"
    )
    gyro_gm_corr_time_s: NonNegVec3 = Field(
        default=0.0, description="its correlation time 1/beta [s] (0 = no Gauss-Markov drift)"
    )
    gyro_rw_deg_per_h_per_sqrt_h: NonNegVec3 = Field(
        default=0.0, description="gyro bias random walk (rate random walk)"
    )
    acc_rw_mg_per_sqrt_h: NonNegVec3 = Field(
        default=0.0, description="accelerometer bias random walk"
    )
    gyro_lsb_deg_per_s: NonNegVec3 = Field(
        default=0.0,
        description="rate quantum (0 = none); the remainder is carried, as integrating IMUs do",
    )
    acc_lsb_mps2: NonNegVec3 = Field(default=0.0, description="specific-force quantum (0 = none)")
    gyro_range_deg_per_s: float | None = Field(
        default=None, gt=0, description="saturation |rate| (None = none)"
    )
    acc_range_mps2: float | None = Field(
        default=None, gt=0, description="saturation |specific force|"
    )
    # -- installation and environment (simulated truth only; the filter is not told them) --
    mounting_misalign_deg: Vec3 = Field(
        default=0.0,
        description="IMU-to-vehicle mounting misalignment (roll, pitch, yaw of the IMU frame in "
        "the vehicle frame) [deg]: 1-sigma per axis (random) or the value (fixed)",
    )
    vib_acc_mps2: NonNegVec3 = Field(
        default=0.0,
        description="vibration on the specific force, 1-sigma per sample at vib_ref_speed_mps "
        "[m/s^2]; scales with speed, zero at standstill",
    )
    vib_gyro_deg_per_s: NonNegVec3 = Field(
        default=0.0, description="vibration on the angular rate, the same way [deg/s]"
    )
    vib_ref_speed_mps: float = Field(
        default=15.0, gt=0, description="speed at which the vibration figures hold [m/s]"
    )
    dropout_rate_per_h: float = Field(
        default=0.0, ge=0, description="random IMU dropouts (samples lost) per hour"
    )
    dropout_duration_s: float = Field(
        default=0.02, gt=0, description="length of a dropout [s] (samples in it are not written)"
    )

    @model_validator(mode="after")
    def _nonneg_when_random(self) -> ImuSpec:
        if self.error_draw == "random":
            for name in (
                "gyro_bias_deg_per_h",
                "acc_bias_mg",
                "gyro_scale_ppm",
                "acc_scale_ppm",
                "mounting_misalign_deg",
            ):
                _check_nonneg_named(getattr(self, name), name)
        std = vec3(self.gyro_gm_std_deg_per_h)
        tau = vec3(self.gyro_gm_corr_time_s)
        if np.any((std > 0) & (tau <= 0)):
            raise ValueError("gyro_gm_std_deg_per_h > 0 needs gyro_gm_corr_time_s > 0")
        return self

    # ---- SI views -------------------------------------------------------------------------
    def noise(self) -> ImuNoise:
        """The stochastic figures in SI (:class:`fusionkit.plugin.ImuNoise`), per axis."""
        tau = vec3(self.gyro_gm_corr_time_s)
        std = vec3(self.gyro_gm_std_deg_per_h, _DEG / 3600.0)
        beta = np.where((tau > 0) & (std > 0), 1.0 / np.where(tau > 0, tau, 1.0), 0.0)
        return ImuNoise(
            gyro_psd=vec3(self.arw_deg_per_sqrt_h, _DEG / 60.0) ** 2,
            acc_psd=vec3(self.vrw_mps_per_sqrt_h, 1.0 / 60.0) ** 2,
            gyro_bias_std=np.abs(vec3(self.gyro_bias_deg_per_h, _DEG / 3600.0)),
            acc_bias_std=np.abs(vec3(self.acc_bias_mg, _MG)),
            gyro_gm_beta=beta,
            gyro_gm_std=np.where(beta > 0, std, 0.0),
            gyro_rw_psd=vec3(self.gyro_rw_deg_per_h_per_sqrt_h, _DEG / 3600.0 / 60.0) ** 2,
            acc_rw_psd=vec3(self.acc_rw_mg_per_sqrt_h, _MG / 60.0) ** 2,
        )

    def scale_std(self) -> tuple[np.ndarray, np.ndarray]:
        """Scale-factor error magnitudes ``(gyro, acc)`` as fractions, each (3,)."""
        return np.abs(vec3(self.gyro_scale_ppm, 1e-6)), np.abs(vec3(self.acc_scale_ppm, 1e-6))

    def misalign_std(self) -> tuple[np.ndarray, np.ndarray]:
        """Misalignment 1-sigma per sensing axis ``(gyro, acc)`` [rad], each (3,)."""
        return vec3(self.gyro_misalign_mrad, 1e-3), vec3(self.acc_misalign_mrad, 1e-3)


def _check_nonneg_named(v: float | list[float], name: str) -> None:
    vals = v if isinstance(v, list) else [v]
    if any(x < 0 for x in vals):
        raise ValueError(
            f"{name}: expected values >= 0 with error_draw: random (a 1-sigma); "
            "use error_draw: fixed for signed values"
        )


@dataclass(frozen=True)
class GpsSI:
    """GPS figures in SI (arrays of shape (3,), NED)."""

    rate_hz: float
    pos_std_m: np.ndarray
    vel_std_mps: np.ndarray
    pos_corr_time_s: float
    vel_corr_time_s: float
    latency_s: float


class GpsSpec(BaseModel):
    """GPS receiver figures: 1-sigma noise per NED axis, timing, satellites, faults."""

    model_config = _SPEC

    rate_hz: float = Field(default=1.0, gt=0, description="fix rate [Hz]")
    pos_std_m: NonNegVec3 = Field(default=0.0, description="position noise 1-sigma, NED [m]")
    vel_std_mps: NonNegVec3 = Field(default=0.0, description="velocity noise 1-sigma, NED [m/s]")
    pos_corr_time_s: float = Field(
        default=0.0, ge=0, description="position error Gauss-Markov correlation time (0 = white)"
    )
    pos_white_std_m: NonNegVec3 = Field(
        default=0.0,
        description="white receiver noise on top of the pos_std_m process, NED [m] (the filter's "
        "R uses the total sqrt(pos_std_m^2 + pos_white_std_m^2))",
    )
    vel_corr_time_s: float = Field(
        default=0.0, ge=0, description="velocity error correlation time (0 = white)"
    )
    latency_s: float = Field(
        default=0.0,
        ge=0,
        le=5.0,
        description="uncompensated latency: the fix stamped t is the truth at t - latency",
    )
    sats_nominal: int = Field(default=8, ge=0, le=64, description="satellites in view normally")
    sats_spread: int = Field(
        default=1, ge=0, le=10, description="the count wanders by up to this many"
    )
    pdop_nominal: float = Field(default=1.8, gt=0, description="PDOP with sats_nominal satellites")
    min_sats_for_fix: int = Field(
        default=4, ge=1, description="fewer satellites than this: no proper fix"
    )
    few_sats: Literal["nan", "degraded"] = Field(
        default="degraded",
        description="with too few satellites write NaN, or a fix with noise scaled by "
        "degraded_noise_scale (the aiding source's satellite gate must reject it)",
    )
    degraded_noise_scale: float = Field(
        default=5.0, ge=1.0, description="noise factor of degraded fixes"
    )
    scale_noise_with_pdop: bool = Field(default=False, description="noise * pdop / pdop_nominal")
    outlier_prob: float = Field(
        default=0.0, ge=0, le=1, description="probability of an outlier per epoch"
    )
    outlier_std_m: float = Field(
        default=30.0, ge=0, description="1-sigma of an outlier's offset per axis [m]"
    )
    multipath_rate_per_h: float = Field(
        default=0.0, ge=0, description="random multipath bursts per hour"
    )
    multipath_duration_s: float = Field(
        default=10.0, gt=0, description="length of a random burst [s]"
    )
    multipath_scale: float = Field(default=5.0, ge=1.0, description="noise factor during a burst")
    report_std: bool = Field(
        default=False, description="write pos_std_*/vel_std columns in gps.csv"
    )

    def si(self) -> GpsSI:
        """The noise figures in SI (``pos_std_m``: the total 1-sigma, correlated and white)."""
        pos = vec3(self.pos_std_m)
        white = vec3(self.pos_white_std_m)
        if np.any(white > 0):
            pos = np.sqrt(pos**2 + white**2)
        return GpsSI(
            self.rate_hz,
            pos,
            vec3(self.vel_std_mps),
            self.pos_corr_time_s,
            self.vel_corr_time_s,
            self.latency_s,
        )


@dataclass(frozen=True)
class OdometerSI:
    """Odometer figures in SI."""

    rate_hz: float
    speed_std_mps: float
    scale_error: float
    quant_mps: float


class OdometerSpec(BaseModel):
    """Wheel odometer: speed along body x (average over the interval ending at ``t``)."""

    model_config = _SPEC

    rate_hz: float = Field(default=10.0, gt=0, description="output rate [Hz]")
    speed_std_mps: float = Field(
        default=0.0,
        ge=0,
        description="white speed noise 1-sigma [m/s] (only while the wheels turn)",
    )
    error_draw: Literal["random", "fixed"] = Field(
        default="random", description="scale_error_pct is a 1-sigma (random) or the value (fixed)"
    )
    scale_error_pct: float = Field(default=0.0, description="scale-factor error [%]")
    quant_mps: float = Field(
        default=0.0, ge=0, description="speed quantum [m/s] (0 = none), remainder carried"
    )
    slip_rate_per_h: float = Field(
        default=0.0, ge=0, description="random wheel-slip events per hour"
    )
    slip_duration_s: float = Field(default=2.0, gt=0, description="length of a random slip [s]")
    slip_std: float = Field(
        default=0.2,
        ge=0,
        description="1-sigma of a random slip's speed factor (reported = true * (1 + slip))",
    )
    slip_per_mps2: float = Field(
        default=0.0,
        description="longitudinal tyre slip per m/s^2 of acceleration along the track "
        "(reported = true * (1 + slip_per_mps2 * a)); simulated truth only",
    )
    lever_arm_m: Vec3 = Field(
        default=0.0,
        description="measuring point (the wheel or axle centre) from the IMU, vehicle FRD [m]; "
        "simulated truth only (a file's odometer states it as inputs.odometer.lever_arm_m)",
    )

    @model_validator(mode="after")
    def _nonneg_when_random(self) -> OdometerSpec:
        if self.error_draw == "random":
            _check_nonneg_named(self.scale_error_pct, "scale_error_pct")
        return self

    def si(self) -> OdometerSI:
        """The figures in SI (scale error as a fraction)."""
        return OdometerSI(
            self.rate_hz, self.speed_std_mps, self.scale_error_pct / 100.0, self.quant_mps
        )


@dataclass(frozen=True)
class MagnetometerSI:
    """Magnetometer figures: Earth field in NED, iron model and noise [uT]."""

    rate_hz: float
    field_n_uT: np.ndarray
    noise_uT: np.ndarray
    hard_iron_uT: np.ndarray
    soft_iron: np.ndarray


class MagnetometerSpec(BaseModel):
    """Three-axis magnetometer: ``m = soft_iron @ C_bn m_n + hard_iron + noise`` [uT].

    The Earth field ``m_n = F [cos I cos D, cos I sin D, sin I]`` from intensity ``F``,
    inclination (dip, positive down) ``I`` and declination ``D`` (east of north);
    defaults are Belgrade's (the paper's site).
    """

    model_config = _SPEC

    rate_hz: float = Field(default=10.0, gt=0, description="output rate [Hz]")
    noise_uT: NonNegVec3 = Field(default=0.0, description="white noise 1-sigma per body axis [uT]")
    declination_deg: float = Field(
        default=4.5, ge=-180, le=180, description="magnetic declination, east positive [deg]"
    )
    inclination_deg: float = Field(
        default=61.0, ge=-90, le=90, description="dip, positive down [deg]"
    )
    intensity_uT: float = Field(default=47.5, ge=0, description="total field [uT]")
    hard_iron_uT: Vec3 = Field(default=0.0, description="hard-iron offset, body [uT]")
    soft_iron: Matrix3 | None = Field(
        default=None, description="soft-iron matrix (None = identity)"
    )
    # -- residual errors the user does not know (simulated truth only, drawn per seed) --
    hard_iron_std_uT: NonNegVec3 = Field(
        default=0.0, description="residual hard iron 1-sigma per body axis, drawn per seed [uT]"
    )
    soft_iron_std: float = Field(
        default=0.0,
        ge=0,
        description="residual soft iron: 1-sigma of each element of (soft_iron - I), drawn per seed",
    )
    declination_error_deg: float = Field(
        default=0.0,
        ge=-30,
        le=30,
        description="true declination minus declination_deg (the stated one the filter uses) [deg]",
    )
    declination_error_std_deg: float = Field(
        default=0.0, ge=0, description="1-sigma of a further declination error drawn per seed [deg]"
    )

    def field_n(self) -> np.ndarray:
        """Earth field in NED [uT], shape (3,)."""
        inc = self.inclination_deg * _DEG
        dec = self.declination_deg * _DEG
        return self.intensity_uT * np.array(
            [math.cos(inc) * math.cos(dec), math.cos(inc) * math.sin(dec), math.sin(inc)]
        )

    def si(self) -> MagnetometerSI:
        """The figures as arrays."""
        soft = np.eye(3) if self.soft_iron is None else np.asarray(self.soft_iron, dtype=np.float64)
        return MagnetometerSI(
            self.rate_hz, self.field_n(), vec3(self.noise_uT), vec3(self.hard_iron_uT), soft
        )


# ---- presets --------------------------------------------------------------------------------
# Table I (deterministic errors) and Table II (stochastic), as read in docs/sensors.md.
_T1_ACC_BIAS_MPS2 = (-7.17e-3, 7.506e-3, 8.25e-2)
_T1_ACC_SCALE = (-1.03e-3, -4.49e-3, -5.88e-3)
_T1_GYRO_DRIFT_DPS = (9e-3, 5.075e-3, 6.515e-3)  # printed "rad/s", read as deg/s (docs/paper-errata.md, 14)
_T1_GYRO_SCALE = (-6.493e-3, -4.99e-3, 1.72e-2)
_T2_ACC_WHITE = (6.14e-4, 7.34e-4, 2.18e-3)  # Allan deviation at tau = 1 s: m/s^2/sqrt(Hz)
_T2_ACC_RW = (6.48e-4, 5.73e-4, 1.94e-3)  # bias random walk, m/s^2 per sqrt(h)
_T2_GYRO_WHITE = (9.79e-4, 1.3e-2, 7.9e-4)  # Allan deviation at tau = 1 s: deg/s/sqrt(Hz)
_T2_GYRO_RW = (8.4e-3, 8.71e-3, 0.0)  # bias random walk, deg/s per sqrt(h); z: "-"

#: Residual fraction of Table I's scale factors / accelerometer biases after lab calibration.
PAPER_CALIBRATION_RESIDUAL = 0.1


def _r(x: float) -> float:
    return float(f"{x:.6g}")


_PAPER_COMMON_IMU: dict[str, Any] = {
    "rate_hz": 100.0,
    "arw_deg_per_sqrt_h": [_r(v * 60.0) for v in _T2_GYRO_WHITE],
    "vrw_mps_per_sqrt_h": [_r(v * 60.0) for v in _T2_ACC_WHITE],
    "gyro_rw_deg_per_h_per_sqrt_h": [_r(v * 3600.0) for v in _T2_GYRO_RW],
    "acc_rw_mg_per_sqrt_h": [_r(v / _MG) for v in _T2_ACC_RW],
    "gyro_gm_std_deg_per_h": 0.0,
    "gyro_gm_corr_time_s": 0.0,
    "gyro_lsb_deg_per_s": _r(40.0 / 65536.0),  # assumed 16-bit converter over +-20 deg/s
    "acc_lsb_mps2": _r(40.0 / 65536.0),  # assumed 16-bit converter over +-20 m/s^2
    "gyro_range_deg_per_s": 20.0,  # Sfim I1426
    "acc_range_mps2": 20.0,  # Sfim JT21
}
_PAPER_GPS: dict[str, Any] = {
    "rate_hz": 1.0,
    "pos_std_m": [2.5, 2.5, 5.0],  # u-blox "declared accuracy 5 m" read as 2-sigma horizontal
    "vel_std_mps": [0.1, 0.1, 0.2],
    "sats_nominal": 7,
    "sats_spread": 1,
    "pdop_nominal": 2.2,
}
_PAPER_ODO: dict[str, Any] = {
    "rate_hz": 10.0,
    "speed_std_mps": 0.05,
    "scale_error_pct": 0.5,
    "quant_mps": 0.01,
}
_PAPER_MAG: dict[str, Any] = {
    "rate_hz": 10.0,
    "noise_uT": 0.2,
    "declination_deg": 4.5,
    "inclination_deg": 61.0,
    "intensity_uT": 47.5,
}

#: Named sensor sets: ``{preset: {section: {field: value}}}``. See docs/sensors.md.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "paper": {
        "imu": {
            **_PAPER_COMMON_IMU,
            "error_draw": "random",
            # turn-on drift: not removed by lab calibration, calibrated at each coarse alignment
            "gyro_bias_deg_per_h": [_r(abs(v) * 3600.0) for v in _T1_GYRO_DRIFT_DPS],
            "acc_bias_mg": [
                _r(abs(v) / _MG * PAPER_CALIBRATION_RESIDUAL) for v in _T1_ACC_BIAS_MPS2
            ],
            "gyro_scale_ppm": [
                _r(abs(v) * 1e6 * PAPER_CALIBRATION_RESIDUAL) for v in _T1_GYRO_SCALE
            ],
            "acc_scale_ppm": [_r(abs(v) * 1e6 * PAPER_CALIBRATION_RESIDUAL) for v in _T1_ACC_SCALE],
            "gyro_misalign_mrad": 0.5,
            "acc_misalign_mrad": 0.5,
        },
        "gps": _PAPER_GPS,
        "odometer": _PAPER_ODO,
        "magnetometer": _PAPER_MAG,
    },
    "paper_raw": {
        "imu": {
            **_PAPER_COMMON_IMU,
            "error_draw": "fixed",
            "gyro_bias_deg_per_h": [_r(v * 3600.0) for v in _T1_GYRO_DRIFT_DPS],
            "acc_bias_mg": [_r(v / _MG) for v in _T1_ACC_BIAS_MPS2],
            "gyro_scale_ppm": [_r(v * 1e6) for v in _T1_GYRO_SCALE],
            "acc_scale_ppm": [_r(v * 1e6) for v in _T1_ACC_SCALE],
            "gyro_misalign_mrad": 1.0,
            "acc_misalign_mrad": 1.0,
        },
        "gps": _PAPER_GPS,
        "odometer": _PAPER_ODO,
        "magnetometer": _PAPER_MAG,
    },
    "consumer_mems": {
        "imu": {
            "rate_hz": 100.0,
            "arw_deg_per_sqrt_h": 0.5,
            "vrw_mps_per_sqrt_h": 0.15,
            "gyro_bias_deg_per_h": 360.0,
            "acc_bias_mg": 20.0,
            "gyro_scale_ppm": 3000.0,
            "acc_scale_ppm": 3000.0,
            "gyro_misalign_mrad": 2.0,
            "acc_misalign_mrad": 2.0,
            "gyro_gm_std_deg_per_h": 10.0,
            "gyro_gm_corr_time_s": 100.0,
            "gyro_rw_deg_per_h_per_sqrt_h": 10.0,
            "acc_rw_mg_per_sqrt_h": 0.1,
            "gyro_lsb_deg_per_s": 0.061,
            "acc_lsb_mps2": 0.0048,
            "gyro_range_deg_per_s": 2000.0,
            "acc_range_mps2": 156.9,
        },
        "gps": {
            "rate_hz": 1.0,
            "pos_std_m": [2.5, 2.5, 5.0],
            "vel_std_mps": [0.1, 0.1, 0.2],
            "sats_nominal": 9,
            "pdop_nominal": 1.6,
        },
        "odometer": {
            "rate_hz": 10.0,
            "speed_std_mps": 0.1,
            "scale_error_pct": 1.0,
            "quant_mps": 0.01,
        },
        "magnetometer": {"rate_hz": 10.0, "noise_uT": 0.5},
    },
    "tactical": {
        "imu": {
            "rate_hz": 100.0,
            "arw_deg_per_sqrt_h": 0.1,
            "vrw_mps_per_sqrt_h": 0.03,
            "gyro_bias_deg_per_h": 1.0,
            "acc_bias_mg": 1.0,
            "gyro_scale_ppm": 100.0,
            "acc_scale_ppm": 300.0,
            "gyro_misalign_mrad": 0.1,
            "acc_misalign_mrad": 0.1,
            "gyro_gm_std_deg_per_h": 0.3,
            "gyro_gm_corr_time_s": 3600.0,
            "gyro_rw_deg_per_h_per_sqrt_h": 0.1,
            "acc_rw_mg_per_sqrt_h": 0.01,
            "gyro_range_deg_per_s": 1000.0,
            "acc_range_mps2": 490.0,
        },
        "gps": {
            "rate_hz": 1.0,
            "pos_std_m": [1.0, 1.0, 2.0],
            "vel_std_mps": [0.03, 0.03, 0.05],
            "sats_nominal": 10,
            "pdop_nominal": 1.4,
        },
        "odometer": {
            "rate_hz": 10.0,
            "speed_std_mps": 0.02,
            "scale_error_pct": 0.2,
            "quant_mps": 0.01,
        },
        "magnetometer": {"rate_hz": 10.0, "noise_uT": 0.1},
    },
    "yardstick": {
        "imu": {
            "rate_hz": 100.0,
            "arw_deg_per_sqrt_h": 0.3,
            "vrw_mps_per_sqrt_h": 0.1,
            "gyro_bias_deg_per_h": 20.0,
            "acc_bias_mg": 3.0,
        },
        "gps": {"rate_hz": 1.0, "pos_std_m": 2.0, "vel_std_mps": 0.1},
        "odometer": {"rate_hz": 10.0, "speed_std_mps": 0.05},
        "magnetometer": {"rate_hz": 10.0, "noise_uT": 0.2},
    },
}

PresetName = Literal["paper", "paper_raw", "consumer_mems", "tactical", "yardstick"]

#: ``sensors.world: realistic``: the installation and environment errors of a consumer/automotive
#: installation that the ``ideal`` world (the "ideal bound") leaves out. They fill only the fields
#: that neither the config nor its preset sets. Sources of each figure: docs/sensors.md.
REALISTIC_WORLD: dict[str, dict[str, Any]] = {
    "imu": {
        "mounting_misalign_deg": 0.3,  # bracket / installation tolerance, 1-sigma per axis
        "vib_acc_mps2": 0.05,  # in-band (100 Hz) car-body vibration at 15 m/s
        "vib_gyro_deg_per_s": 0.03,
        "vib_ref_speed_mps": 15.0,
        "dropout_rate_per_h": 30.0,  # a lost pair of samples every two minutes
        "dropout_duration_s": 0.02,
    },
    "gps": {
        "pos_corr_time_s": 30.0,  # atmosphere / multipath residuals of a code receiver
        "pos_white_std_m": 0.5,  # code tracking noise
        "multipath_rate_per_h": 12.0,
        "multipath_duration_s": 8.0,
        "multipath_scale": 3.0,
    },
    "odometer": {
        "scale_error_pct": 0.5,  # tyre radius: pressure, load, wear
        "slip_per_mps2": 0.005,  # longitudinal slip, ~0.5 % per m/s^2 on dry asphalt
        "slip_rate_per_h": 4.0,  # wheel spin / lock-up events
        "slip_duration_s": 1.5,
        "slip_std": 0.05,
        "lever_arm_m": [-1.3, 0.0, 0.35],  # rear-axle centre behind and below the IMU
    },
    "magnetometer": {
        "hard_iron_std_uT": 1.0,  # residual after an in-vehicle calibration
        "soft_iron_std": 0.01,
        "declination_error_std_deg": 0.4,  # global-model declination uncertainty
    },
}

WorldName = Literal["ideal", "realistic"]


def preset_names() -> list[str]:
    """The names :attr:`SensorsSpec.preset` accepts."""
    return list(PRESETS)


class SensorsSpec(BaseModel):
    """The ``sensors`` section: one spec per sensor, optionally filled from a preset.

    ``preset`` names a set in :data:`PRESETS`; every field given explicitly wins over
    the preset's (merged per section, so ``imu: {acc_bias_mg: 3}`` keeps the rest of the
    preset's IMU figures). Without a preset, omitted fields are error-free (zero).
    """

    model_config = _SPEC

    preset: PresetName | None = Field(
        default=None, description="named sensor set filling omitted fields"
    )
    world: WorldName = Field(
        default="ideal",
        description="ideal: only the figures given (the ideal bound); realistic: also the "
        "installation and environment errors of REALISTIC_WORLD where neither the config nor "
        "the preset sets a figure",
    )
    imu: ImuSpec = Field(default_factory=lambda: ImuSpec())
    gps: GpsSpec = Field(default_factory=lambda: GpsSpec())
    odometer: OdometerSpec = Field(default_factory=lambda: OdometerSpec())
    magnetometer: MagnetometerSpec = Field(default_factory=lambda: MagnetometerSpec())

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        name = data.get("preset")
        layers: list[dict[str, dict[str, Any]]] = []
        if data.get("world") == "realistic":
            layers.append(REALISTIC_WORLD)
        if isinstance(name, str) and name in PRESETS:
            layers.append(PRESETS[name])
        # an unknown preset name fails the Literal check on `preset`
        if not layers:
            return data
        out = dict(data)
        for section in ("imu", "gps", "odometer", "magnetometer"):
            fill: dict[str, Any] = {}
            for layer in layers:  # later layers win: world < preset < the config's own fields
                fill.update(copy.deepcopy(layer.get(section, {})))
            if not fill:
                continue
            own = out.get(section)
            if own is None:
                out[section] = fill
            elif isinstance(own, dict):
                out[section] = {**fill, **own}
            # a model instance given programmatically is taken as complete
        return out
