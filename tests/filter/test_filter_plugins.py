"""The builtin error-model and damping plugins: contracts, validators, policy behaviour."""

from __future__ import annotations

import math

import fusionkit_builtins.damping as dp
import fusionkit_builtins.error_models as emp
import numpy as np
import pytest
from fk_filter_helpers import make_nav
from pydantic import ValidationError

from fusionkit import testing
from fusionkit.nav import damping as dm
from fusionkit.nav import errormodel as em
from fusionkit.plugin import EpochInfo


def _spec(module, name):
    return next(s for s in module.fusionkit_register_components() if s.name == name)


def test_plugins_pass_the_contract_checks():
    assert {s.name for s in testing.check_plugin(dp)} == {
        "none",
        "fixed",
        "maneuver_adaptive",
        "scheduled",
    }
    assert {s.name for s in testing.check_plugin(emp)} == {"stancic15", "conventional15"}
    ctx = testing.build_context()
    noise = testing.imu_noise()
    nav = testing.nav_state()
    for name, params in (
        ("stancic15", {}),
        ("stancic15", {"frame": "ned", "vertical_gain": 1.0}),
        ("stancic15", {"discretization": "van_loan"}),
        ("conventional15", {}),
    ):
        spec = _spec(emp, name)
        model = spec.factory(spec.params(**params), ctx)
        testing.check_error_model(model, nav, np.array([0.3, 0.1, -9.8]), noise, 1.0, name=name)
    for spec in dp.fusionkit_register_components():
        testing.check_damping_policy(spec.factory(spec.params(), ctx), name=spec.name)


def test_error_model_factories_pass_params_through():
    ctx = testing.build_context()
    m = _spec(emp, "stancic15").factory(
        emp.Stancic15Params(frame="ned", vertical_gain=2.5, taylor_order=6), ctx
    )
    assert (
        isinstance(m, em.Stancic15) and m.frame == "ned" and m.vertical_gain == 2.5 and m.order == 6
    )
    c = _spec(emp, "conventional15").factory(emp.Conventional15Params(), ctx)
    assert isinstance(c, em.Conventional15) and not np.any(c.control_matrix(None))
    with pytest.raises(ValidationError):
        emp.Stancic15Params(frame="enu")
    with pytest.raises(ValidationError):
        emp.Stancic15Params(name="x")  # the registry's tag is not a param


def _info(t, gps=True, f=0.0, turn=0.0, mode=None, dt=1.0, f_max=None):
    mode = mode or ("NAV" if gps else "PRED")
    return EpochInfo(t, mode, gps, f, f if f_max is None else f_max, turn, 10.0, dt)


def test_fixed_forms_and_validators():
    a = dp.FixedParams(xi=0.9, w0_radps=0.01)
    k1, k2 = a.resolved()
    assert np.isclose(k1, 0.018) and np.isclose(k2, 1e-4 / dm.G_NOMINAL)
    assert dp.FixedParams(k1_per_s=0.03, k2_per_m=2e-5).resolved() == (0.03, 2e-5)
    assert dp.FixedParams().resolved() == (0.0205, 12.35e-6)  # Table III, first row
    with pytest.raises(ValidationError, match="either xi \\+ w0_radps or k1_per_s \\+ k2_per_m"):
        dp.FixedParams(xi=0.9, w0_radps=0.01, k1_per_s=0.02, k2_per_m=1e-5)
    with pytest.raises(ValidationError, match="give both"):
        dp.FixedParams(xi=0.9)
    with pytest.raises(ValidationError, match="give both"):
        dp.FixedParams(k2_per_m=1e-5)
    # Table III read literally: unstable at 1 Hz, rejected with the values named
    with pytest.raises(
        ValidationError, match="k1_per_s=20.5, k2_per_m=12.35 are unstable at dt=1 s"
    ):
        dp.FixedParams(k1_per_s=20.5, k2_per_m=12.35)
    # ... but fine at a 10 ms update interval? no: k1 dt = 0.205 passes the step rule only
    dp.FixedParams(k1_per_s=0.3, k2_per_m=1e-5, update_dt_s=1.0)
    with pytest.raises(ValidationError, match="k1\\*dt=0.6 > 0.5"):
        dp.FixedParams(k1_per_s=0.3, k2_per_m=1e-5, update_dt_s=2.0)
    # eq. 7: drift 9e-3 deg/s, 2.5 deg tilt -> w0_min 5.3 mrad/s: Table III's 11 mrad/s passes
    dp.FixedParams(eq7_drift_radps=math.radians(9e-3), eq7_tilt_rad=math.radians(2.5))
    with pytest.raises(ValidationError, match="violates eq. 7"):
        dp.FixedParams(
            xi=0.7,
            w0_radps=0.004,
            eq7_drift_radps=math.radians(9e-3),
            eq7_tilt_rad=math.radians(2.5),
        )
    with pytest.raises(ValidationError, match="needs both"):
        dp.FixedParams(eq7_drift_radps=1e-4)


