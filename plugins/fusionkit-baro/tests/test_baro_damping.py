"""The constant-gain law: constant gains, the 1 Hz stability validation, and a closed-loop check on the
core's damped error model."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from fusionkit.testing import epoch_infos
from pydantic import ValidationError

from fusionkit_baro.damping import ConstantGain, ConstantGainParams


def test_gains_are_the_params_in_every_regime():
    policy = ConstantGain(ConstantGainParams(k1_per_s=0.03, k2_per_m=2e-6))
    infos = epoch_infos()
    assert {i.mode for i in infos} == {"FINE", "NAV", "PRED"}
    assert {policy.gains(i) for i in infos} == {(0.03, 2e-6)}


@pytest.mark.parametrize(
    "params, field, text",
    [
        ({"k1_per_s": 20.5}, "k1_per_s", "k1_per_s * dt = 20.5 at the 1 Hz update rate is unstable"),
        ({"k1_per_s": 0.5}, "k1_per_s", "expected k1_per_s < 0.5"),
        ({"k2_per_m": 12.35}, "k2_per_m", "expected k2_per_m < 0.0255"),
        ({"k1_per_s": -0.1}, "k1_per_s", "greater than or equal to 0"),
    ],
)
def test_unstable_or_negative_gains_are_rejected(params, field, text):
    with pytest.raises(ValidationError) as info:
        ConstantGainParams(**params)
    err = info.value.errors()[0]
    assert err["loc"] == (field,)
    assert text in err["msg"]


def _spectral_radius(model, nav, noise, k1, k2, names, dt=1.0):
    """One epoch as the navigator runs it: the control step x += L u dt with u = -K_u x, then free
    propagation over dt (expm of the channel's F): the largest |eigenvalue| of that map."""
    F, _ = model.continuous(nav, np.array([0.0, 0.0, -9.81]), noise)
    LK = model.control_matrix(nav) @ model.control_gain(k1, k2)
    idx = [model.index(n) for n in names]
    step = scipy.linalg.expm(F[np.ix_(idx, idx)] * dt) @ (np.eye(2) - LK[np.ix_(idx, idx)] * dt)
    return float(np.max(np.abs(np.linalg.eigvals(step))))


@pytest.mark.parametrize("k1, k2", [(0.0205, 12.35e-6), (0.49, 12.35e-6), (0.0205, 0.025), (0.49, 0.025)])
def test_accepted_gains_give_a_stable_damped_loop_at_1_hz(k1, k2, fk_error_model, fk_nav_state, fk_noise):
    """Each horizontal channel (dVn, phiE) and (dVe, phiN) of the core's damped model is stable, in
    continuous time and stepped once per second."""
    ConstantGainParams(k1_per_s=k1, k2_per_m=k2)  # accepted
    nav = fk_nav_state.copy()
    nav[3:6] = 0.0  # stationary: the horizontal channels decouple
    F, _ = fk_error_model.continuous(nav, np.array([0.0, 0.0, -9.81]), fk_noise)
    A = F - fk_error_model.control_matrix(nav) @ fk_error_model.control_gain(k1, k2)
    for names in (("dVn", "phiE"), ("dVe", "phiN")):
        idx = [fk_error_model.index(n) for n in names]
        assert np.all(np.linalg.eigvals(A[np.ix_(idx, idx)]).real < 0)
        assert _spectral_radius(fk_error_model, nav, fk_noise, k1, k2, names) < 1.0


def test_the_rejected_range_contains_real_instability(fk_error_model, fk_nav_state, fk_noise):
    """Table III read literally (k1 = 20.5 1/s) diverges at 1 Hz; the validator's margin (k1 dt < 0.5)
    sits well inside the stable range (the per-step factor 1 - k1 dt leaves the unit circle at 2)."""
    nav = fk_nav_state.copy()
    nav[3:6] = 0.0
    assert _spectral_radius(fk_error_model, nav, fk_noise, 20.5, 12.35e-6, ("dVn", "phiE")) > 1.0
    assert _spectral_radius(fk_error_model, nav, fk_noise, 2.5, 12.35e-6, ("dVn", "phiE")) > 1.0
    assert _spectral_radius(fk_error_model, nav, fk_noise, 1.5, 12.35e-6, ("dVn", "phiE")) < 1.0
    with pytest.raises(ValidationError):
        ConstantGainParams(k1_per_s=1.5)
