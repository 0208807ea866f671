"""Metrics on hand-made trajectories whose answers are known analytically."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from fusionkit.eval.metrics import (
    chi2_band,
    evaluate,
    interpolate_trajectory,
    nees,
    nees_consistency,
    nis,
    rms,
    wrap_angle,
)
from fusionkit.nav import earth

LAT0 = math.radians(45.0)
LON0 = math.radians(15.0)


def straight(t: np.ndarray, vn: float = 10.0, ve: float = 0.0) -> dict:
    """A straight constant-velocity line in the tangent plane at (45 N, 15 E, 200 m)."""
    ned = np.zeros((t.size, 3))
    ned[:, 0] = vn * t
    ned[:, 1] = ve * t
    lat, lon, h = earth.ned_to_lla(ned, LAT0, LON0, 200.0)
    vel = np.zeros((t.size, 3))
    vel[:, 0] = vn
    vel[:, 1] = ve
    return {
        "t": t,
        "lat_rad": lat,
        "lon_rad": lon,
        "h_m": h,
        "vel_n_mps": vel,
        "rpy_rad": np.zeros((t.size, 3)),
    }


def offset(
    track: dict, dn: np.ndarray | float = 0.0, de: np.ndarray | float = 0.0, dh: float = 0.0
) -> dict:
    """The track displaced by exact NED offsets (through earth.ned_to_lla at each point)."""
    m = track["t"].size
    ned = np.zeros((m, 3))
    ned[:, 0] = dn
    ned[:, 1] = de
    ned[:, 2] = -dh
    lat, lon, h = earth.ned_to_lla(ned, track["lat_rad"], track["lon_rad"], track["h_m"])
    out = dict(track)
    out.update(lat_rad=lat, lon_rad=lon, h_m=h)
    return out


def test_constant_north_offset_gives_rms_n_3_e_0():
    t = np.arange(0.0, 100.0, 1.0)
    ref = straight(t)
    est = offset(ref, dn=3.0)
    m = evaluate(est, ref, [(20.0, 40.0), (60.0, 70.0)])
    for w in m["windows"]:
        assert w["rms_n_m"] == pytest.approx(3.0, abs=1e-6)
        assert w["rms_e_m"] == pytest.approx(0.0, abs=1e-6)
        assert w["rms_h_m"] == pytest.approx(3.0, abs=1e-6)
        assert w["max_h_m"] == pytest.approx(3.0, abs=1e-6)
        assert w["end_h_m"] == pytest.approx(3.0, abs=1e-6)
        assert w["rms_vn_mps"] == pytest.approx(0.0, abs=1e-12)
        # distance travelled: 10 m/s over the window (epochs at both ends)
        assert w["distance_m"] == pytest.approx(10.0 * (w["t1"] - w["t0"]), rel=1e-6)
        assert w["drift_pct"] == pytest.approx(100.0 * 3.0 / w["distance_m"], rel=1e-6)
    assert [w["n"] for w in m["windows"]] == [21, 11]
    assert m["pooled"]["n"] == 32
    assert m["pooled"]["rms_n_m"] == pytest.approx(3.0, abs=1e-6)
    assert m["whole"]["rms_h_m"] == pytest.approx(3.0, abs=1e-6)
    assert m["whole"]["rms_v_m"] == pytest.approx(0.0, abs=1e-6)
    assert m["whole"]["n"] == 100


def test_east_offset_and_height_offset():
    t = np.arange(0.0, 50.0, 1.0)
    ref = straight(t, vn=3.0, ve=4.0)
    est = offset(ref, de=-2.0, dh=1.5)
    w = evaluate(est, ref, [(10.0, 30.0)])["windows"][0]
    assert w["rms_n_m"] == pytest.approx(0.0, abs=1e-6)
    assert w["rms_e_m"] == pytest.approx(2.0, abs=1e-6)
    assert w["rms_v_m"] == pytest.approx(1.5, abs=1e-6)
    assert w["distance_m"] == pytest.approx(5.0 * 20.0, rel=1e-6)


def test_linearly_growing_error_has_analytic_rms():
    # e(t) = a (t - t0) inside [t0, t0 + L], sampled at 1 Hz: k = 0..L
    a, t0, length = 0.7, 30.0, 20
    t = np.arange(0.0, 80.0, 1.0)
    ref = straight(t)
    ramp = np.clip(t - t0, 0.0, None) * a
    est = offset(ref, de=ramp)
    w = evaluate(est, ref, [(t0, t0 + length)])["windows"][0]
    k = np.arange(length + 1)
    expected = a * math.sqrt(length * (length + 1) * (2 * length + 1) / 6.0 / (length + 1))
    assert expected == pytest.approx(a * math.sqrt(np.mean(k**2)))
    assert w["rms_e_m"] == pytest.approx(expected, rel=1e-6)
    assert w["max_h_m"] == pytest.approx(a * length, rel=1e-6)
    assert w["end_h_m"] == pytest.approx(a * length, rel=1e-6)
    assert w["end_t_s"] == t0 + length
    # dense sampling tends to the continuous RMS a L / sqrt(3)
    td = np.arange(0.0, 80.0, 0.01)
    refd = straight(td)
    estd = offset(refd, de=np.clip(td - t0, 0.0, None) * a)
    wd = evaluate(estd, refd, [(t0, t0 + length)])["windows"][0]
    assert wd["rms_e_m"] == pytest.approx(a * length / math.sqrt(3.0), rel=1e-3)


def test_velocity_errors_and_only_window_epochs_count():
    t = np.arange(0.0, 60.0, 1.0)
    ref = straight(t)
    est = dict(ref)
    dv = np.zeros((t.size, 3))
    dv[:, 0] = np.where((t >= 10) & (t <= 20), 0.5, 5.0)  # big error outside the window
    dv[:, 1] = -0.25
    est["vel_n_mps"] = ref["vel_n_mps"] + dv
    m = evaluate(est, ref, [(10.0, 20.0)])
    w = m["windows"][0]
    assert w["rms_vn_mps"] == pytest.approx(0.5)
    assert w["rms_ve_mps"] == pytest.approx(0.25)
    assert m["whole"]["rms_vn_mps"] == pytest.approx(math.sqrt((11 * 0.25 + 49 * 25.0) / 60.0))


def test_estimate_interpolated_onto_reference_times():
    # estimate at 100 Hz, reference at 1 Hz offset by 0.37 s; a linear error is interpolated exactly
    te = np.arange(0.0, 30.0 + 1e-9, 0.01)
    tr = np.arange(0.37, 29.0, 1.0)
    est = offset(straight(te), dn=0.2 * te)
    ref = straight(tr)
    w = evaluate(est, ref, [(5.0, 15.0)])["windows"][0]
    inside = tr[(tr >= 5.0) & (tr <= 15.0)]
    assert w["n"] == inside.size
    assert w["rms_n_m"] == pytest.approx(float(np.sqrt(np.mean((0.2 * inside) ** 2))), rel=1e-6)
    assert w["end_t_s"] == pytest.approx(inside[-1])


def test_reference_outside_the_estimate_is_not_scored():
    te = np.arange(10.0, 20.0 + 1e-9, 0.1)  # ends at 19.99999999999996: within T_TOL_S of 20
    tr = np.arange(0.0, 30.0, 1.0)
    m = evaluate(offset(straight(te), dn=1.0), straight(tr), [(0.0, 30.0)])
    assert m["windows"][0]["n"] == 11  # epochs 10..20 only
    assert m["whole"]["n"] == 11


def test_empty_window_gives_none():
    t = np.arange(0.0, 10.0)
    ref = straight(t)
    w = evaluate(ref, ref, [(100.0, 120.0)])["windows"][0]
    assert w["n"] == 0
    assert w["rms_n_m"] is None and w["end_h_m"] is None and w["drift_pct"] is None


def test_yaw_error_wrapped_and_attitude_rms():
    t = np.arange(0.0, 10.0)
    ref = straight(t)
    ref["rpy_rad"] = np.tile(np.radians([1.0, -2.0, -179.0]), (t.size, 1))
    est = dict(ref)
    est["rpy_rad"] = np.tile(np.radians([1.5, -2.0, 179.0]), (t.size, 1))
    run = evaluate(est, ref, [])["whole"]
    assert run["rms_yaw_deg"] == pytest.approx(2.0, abs=1e-9)
    assert run["max_yaw_deg"] == pytest.approx(2.0, abs=1e-9)
    assert run["rms_roll_deg"] == pytest.approx(0.5, abs=1e-9)
    assert run["rms_pitch_deg"] == pytest.approx(0.0, abs=1e-9)


def test_yaw_interpolation_across_the_wrap():
    te = np.array([0.0, 1.0])
    est = straight(te)
    est["rpy_rad"] = np.array([[0, 0, math.radians(179.0)], [0, 0, math.radians(-179.0)]])
    out = interpolate_trajectory(est, np.array([0.5]))
    assert abs(wrap_angle(out["rpy_rad"][0, 2] - math.pi)) < 1e-12


def test_modes_pred_fraction_and_nav_only_run_metrics():
    t = np.arange(0.0, 40.0)
    ref = straight(t)
    err = np.where(t < 10, 50.0, 1.0)  # alignment epochs have a large error
    est = offset(ref, dn=err)
    est["mode"] = np.where(t < 10, "FINE", np.where((t >= 20) & (t <= 29), "PRED", "NAV"))
    m = evaluate(est, ref, [(20.0, 30.0)])
    assert m["windows"][0]["pred_fraction"] == pytest.approx(10 / 11)
    assert m["whole"]["n"] == 30
    assert m["whole"]["rms_h_m"] == pytest.approx(1.0, abs=1e-6)
    m_all = evaluate(est, ref, [(20.0, 30.0)], nav_modes=None)
    assert m_all["whole"]["n"] == 40
    m_ex = evaluate(est, ref, [(20.0, 30.0)], exclude_windows=True)
    assert m_ex["whole"]["n"] == 30 - 11


def test_reference_without_velocity_and_with_nan():
    t = np.arange(0.0, 20.0)
    ref = straight(t)
    del ref["vel_n_mps"], ref["rpy_rad"]
    ref["lat_rad"] = ref["lat_rad"].copy()
    ref["lat_rad"][5] = np.nan  # a missing epoch
    est = offset(straight(t), dn=2.0)
    m = evaluate(est, ref, [(0.0, 10.0)])
    w = m["windows"][0]
    assert w["n"] == 10
    assert w["rms_n_m"] == pytest.approx(2.0, abs=1e-6)
    assert w["rms_vn_mps"] is None
    assert m["whole"]["rms_yaw_deg"] is None


def test_pooled_is_rms_over_all_window_epochs():
    t = np.arange(0.0, 100.0)
    ref = straight(t)
    dn = np.where(t < 50, 1.0, 3.0)
    m = evaluate(offset(ref, dn=dn), ref, [(10.0, 19.0), (60.0, 89.0)])
    p = m["pooled"]
    assert p["n"] == 40
    assert p["rms_n_m"] == pytest.approx(math.sqrt((10 * 1.0 + 30 * 9.0) / 40), rel=1e-6)
    assert p["end_h_m"] == pytest.approx(2.0, rel=1e-6)
    assert p["end_h_max_m"] == pytest.approx(3.0, rel=1e-6)
    assert p["max_h_m"] == pytest.approx(3.0, rel=1e-6)


def test_rms_ignores_nan():
    assert rms([3.0, np.nan, -3.0]) == pytest.approx(3.0)
    assert np.isnan(rms([np.nan]))


def test_nees_known_values_and_statistics():
    e = np.array([[1.0, 2.0], [0.0, 3.0]])
    p = np.array([np.eye(2), np.diag([4.0, 9.0])])
    np.testing.assert_allclose(nees(e, p), [5.0, 1.0])
    np.testing.assert_allclose(nis(e, p), [5.0, 1.0])
    # consistent errors: e ~ N(0, P) -> mean NEES = k
    rng = np.random.default_rng(7)
    k, n = 3, 20000
    a = rng.standard_normal((k, k))
    cov = a @ a.T + k * np.eye(k)
    x = rng.multivariate_normal(np.zeros(k), cov, size=n)
    v = nees(x, np.broadcast_to(cov, (n, k, k)))
    assert v.mean() == pytest.approx(k, rel=0.03)


def test_chi2_band_and_consistency():
    lo, hi = chi2_band(2, 1, 0.95)
    assert lo == pytest.approx(chi2.ppf(0.025, 2)) and hi == pytest.approx(chi2.ppf(0.975, 2))
    lo20, hi20 = chi2_band(6, 20, 0.95)
    assert lo20 == pytest.approx(chi2.ppf(0.025, 120) / 20)
    assert hi20 == pytest.approx(chi2.ppf(0.975, 120) / 20)
    # averaging 20 runs narrows the band about sqrt(20)-fold around dof: 6 in [4.579, 7.611] against
    # one run's [1.237, 14.449] (the chi-square quantiles; a band that did not shrink fails here)
    lo1, hi1 = chi2_band(6, 1, 0.95)
    assert (lo20, hi20) == (pytest.approx(4.5786, abs=1e-4), pytest.approx(7.6106, abs=1e-4))
    assert (lo1, hi1) == (pytest.approx(1.2373, abs=1e-4), pytest.approx(14.4494, abs=1e-4))
    assert (hi1 - lo1) / (hi20 - lo20) == pytest.approx(math.sqrt(20), rel=0.03)
    rng = np.random.default_rng(3)
    m, n, k = 20, 2000, 6
    runs = (rng.standard_normal((m, n, k)) ** 2).sum(axis=2)  # chi2(k) per epoch and run
    c = nees_consistency(runs, k)
    assert c["inside_fraction"] == pytest.approx(0.95, abs=0.02)
    assert c["mean"] == pytest.approx(k, rel=0.02)
    over = nees_consistency(runs * 2.0, k)
    assert over["inside_fraction"] < 0.05


def test_reference_epochs_dropped_inside_the_span_and_outside_it_are_counted_apart() -> None:
    """A NaN inside the estimate's span is a dropped epoch (a run warning); reference epochs
    before the first estimate are outside it, counted apart, and neither enters a metric."""
    t = np.arange(0.0, 10.0)
    lat = np.full(10, 0.7)
    lon = np.full(10, 0.3)
    r_m, _ = earth.radii(0.7)
    ref = {
        "t": np.arange(-2.0, 10.0),
        "lat_rad": np.full(12, 0.7),
        "lon_rad": np.full(12, 0.3),
        "h_m": np.zeros(12),
    }
    est = {"t": t, "lat_rad": lat + 3.0 / r_m, "lon_rad": lon.copy(), "h_m": np.zeros(10)}
    est["lat_rad"][5] = np.nan
    m = evaluate(est, ref, [(0.0, 9.0)])
    assert m["dropped_epochs"] == 1  # t = 5: the estimates at 4 and 6 are exact samples
    assert m["outside_epochs"] == 2
    assert m["windows"][0]["n"] == 10 - m["dropped_epochs"]
    assert m["windows"][0]["rms_n_m"] == pytest.approx(3.0)
