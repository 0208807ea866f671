"""The ``stancic_dual_rate`` mechanization plugin wraps the kernel faithfully."""

from __future__ import annotations

import fusionkit_builtins.mechanization as mech
import numpy as np
import pytest
from pydantic import ValidationError

from fusionkit.nav import attitude as att
from fusionkit.nav import strapdown
from fusionkit.plugin import BuildContext, Mechanization


def _drive(n: int):  # noqa: ANN202
    rng = np.random.default_rng(1)
    dt = np.full(n, 0.01)
    dth = (rng.normal(0, 0.05, (n, 3)) + [0, 0, 0.1]) * 0.01
    dvb = (rng.normal(0, 0.5, (n, 3)) + [1.0, 0, -9.8]) * 0.01
    nav0 = np.concatenate(
        [[0.78, 0.35, 120.0, 5.0, 1.0, 0.0], att.quat_from_euler([0.01, 0.02, 0.3])]
    )
    return nav0, dt, dth, dvb


def test_hook_registers_the_component() -> None:
    specs = mech.fusionkit_register_components()
    assert len(specs) == 1
    spec = specs[0]
    assert (spec.slot, spec.name) == ("mechanization", "stancic_dual_rate")
    params = spec.params()
    assert (params.coning_order, params.low_rate_ratio, params.hold_height) == (4, 4, False)
    inst = spec.factory(params, BuildContext())
    assert isinstance(inst, Mechanization)
    assert spec.summary


def test_params_validation() -> None:
    with pytest.raises(ValidationError):
        mech.StancicParams(coning_order=3)
    with pytest.raises(ValidationError):
        mech.StancicParams(low_rate_ratio=0)
    with pytest.raises(ValidationError):
        mech.StancicParams(unknown=1)


@pytest.mark.parametrize("kw", [{}, {"coning_order": 2, "low_rate_ratio": 1, "hold_height": True}])
def test_blocks_through_the_plugin_equal_one_kernel_call(kw: dict) -> None:
    params = mech.StancicParams(**kw)
    m = mech.make_stancic(params, BuildContext())
    nav0, dt, dth, dvb = _drive(1000)
    ref = np.empty((1000, 10))
    end_ref, _ = strapdown.propagate(nav0, dt, dth, dvb, out=ref, cfg=m.cfg)
    out = np.empty((1000, 10))
    nav = nav0
    for i in range(0, 1000, 100):
        nav = m.propagate(
            nav, dt[i : i + 100], dth[i : i + 100], dvb[i : i + 100], out[i : i + 100]
        )
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nav, end_ref, rtol=0, atol=1e-12)


def test_reset_drops_the_history() -> None:
    m = mech.make_stancic(mech.StancicParams(), BuildContext())
    nav0, dt, dth, dvb = _drive(200)
    m.propagate(nav0, dt[:100], dth[:100], dvb[:100])
    m.reset()
    end = m.propagate(nav0, dt[100:], dth[100:], dvb[100:])
    fresh, _ = strapdown.propagate(nav0, dt[100:], dth[100:], dvb[100:], cfg=m.cfg)
    np.testing.assert_array_equal(end, fresh)


def test_passes_the_plugin_contract_checks() -> None:
    from fusionkit import manager, testing

    specs = testing.check_plugin(mech)
    assert [s.name for s in specs] == ["stancic_dual_rate"]
    assert manager.get_registry(plugins=[mech]).names("mechanization") == ["stancic_dual_rate"]
