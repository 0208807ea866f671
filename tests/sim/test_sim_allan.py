"""Allan deviation: analytic slopes, read-offs, and the `fusionkit allan` command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fusionkit.cli.main import main
from fusionkit.errors import InputError
from fusionkit.eval.allan import allan_deviation, analyse_imu, read_off

TAU0 = 0.01


def test_white_noise_follows_minus_half_slope():
    n_coef = 2e-3  # unit * sqrt(s)
    y = np.random.default_rng(0).standard_normal(400_000) * n_coef / math.sqrt(TAU0)
    tau, adev, clusters = allan_deviation(y, TAU0)
    good = clusters >= 200  # relative scatter ~ 1 / sqrt(2 * 200) = 5 %
    np.testing.assert_allclose(adev[good] * np.sqrt(tau[good]), n_coef, rtol=0.15)
    terms = clusters
    r = read_off(tau, adev, terms)
    assert r.white == pytest.approx(n_coef, rel=0.02)
    assert r.rrw is None


def test_rate_random_walk_follows_plus_half_slope():
    k = 1e-4  # unit / sqrt(s)
    rng = np.random.default_rng(1)
    y = np.cumsum(rng.standard_normal(400_000)) * k * math.sqrt(TAU0)
    y += rng.standard_normal(400_000) * 1e-4 / math.sqrt(TAU0)  # white floor N = 1e-4
    tau, adev, terms = allan_deviation(y, TAU0)
    r = read_off(tau, adev, terms)
    assert r.rrw == pytest.approx(k, rel=0.2)
    assert r.white == pytest.approx(1e-4, rel=0.05)
    # the minimum lies where the two lines cross, tau = sqrt(3) N / K
    assert r.tau_min_s == pytest.approx(math.sqrt(3) * 1e-4 / k, rel=0.5)


def test_constant_offset_does_not_matter():
    y = np.random.default_rng(2).standard_normal((10_000, 2))
    _, a1, _ = allan_deviation(y, TAU0)
    _, a2, _ = allan_deviation(y + [9.81, -1e3], TAU0)
    np.testing.assert_allclose(a1, a2, rtol=1e-7)


def test_gauss_markov_read_off_maps_back_to_its_parameters():
    # Allan deviation of a first-order GM peaks at 0.618 A near tau = 1.89 T
    a, t_c, dt = 1e-4, 5.0, 0.1
    rng = np.random.default_rng(3)
    phi = math.exp(-dt / t_c)
    from scipy.signal import lfilter

    w = rng.standard_normal((300_000, 3)) * a * math.sqrt(1 - phi * phi)
    x = lfilter([1.0], [1.0, -phi], w, axis=0)
    t = np.arange(1, x.shape[0] + 1) * dt
    res = analyse_imu(t, -x, x * 100)  # gyro drift only (a minimum, not a peak: inverted below)
    tau = np.asarray(res["gyro"]["tau_s"])
    adev = np.asarray(res["gyro"]["adev"])[:, 0]
    i = int(np.argmax(adev))
    assert adev[i] == pytest.approx(0.618 * a, rel=0.08)
    assert tau[i] == pytest.approx(1.89 * t_c, rel=0.35)


def _imu_file(path, n=20_000, dt=0.01, arw=0.5):
    rng = np.random.default_rng(4)
    t = np.arange(1, n + 1) * dt
    sig = arw * math.pi / 180 / 60 / math.sqrt(dt)
    g = rng.standard_normal((n, 3)) * sig + [1e-5, 2e-5, -3e-5]
    a = rng.standard_normal((n, 3)) * (0.1 / 60 / math.sqrt(dt)) + [0.0, 0.0, -9.81]
    with open(path, "w") as fh:
        fh.write("t,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n")
        np.savetxt(fh, np.column_stack([t, g, a]), fmt="%.9f," + ",".join(["%.10e"] * 6))
    return path


def test_cli_allan_table_and_json(tmp_path, capsys):
    p = _imu_file(tmp_path / "imu.csv")
    assert main(["allan", str(p), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(res["spec"]["arw_deg_per_sqrt_h"], 0.5, rtol=0.1)
    np.testing.assert_allclose(res["spec"]["vrw_mps_per_sqrt_h"], 0.1, rtol=0.1)
    assert res["rate_hz"] == pytest.approx(100.0)
    assert main(["allan", str(p)]) == 0
    out = capsys.readouterr().out
    assert "ARW" in out and "deg/rt-h" in out and out.count("\n") >= 8


def test_cli_allan_plot(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    p = _imu_file(tmp_path / "imu.csv", n=3000)
    png = tmp_path / "allan.png"
    assert main(["allan", str(p), "--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_allan_rejects_wrong_headers_and_irregular_time(tmp_path, capsys):
    p = tmp_path / "x.csv"
    p.write_text("t,a,b\n0.01,1,2\n")
    with pytest.raises(InputError, match=r"x\.csv:1: header 't,a,b', expected t,gx_radps"):
        from fusionkit.eval.allan import load_imu

        load_imu(p)
    t = np.concatenate([np.arange(1, 50) * 0.01, 0.6 + np.arange(1, 50) * 0.01])
    with pytest.raises(InputError, match="irregular sample intervals"):
        analyse_imu(t, np.zeros((98, 3)), np.zeros((98, 3)))
