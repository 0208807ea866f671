"""Builtin damping policies (the ``damping`` slot; eqs. 7-8, 10): ``none``, ``fixed``,
``maneuver_adaptive`` (the paper) and ``scheduled`` (its stated future work).

A policy returns the magnitudes ``(k1 [1/s], k2 [1/m])`` for the coming block; the
stable signs live in the error model's ``K_u`` (:func:`fusionkit.nav.errormodel.control_gain`).
Policies see one :class:`~fusionkit.plugin.EpochInfo` per aiding epoch, never samples.
Every gain set a config can produce is checked for stability at ``update_dt_s``
(:func:`fusionkit.nav.damping.check_stable`).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from fusionkit.nav import damping as dm
from fusionkit.plugin import BuildContext, ComponentSpec, DampingPolicy, EpochInfo, Params, hookimpl

#: Table III's gains in SI (k1 = 20.5e-3 1/s; k2 = 12.35e-6 and 10.35e-6 1/m).
TABLE3_K1 = 20.5e-3
TABLE3_K2_HIGH = 12.35e-6
TABLE3_K2_LOW = 10.35e-6

Mode = Literal["FINE", "NAV", "PRED"]


# --- none -------------------------------------------------------------------------------------


class NoneParams(Params):
    """``none`` has no params."""


class NoDamping(DampingPolicy):
    """No damping: ``(0, 0)`` always (the free INS between updates)."""

    def gains(self, info: EpochInfo) -> tuple[float, float]:
        return 0.0, 0.0


# --- fixed ------------------------------------------------------------------------------------


class FixedParams(Params):
    """Constant gains, given either as ``xi`` + ``w0_radps`` (eq. 8) or as ``k1_per_s`` +
    ``k2_per_m``; neither means Table III's first row (k1 = 0.0205 1/s, k2 = 12.35e-6 1/m)."""

    xi: float | None = Field(None, gt=0.0, description="damping ratio of eq. 8")
    w0_radps: float | None = Field(None, gt=0.0, description="natural frequency of eq. 8 [rad/s]")
    k1_per_s: float | None = Field(None, ge=0.0, description="velocity gain k1 [1/s]")
    k2_per_m: float | None = Field(None, ge=0.0, description="tilt gain k2 [1/m]")
    update_dt_s: float = Field(1.0, gt=0.0, description="interval the gains are applied at [s]")
    eq7_drift_radps: float | None = Field(
        None, gt=0.0, description="optional eq. 7 check: horizontal gyro drift [rad/s]"
    )
    eq7_tilt_rad: float | None = Field(
        None,
        gt=0.0,
        description="optional eq. 7 check: tolerated tilt [rad] (linear zone, 2-3 deg)",
    )
    active_modes: tuple[Mode, ...] = Field(
        ("FINE", "NAV", "PRED"), description="regimes in which the gains apply (else 0, 0)"
    )

    @model_validator(mode="after")
    def _check(self) -> FixedParams:
        xw = (self.xi is not None, self.w0_radps is not None)
        kk = (self.k1_per_s is not None, self.k2_per_m is not None)
        if any(xw) and any(kk):
            raise ValueError("give either xi + w0_radps or k1_per_s + k2_per_m, not both")
        if any(xw) and not all(xw):
            raise ValueError("xi and w0_radps go together: give both")
        if any(kk) and not all(kk):
            raise ValueError("k1_per_s and k2_per_m go together: give both")
        k1, k2 = self.resolved()
        dm.check_stable(k1, k2, self.update_dt_s)
        if (self.eq7_drift_radps is None) != (self.eq7_tilt_rad is None):
            raise ValueError("the eq. 7 check needs both eq7_drift_radps and eq7_tilt_rad")
        if self.eq7_drift_radps is not None and self.eq7_tilt_rad is not None:
            _, w0 = dm.xi_w0_from_gains(k1, k2)
            need = dm.w0_min(self.eq7_drift_radps, self.eq7_tilt_rad)
            if w0 <= need:
                raise ValueError(
                    f"w0={w0:.6g} rad/s violates eq. 7: w0 > 1.46 drift/tilt = {need:.6g} rad/s "
                    f"(eq7_drift_radps={self.eq7_drift_radps:g}, "
                    f"eq7_tilt_rad={self.eq7_tilt_rad:g})"
                )
        return self

    def resolved(self) -> tuple[float, float]:
        """``(k1 [1/s], k2 [1/m])`` of whichever form was given."""
        if self.xi is not None and self.w0_radps is not None:
            return dm.gains_from_xi_w0(self.xi, self.w0_radps)
        if self.k1_per_s is not None and self.k2_per_m is not None:
            return self.k1_per_s, self.k2_per_m
        return TABLE3_K1, TABLE3_K2_HIGH


class FixedDamping(DampingPolicy):
    """Constant ``(k1, k2)`` in the active regimes (the paper's 'suggested values', eq. 8)."""

    def __init__(self, params: FixedParams) -> None:
        self.params = params
        self.k1, self.k2 = params.resolved()

    def gains(self, info: EpochInfo) -> tuple[float, float]:
        if info.mode in self.params.active_modes:
            return self.k1, self.k2
        return 0.0, 0.0