def test_fixed_policy_and_active_modes():
    pol = dp.FixedDamping(dp.FixedParams(active_modes=("PRED",)))
    assert pol.gains(_info(1.0, gps=True)) == (0.0, 0.0)
    assert pol.gains(_info(2.0, gps=False)) == (0.0205, 12.35e-6)
    assert dp.NoDamping().gains(_info(0.0, gps=False)) == (0.0, 0.0)


def test_maneuver_adaptive_switching_and_hysteresis():
    p = dp.ManeuverAdaptiveParams(hold_s=3.0)
    pol = dp.ManeuverAdaptiveDamping(p)
    nom = (p.nominal_k1_per_s, p.nominal_k2_per_m)
    man = (p.maneuver_k1_per_s, p.maneuver_k2_per_m)
    assert man[1] > nom[1]
    # GPS present: nominal even while manoeuvring
    assert pol.gains(_info(0.0, gps=True, f=3.0)) == nom
    assert pol.maneuvering
    # GPS lost while manoeuvring: raised
    assert pol.gains(_info(1.0, gps=False, f=2.0)) == man
    # between the on and off levels: stays raised
    assert pol.gains(_info(2.0, gps=False, f=0.7)) == man
    # below off, but within hold_s of the last on-detection (t=1): still raised
    assert pol.gains(_info(3.0, gps=False, f=0.1)) == man
    # hold_s passed and both signals below off: nominal
    assert pol.gains(_info(4.0, gps=False, f=0.1)) == nom
    # turn rate alone switches it on
    assert pol.gains(_info(5.0, gps=False, turn=0.2)) == man
    # the off needs both below their levels: a turn above turn_off keeps it on
    assert pol.gains(_info(9.0, gps=False, f=0.1, turn=0.07)) == man
    assert pol.gains(_info(10.0, gps=False, f=0.1, turn=0.01)) == nom
    # calm outage: nominal; reset forgets the detector
    pol.gains(_info(11.0, gps=False, f=5.0))
    pol.reset()
    assert not pol.maneuvering
    assert pol.gains(_info(12.0, gps=False, f=0.0)) == nom
    # block maximum instead of the mean
    pm = dp.ManeuverAdaptiveDamping(dp.ManeuverAdaptiveParams(use_block_max=True))
    assert pm.gains(_info(0.0, gps=False, f=0.2, f_max=2.0)) == man


def test_maneuver_adaptive_latch_at_outage():
    p = dp.ManeuverAdaptiveParams(latch_at_outage=True, hold_s=0.0)
    pol = dp.ManeuverAdaptiveDamping(p)
    man = (p.maneuver_k1_per_s, p.maneuver_k2_per_m)
    nom = (p.nominal_k1_per_s, p.nominal_k2_per_m)
    pol.gains(_info(0.0, gps=True, f=2.0))
    assert pol.gains(_info(1.0, gps=False, f=2.0)) == man  # manoeuvring when GPS was lost
    assert pol.gains(_info(2.0, gps=False, f=0.0)) == man  # kept for the outage
    assert pol.gains(_info(3.0, gps=True, f=0.0)) == nom
    assert pol.gains(_info(4.0, gps=False, f=0.0)) == nom  # calm when this outage began
    assert pol.gains(_info(5.0, gps=False, f=3.0)) == nom  # ... kept, despite a manoeuvre


