"""The constant-height source: values against hand-computed ones, and statistical consistency of the
measurement model with fusionkit's error convention (delta = computed - true)."""

from __future__ import annotations

import numpy as np
import pytest
from fusionkit.testing import aiding_context, build_context
from pydantic import ValidationError

from fusionkit_baro.height import ConstantHeight, ConstantHeightParams


def _source(**params):
    src = ConstantHeight(ConstantHeightParams(**params), build_context())
    src.bind(None)
    return src


def test_reference_is_the_height_at_the_first_navigation_epoch(fk_error_model, fk_nav_state):
    src = _source()
    nav = fk_nav_state.copy()
    assert src.measure(0, nav, fk_error_model, aiding_context(nav, "FINE")) is None
    first = src.measure(0, nav, fk_error_model, aiding_context(nav, "NAV"))
    assert first is not None and first.z[0] == 0.0
    nav[2] += 3.25
    later = src.measure(0, nav, fk_error_model, aiding_context(nav, "PRED", t=201.0))
    assert later.z[0] == pytest.approx(3.25, abs=1e-12)
    assert later.t == 201.0 and later.source == "constant_height"
    dh = fk_error_model.index("dh")
    assert later.H[0, dh] == 1.0 and np.count_nonzero(later.H) == 1
    assert later.R[0, 0] == pytest.approx(1.0)
    src.bind(None)  # a new run forgets the captured height
    assert src.measure(0, nav, fk_error_model, aiding_context(nav, "NAV")).z[0] == 0.0


def test_configured_height_and_limits(fk_error_model, fk_nav_state):
    src = _source(height_m=100.0, height_std_m=0.5, max_speed_mps=5.0, modes=("PRED",))
    nav = fk_nav_state.copy()
    assert src.measure(0, nav, fk_error_model, aiding_context(nav, "NAV")) is None  # not in modes
    assert src.measure(0, nav, fk_error_model, aiding_context(nav, "PRED")) is None  # 10 m/s > 5 m/s
    nav[3:5] = [3.0, 3.0]
    meas = src.measure(0, nav, fk_error_model, aiding_context(nav, "PRED"))
    assert meas.z[0] == pytest.approx(nav[2] - 100.0) and meas.R[0, 0] == pytest.approx(0.25)
    assert src.counts == {"too_fast": 1, "applied": 1}


@pytest.mark.parametrize(
    "params, path",
    [
        ({"height_std_m": 0}, "height_std_m"),
        ({"height_m": float("nan")}, "height_m"),
        ({"modes": ["FINE"]}, "modes"),
        ({"height_std": 1.0}, "height_std"),
    ],
)
def test_bad_params_are_rejected(params, path):
    with pytest.raises(ValidationError) as info:
        ConstantHeightParams(**params)
    assert info.value.errors()[0]["loc"][0] == path


def test_update_is_consistent_with_the_error_convention(fk_error_model, fk_nav_state, fk_noise):
    """Monte Carlo of one EKF update with the source's (z, H, R): the true height error dh is drawn from
    P0, the true height is h_ref + v with v ~ N(0, R), the INS height is true + dh. If z, H, R and the
    sign convention agree, the normalised estimation errors of dh are N(0, 1)."""
    model = fk_error_model
    rng = np.random.default_rng(20240601)
    P0 = model.initial_covariance(
        fk_noise, np.full(3, 5.0), np.full(3, 0.1), np.radians([0.2, 0.2, 3]), fk_nav_state
    )
    h_ref, std = 118.0, 0.8
    src = _source(height_m=h_ref, height_std_m=std)
    i = model.index("dh")
    normalised, innovations = [], []
    for _ in range(3000):
        x_true = rng.multivariate_normal(np.zeros(model.n_states), P0)
        nav = fk_nav_state.copy()
        nav[2] = h_ref + std * rng.standard_normal() + x_true[i]
        meas = src.measure(0, nav, model, aiding_context(nav, "NAV"))
        S = meas.H @ P0 @ meas.H.T + meas.R
        K = P0 @ meas.H.T @ np.linalg.inv(S)
        x_hat = K @ meas.z
        P = (np.eye(model.n_states) - K @ meas.H) @ P0
        normalised.append((x_hat[i] - x_true[i]) / np.sqrt(P[i, i]))
        innovations.append(float(meas.z @ np.linalg.solve(S, meas.z)))
    normalised = np.asarray(normalised)
    assert abs(normalised.mean()) < 0.06
    assert np.sqrt(np.mean(normalised**2)) == pytest.approx(1.0, abs=0.05)
    assert np.mean(innovations) == pytest.approx(1.0, abs=0.08)  # NIS of a 1-D measurement