# --- maneuver_adaptive ------------------------------------------------------------------------


class ManeuverAdaptiveParams(Params):
    """The paper's adaptation: nominal gains while GPS is present; raised gains while GPS is
    absent *and* the vehicle manoeuvres. The manoeuvre detector switches on when the
    horizontal specific force exceeds ``f_on_mps2`` or the turn rate exceeds
    ``turn_on_radps``, and off only when both are below their ``*_off`` levels and
    ``hold_s`` has passed since the last on-detection (hysteresis)."""

    nominal_k1_per_s: float = Field(TABLE3_K1, ge=0.0, description="k1 while GPS is present [1/s]")
    nominal_k2_per_m: float = Field(
        TABLE3_K2_LOW, ge=0.0, description="k2 while GPS is present [1/m]"
    )
    maneuver_k1_per_s: float = Field(
        TABLE3_K1, ge=0.0, description="k1 in a manoeuvring outage [1/s]"
    )
    maneuver_k2_per_m: float = Field(
        TABLE3_K2_HIGH, ge=0.0, description="k2 in a manoeuvring outage [1/m]"
    )
    f_on_mps2: float = Field(
        1.0, ge=0.0, description="manoeuvre on: horizontal specific force [m/s^2]"
    )
    f_off_mps2: float = Field(0.5, ge=0.0, description="manoeuvre off below this [m/s^2]")
    turn_on_radps: float = Field(0.1, ge=0.0, description="manoeuvre on: |yaw rate| [rad/s]")
    turn_off_radps: float = Field(0.05, ge=0.0, description="manoeuvre off below this [rad/s]")
    hold_s: float = Field(
        5.0, ge=0.0, description="minimum time in manoeuvre after the last on [s]"
    )
    use_block_max: bool = Field(
        False, description="detect on the block's largest specific force instead of its mean"
    )
    latch_at_outage: bool = Field(
        False,
        description="decide once, at the first epoch without GPS, and keep it for the outage "
        "(the paper's 'at the moment of losing the valid GPS data')",
    )
    update_dt_s: float = Field(1.0, gt=0.0, description="interval the gains are applied at [s]")

    @model_validator(mode="after")
    def _check(self) -> ManeuverAdaptiveParams:
        if self.f_off_mps2 > self.f_on_mps2:
            raise ValueError(
                f"f_off_mps2={self.f_off_mps2:g} must not exceed "
                f"f_on_mps2={self.f_on_mps2:g} (hysteresis)"
            )
        if self.turn_off_radps > self.turn_on_radps:
            raise ValueError(
                f"turn_off_radps={self.turn_off_radps:g} must not exceed "
                f"turn_on_radps={self.turn_on_radps:g} (hysteresis)"
            )
        dm.check_stable(self.nominal_k1_per_s, self.nominal_k2_per_m, self.update_dt_s, "nominal_")
        dm.check_stable(self.maneuver_k1_per_s, self.maneuver_k2_per_m, self.update_dt_s, "maneuver_")
        return self


class ManeuverDetector:
    """On/off hysteresis with a hold time on (specific force, turn rate)."""

    def __init__(self, f_on: float, f_off: float, w_on: float, w_off: float, hold_s: float) -> None:
        self.f_on, self.f_off, self.w_on, self.w_off, self.hold_s = f_on, f_off, w_on, w_off, hold_s
        self.reset()

    def reset(self) -> None:
        self.active = False
        self.t_on = -math.inf

    def update(self, t: float, f_h: float, turn: float) -> bool:
        """Feed one epoch; returns whether the vehicle is manoeuvring."""
        if f_h > self.f_on or turn > self.w_on:
            self.active = True
            self.t_on = t
        elif (
            self.active and f_h < self.f_off and turn < self.w_off and t - self.t_on >= self.hold_s
        ):
            self.active = False
        return self.active


class ManeuverAdaptiveDamping(DampingPolicy):
    """The paper's policy (section VI, conclusion); see :class:`ManeuverAdaptiveParams`."""

    def __init__(self, params: ManeuverAdaptiveParams) -> None:
        self.params = params
        p = params
        self.detector = ManeuverDetector(
            p.f_on_mps2, p.f_off_mps2, p.turn_on_radps, p.turn_off_radps, p.hold_s
        )
        self.reset()

    def reset(self) -> None:
        self.detector.reset()
        self._latched: bool | None = None

    @property
    def maneuvering(self) -> bool:
        """The detector's current state (for logs)."""
        return self.detector.active

    def gains(self, info: EpochInfo) -> tuple[float, float]:
        p = self.params
        f = info.f_h_max_mps2 if p.use_block_max else info.f_h_mps2
        man = self.detector.update(info.t, abs(f), abs(info.turn_rate_radps))
        if info.gps_available:
            self._latched = None
            raised = False
        elif p.latch_at_outage:
            if self._latched is None:
                self._latched = man
            raised = self._latched
        else:
            raised = man
        if raised:
            return p.maneuver_k1_per_s, p.maneuver_k2_per_m
        return p.nominal_k1_per_s, p.nominal_k2_per_m