def test_maneuver_adaptive_validators():
    with pytest.raises(ValidationError, match="f_off_mps2=2 must not exceed f_on_mps2=1"):
        dp.ManeuverAdaptiveParams(f_off_mps2=2.0)
    with pytest.raises(ValidationError, match="turn_off_radps"):
        dp.ManeuverAdaptiveParams(turn_off_radps=0.5)
    with pytest.raises(ValidationError, match="unstable"):
        dp.ManeuverAdaptiveParams(maneuver_k1_per_s=20.5, maneuver_k2_per_m=12.35)


def test_scheduled_is_smooth_monotone_and_nominal_with_gps():
    p = dp.ScheduledParams(tau_s=0.0)
    pol = dp.ScheduledDamping(p)
    fs = np.linspace(0.0, 3.0, 301)
    w = np.array([pol.w0(f) for f in fs])
    assert np.all(np.diff(w) >= 0)
    assert np.isclose(w[0], p.w0_nominal_radps) and np.isclose(w[-1], p.w0_max_radps)
    assert np.max(np.abs(np.diff(w))) < 0.02 * (p.w0_max_radps - p.w0_nominal_radps)  # no jumps
    # C1 at the ends of the ramp (zero slope)
    e = 1e-4
    assert (pol.w0(p.f_low_mps2 + e) - pol.w0(p.f_low_mps2)) / e < 1e-3
    k1, k2 = pol.gains(_info(0.0, gps=False, f=3.0))
    assert np.isclose(k1, 2 * p.xi * p.w0_max_radps) and np.isclose(
        k2, p.w0_max_radps**2 / dm.G_NOMINAL
    )
    assert np.allclose(
        pol.gains(_info(1.0, gps=True, f=3.0)), dm.gains_from_xi_w0(p.xi, p.w0_nominal_radps)
    )
    # the low-pass: a step in f_h reaches 1 - 1/e of the way after tau_s
    lp = dp.ScheduledDamping(dp.ScheduledParams(tau_s=4.0, f_low_mps2=0.0, f_high_mps2=100.0))
    lp.gains(_info(0.0, gps=False, f=0.0))
    for k in range(4):
        lp.gains(_info(1.0 + k, gps=False, f=10.0))
    assert np.isclose(lp._f, 10.0 * (1 - np.exp(-1.0)))
    with pytest.raises(ValidationError, match="w0_max_radps"):
        dp.ScheduledParams(w0_max_radps=0.005)
    with pytest.raises(ValidationError, match="f_high_mps2"):
        dp.ScheduledParams(f_low_mps2=2.0, f_high_mps2=1.0)
    with pytest.raises(ValidationError, match="unstable"):
        dp.ScheduledParams(w0_max_radps=1.0)


def test_policies_drive_a_stable_closed_loop():
    """Every default policy's gains, through K_u, give a stable damped horizontal loop."""
    nav = make_nav(45.0, [0.0, 0.0, 0.0], rpy_deg=(0.0, 0.0, 0.0), h=0.0)
    model = em.Stancic15(vertical_gain=3.0)
    F, _ = model.continuous(nav, [0.0, 0.0, -9.806], testing.imu_noise())
    keep = [0, 1, 3, 4]
    for spec in dp.fusionkit_register_components():
        pol = spec.factory(spec.params(), testing.build_context())
        for info in testing.epoch_infos():
            k1, k2 = pol.gains(info)
            A = F - model.control_matrix(nav) @ model.control_gain(k1, k2)
            ev = np.linalg.eigvals(A[np.ix_(keep, keep)])
            if k1 > 0:
                assert np.all(ev.real < -0.4 * k1 / 2)
            else:
                assert np.all(np.abs(ev.real) < 1e-6)