# --- scheduled --------------------------------------------------------------------------------


class ScheduledParams(Params):
    """Beyond the paper: during outages ``w0`` rises smoothly with the (low-passed)
    horizontal specific force, from ``w0_nominal_radps`` at ``f_low_mps2`` to
    ``w0_max_radps`` at ``f_high_mps2`` (a C1 smoothstep); ``k1 = 2 xi w0``,
    ``k2 = w0^2 / g``. While GPS is present: the nominal gains."""

    xi: float = Field(0.93, gt=0.0, description="damping ratio (Table III's first row: 0.93)")
    w0_nominal_radps: float = Field(
        0.0101,
        gt=0.0,
        description="w0 with GPS and in calm outages [rad/s] (Table III k2=10.35e-6)",
    )
    w0_max_radps: float = Field(0.015, gt=0.0, description="w0 at and above f_high_mps2 [rad/s]")
    f_low_mps2: float = Field(0.3, ge=0.0, description="acceleration level where the rise starts")
    f_high_mps2: float = Field(2.0, gt=0.0, description="acceleration level of the full rise")
    tau_s: float = Field(
        2.0, ge=0.0, description="time constant of the low-pass on f_h [s] (0 = none)"
    )
    use_block_max: bool = Field(False, description="schedule on the block's largest specific force")
    update_dt_s: float = Field(1.0, gt=0.0, description="interval the gains are applied at [s]")

    @model_validator(mode="after")
    def _check(self) -> ScheduledParams:
        if self.w0_max_radps < self.w0_nominal_radps:
            raise ValueError(
                f"w0_max_radps={self.w0_max_radps:g} must be >= "
                f"w0_nominal_radps={self.w0_nominal_radps:g}"
            )
        if self.f_high_mps2 <= self.f_low_mps2:
            raise ValueError(
                f"f_high_mps2={self.f_high_mps2:g} must exceed f_low_mps2={self.f_low_mps2:g}"
            )
        for w0 in (self.w0_nominal_radps, self.w0_max_radps):
            dm.check_stable(*dm.gains_from_xi_w0(self.xi, w0), self.update_dt_s)
        return self


def smoothstep(s: float) -> float:
    """``3 s^2 - 2 s^3`` on [0, 1], clamped: 0 -> 0, 1 -> 1, zero slope at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class ScheduledDamping(DampingPolicy):
    """Gains as a continuous function of the measured acceleration level (see params)."""

    def __init__(self, params: ScheduledParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._f: float | None = None

    def w0(self, f_h: float) -> float:
        """Scheduled natural frequency [rad/s] at acceleration level ``f_h`` [m/s^2]."""
        p = self.params
        s = smoothstep((f_h - p.f_low_mps2) / (p.f_high_mps2 - p.f_low_mps2))
        return p.w0_nominal_radps + s * (p.w0_max_radps - p.w0_nominal_radps)

    def gains(self, info: EpochInfo) -> tuple[float, float]:
        p = self.params
        f = abs(info.f_h_max_mps2 if p.use_block_max else info.f_h_mps2)
        if self._f is None or p.tau_s == 0.0:
            self._f = f
        else:
            a = 1.0 - math.exp(-max(info.dt, 0.0) / p.tau_s)
            self._f += a * (f - self._f)
        w0 = p.w0_nominal_radps if info.gps_available else self.w0(self._f)
        return dm.gains_from_xi_w0(p.xi, w0)


# --- registration -----------------------------------------------------------------------------


def make_none(params: NoneParams, ctx: BuildContext) -> NoDamping:
    return NoDamping()


def make_fixed(params: FixedParams, ctx: BuildContext) -> FixedDamping:
    return FixedDamping(params)


def make_maneuver_adaptive(
    params: ManeuverAdaptiveParams, ctx: BuildContext
) -> ManeuverAdaptiveDamping:
    return ManeuverAdaptiveDamping(params)


def make_scheduled(params: ScheduledParams, ctx: BuildContext) -> ScheduledDamping:
    return ScheduledDamping(params)


@hookimpl
def fusionkit_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec("damping", "none", NoneParams, make_none, "no damping: k1 = k2 = 0"),
        ComponentSpec(
            "damping", "fixed", FixedParams, make_fixed,
            "constant gains (eq. 8: xi + w0, or k1 + k2; default Table III: 0.0205/s, 12.35e-6/m)",
        ),
        ComponentSpec(
            "damping", "maneuver_adaptive", ManeuverAdaptiveParams, make_maneuver_adaptive,
            "the paper's policy: raised gains when GPS is lost while manoeuvring (hysteresis)",
        ),
        ComponentSpec(
            "damping", "scheduled", ScheduledParams, make_scheduled,
            "beyond the paper: w0 a smooth function of the acceleration level during outages",
        ),
    ]  # fmt: skip
