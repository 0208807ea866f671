"""rtklib_pos and rtklib_imu (time tags) on drive_0708 excerpts and synthetic recordings."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from fusionkit_builtins.readers import (
    RtklibImuParams,
    RtklibImuReader,
    RtklibPosParams,
    RtklibPosReader,
    read_time_tags,
)

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.nav import earth
from fusionkit.testing import check_reader

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1] / "data" / "drive_0708"
EXCERPT = HERE / "data" / "gnss_1934_excerpt.pos"
DERIVED_ROWS = HERE / "data" / "imu_1934_gpst_unfiltered_rows.csv"


def _pos(**kw: object) -> RtklibPosReader:
    return RtklibPosReader(RtklibPosParams(**kw))


def _excerpt_rows() -> tuple[str, list[list[str]]]:
    lines = EXCERPT.read_text().splitlines()
    return lines[0], [ln.split() for ln in lines[1:]]


# --- rtklib_pos ---------------------------------------------------------------------------------
def test_pos_excerpt_columns_units_and_signs() -> None:
    d = check_reader(_pos(), EXCERPT, "gps", block_rows=6)
    _, rows = _excerpt_rows()
    f = np.array([[float(x) for x in r[2:]] for r in rows])
    assert len(d) == 20
    assert d.t[0] == pytest.approx(
        float(ts.parse_calendar(rows[0][0] + " " + rows[0][1])), abs=1e-6
    )
    assert np.allclose(np.diff(d.t), 0.25, atol=1e-6)
    assert np.allclose(np.rad2deg(d.columns["lat_rad"]), f[:, 0], rtol=0, atol=1e-12)
    assert np.allclose(np.rad2deg(d.columns["lon_rad"]), f[:, 1], rtol=0, atol=1e-12)
    assert np.array_equal(d.columns["h_m"], f[:, 2])
    assert np.array_equal(d.columns["quality"], f[:, 3]) and np.array_equal(
        d.columns["sats"], f[:, 4]
    )
    assert np.allclose(d.columns["pos_std_m"], f[:, 5:8], rtol=1e-12)
    # velocity: vn, ve as in the file, vd = -vu
    assert np.array_equal(d.columns["vel_n_mps"], np.column_stack([f[:, 13], f[:, 14], -f[:, 15]]))
    assert np.allclose(d.columns["vel_std_mps"], f[:, 16:19], rtol=1e-12)
    cov = d.columns["pos_cov_m2"]
    assert cov.shape == (20, 3, 3) and np.allclose(
        np.sqrt(np.diagonal(cov, axis1=1, axis2=2)), f[:, 5:8]
    )
    assert np.all(np.isnan(d.columns["pdop"]))
    assert d.meta["time_scale"] == "gpst_unix" and d.meta["position"] == "llh"


def test_pos_quality_gating_is_counted() -> None:
    d = _pos(min_quality=1).read(EXCERPT, "gps")
    assert len(d) == 12 and d.counts == {"quality_rejected": 8}
    assert np.all(d.columns["quality"] == 1)
    full = _pos(min_quality=1).read(DATA / "gnss_1934_sf.pos", "gps")
    assert len(full) == 2189 and full.counts == {"quality_rejected": 8}


def test_pos_time_scales() -> None:
    g = _pos().read(EXCERPT, "gps")
    w = _pos(time="gps_week_seconds").read(EXCERPT, "gps")
    r = _pos(time="relative", time_origin="2025/07/08 19:34:00").read(EXCERPT, "gps")
    week, sow = ts.gpst_to_week_seconds(g.t)
    assert np.allclose(w.t, sow, atol=1e-6) and w.meta["gps_week"] == 2374
    assert r.t[0] == pytest.approx(
        g.t[0] - float(ts.calendar_to_gpst(2025, 7, 8, 19, 34, 0)), abs=1e-6
    )
    r0 = _pos(time="relative").read(EXCERPT, "gps")
    assert r0.t[0] == 0.0 and r0.meta["time_origin_gpst_unix"] == pytest.approx(g.t[0])
    with pytest.raises(InputError, match="time_origin: 'yesterday' is not a GPST date and time"):
        _pos(time="relative", time_origin="yesterday").read(EXCERPT, "gps")


def _variant(tmp_path: Path, header: str, rows: list[str], name: str = "v.pos") -> Path:
    p = tmp_path / name
    p.write_text("% program   : RTKLIB ver.demo5\n" + header + "\n" + "\n".join(rows) + "\n")
    return p


def test_pos_week_tow_utc_and_dms_variants(tmp_path: Path) -> None:
    head, rows = _excerpt_rows()
    ref = _pos().read(EXCERPT, "gps")
    wk, sow = ts.gpst_to_week_seconds(ref.t)
    tow_rows = [f"{int(w)} {s:.3f} " + " ".join(r[2:]) for w, s, r in zip(wk, sow, rows)]
    d = _pos().read(_variant(tmp_path, head, tow_rows), "gps")
    assert np.allclose(d.t, ref.t, atol=1e-6) and d.meta["time_format"] == "week_tow"
    utc = ts.gpst_to_utc(ref.t)
    utc_rows = [ts.format_calendar(u) + " " + " ".join(r[2:]) for u, r in zip(utc, rows)]
    d = _pos().read(_variant(tmp_path, head.replace("GPST", "UTC "), utc_rows), "gps")
    assert np.allclose(d.t, ref.t, atol=1e-6)  # 18 s of leap seconds added back

    def dms(x: float) -> str:
        sgn = "-" if x < 0 else ""
        a = abs(x)
        dd, mm = int(a), int((a - int(a)) * 60)
        ss = (a - dd - mm / 60) * 3600
        return f"{sgn}{dd} {mm:02d} {ss:.6f}"

    dms_rows = [
        " ".join(r[:2]) + f" {dms(float(r[2]))} {dms(float(r[3]))} " + " ".join(r[4:]) for r in rows
    ]
    dh = head.replace("latitude(deg)", "latitude(d'\")").replace(
        "longitude(deg)", "longitude(d'\")"
    )
    d = _pos().read(_variant(tmp_path, dh, dms_rows), "gps")
    assert np.allclose(d.columns["lat_rad"], ref.columns["lat_rad"], rtol=0, atol=1e-10)
    assert np.allclose(d.columns["lon_rad"], ref.columns["lon_rad"], rtol=0, atol=1e-10)
    assert d.meta["position"] == "llh_dms"


def test_pos_ecef_variant_matches_llh(tmp_path: Path) -> None:
    _, rows = _excerpt_rows()
    ref = _pos().read(EXCERPT, "gps")
    lat, lon, h = ref.columns["lat_rad"], ref.columns["lon_rad"], ref.columns["h_m"]
    xyz = earth.lla_to_ecef(lat, lon, h)
    out = []
    for k, r in enumerate(rows):
        C = earth.dcm_ecef_to_ned(lat[k], lon[k])
        P = C.T @ ref.columns["pos_cov_m2"][k] @ C
        V = C.T @ ref.columns["vel_cov_m2ps2"][k] @ C
        v = C.T @ ref.columns["vel_n_mps"][k]

        def sq(c: float) -> float:
            return float(np.sign(c) * np.sqrt(abs(c)))

        sd = [sq(P[0, 0]), sq(P[1, 1]), sq(P[2, 2]), sq(P[0, 1]), sq(P[1, 2]), sq(P[2, 0])]
        sv = [sq(V[0, 0]), sq(V[1, 1]), sq(V[2, 2]), sq(V[0, 1]), sq(V[1, 2]), sq(V[2, 0])]
        out.append(
            " ".join(r[:2])
            + " "
            + " ".join(f"{x:.4f}" for x in xyz[k])
            + f" {r[5]} {r[6]} "
            + " ".join(f"{x:.7f}" for x in sd)
            + f" {r[13]} {r[14]} "
            + " ".join(f"{x:.6f}" for x in v)
            + " "
            + " ".join(f"{x:.7f}" for x in sv)
        )
    head = (
        "%  GPST                  x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)"
        "   sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio  vx(m/s)  vy(m/s)  vz(m/s)  sdvx  sdvy"
        "  sdvz  sdvxy  sdvyz  sdvzx"
    )
    d = _pos().read(_variant(tmp_path, head, out), "gps")
    assert d.meta["position"] == "ecef"
    assert np.allclose(d.columns["lat_rad"], lat, rtol=0, atol=3e-11)  # x, y, z printed to 0.1 mm
    assert np.allclose(d.columns["lon_rad"], lon, rtol=0, atol=3e-11)
    assert np.allclose(d.columns["h_m"], h, rtol=0, atol=2e-4)
    assert np.allclose(d.columns["pos_std_m"], ref.columns["pos_std_m"], rtol=1e-4, atol=1e-7)
    assert np.allclose(d.columns["vel_n_mps"], ref.columns["vel_n_mps"], rtol=0, atol=2e-6)


def _set_token(i: int, value: str):  # type: ignore[no-untyped-def]
    def edit(row: list[str]) -> list[str]:
        return row[:i] + [value] + row[i + 1 :]

    return edit


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda row: row[:5],
            r"v\.pos:5: 9 columns, expected 28 \(year,month,day,hour,minute,second,",
        ),
        (_set_token(5, "9.0000000"), r"v\.pos:5: Q=9, expected an RTKLIB quality 0\.\.7"),
        (
            _set_token(2, "4x.0967"),
            r"v\.pos:5: column 7 \(latitude\(deg\)\) is '4x\.0967', expected a number",
        ),
        (_set_token(2, "91.5"), r"v\.pos:5: latitude 91\.5 out of range, expected -90\.\.90"),
    ],
)
def test_pos_golden_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, edit: object, match: str
) -> None:
    head, rows = _excerpt_rows()
    rows[2] = edit(rows[2])  # type: ignore[operator]
    monkeypatch.chdir(tmp_path)
    _variant(tmp_path, head, [" ".join(r) for r in rows])  # 2 header lines: rows[2] is line 5
    with pytest.raises(InputError, match=match):
        _pos().read(Path("v.pos"), "gps")
    d = _pos(on_bad_line="skip").read(Path("v.pos"), "gps")
    assert len(d) == 19 and d.counts["skipped_lines"] == 1


def test_pos_time_going_back_and_empty(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    head, rows = _excerpt_rows()
    text = [" ".join(r) for r in rows]
    text[5], text[6] = text[6], text[5]
    monkeypatch.chdir(tmp_path)
    _variant(tmp_path, head, text)
    with pytest.raises(
        InputError,
        match=r"v\.pos:9: time t=1752003300\.749 is before t=1752003300\.999 on "
        r"line 8, expected strictly increasing t",
    ):
        _pos().read(Path("v.pos"), "gps")
    Path("e.pos").write_text("")
    with pytest.raises(InputError, match=r"e\.pos:1: empty file, expected an RTKLIB solution"):
        _pos().read(Path("e.pos"), "gps")
    with pytest.raises(InputError, match="rtklib_pos cannot read a imu stream"):
        _pos().read(EXCERPT, "imu")


# --- rtklib_imu on drive_0708 ---------------------------------------------------------------------
def test_imu_reproduces_the_derived_gpst_file() -> None:
    d = check_reader(
        RtklibImuReader(RtklibImuParams()), DATA / "imu_1934.csv", "imu", block_rows=8192
    )
    ref = np.loadtxt(DERIVED_ROWS, delimiter=",", comments="#")
    assert len(d) == 54858  # as the derived file (first and last line dropped)
    got = np.column_stack([d.t, d.columns["acc_mps2"], d.columns["gyro_radps"]])
    for sel, rows in ((slice(0, 3), ref[:3]), (slice(-3, None), ref[3:])):
        assert np.allclose(got[sel, 0], rows[:, 0], rtol=0, atol=5e-7)  # printed with 7 decimals
        assert np.allclose(got[sel, 1:], rows[:, 1:], rtol=0, atol=5.1e-8)
    assert d.counts == {"partial_lines": 2}
    assert d.meta["tag_start_gpst_unix"] == pytest.approx(1752003261.854)
    assert d.meta["rate_hz"] == pytest.approx(99.97, abs=0.01)
    # the GNSS track of the same drive covers the IMU span
    gps = _pos().read(DATA / "gnss_1934_sf.pos", "gps")
    assert gps.t[0] < d.t[0] and d.t[-1] < gps.t[-1] + 5


def test_imu_fit_method_on_drive_0708() -> None:
    span = RtklibImuReader(RtklibImuParams()).read(DATA / "imu_1934.csv", "imu")
    fit = RtklibImuReader(RtklibImuParams(tag_method="fit")).read(DATA / "imu_1934.csv", "imu")
    assert fit.meta["tag_crlf"] is True  # logged with CR LF, stored with LF
    assert abs(fit.meta["clock_rate_ppm"]) < 50  # a crystal, not the span method's 292 ppm
    assert span.meta["clock_rate_ppm"] == pytest.approx(291.7, abs=0.5)
    assert 0.10 < fit.t[0] - span.t[0] < 0.18 and abs(fit.t[-1] - span.t[-1]) < 0.03


# --- rtklib_imu on synthetic recordings with a known clock ---------------------------------------
def _synthetic(
    tmp_path: Path,
    n: int = 3000,
    rate_ppm: float = 50.0,
    t_first: float = 0.2,
    pause_s: float = 0.0,
    drop: slice | None = None,
    seed: int = 0,
) -> tuple[Path, np.ndarray]:
    """An IMU log at 100 Hz written with CR LF in chunks, its tag, and each line's true GPST."""
    rng = np.random.default_rng(seed)
    T0 = 1752003261.854
    counter = 500_000 + 10 * np.arange(n) + rng.integers(-1, 2, n)
    t_true = T0 + t_first + (counter - counter[0]) * 1e-3 * (1 + rate_ppm * 1e-6)
    if pause_s:
        t_true[n // 2 :] += 0.0  # the IMU keeps counting; only the logger pauses
    keep = np.ones(n, bool)
    if drop is not None:
        keep[drop] = False
    lines = [f"0.010,-0.020,1.000,0.100,-0.200,0.300,{c}" for c in counter]
    raw = b""
    recs = []
    arrival = t_true + rng.uniform(0.005, 0.030, n)
    if pause_s:
        arrival[n // 2 :] = np.maximum(arrival[n // 2 :], arrival[n // 2] + pause_s)
    arrival = np.maximum.accumulate(arrival)
    i = 0
    while i < n:
        k = int(rng.integers(1, 4))
        for j in range(i, min(n, i + k)):
            if keep[j]:
                raw += lines[j].encode() + b"\r\n"
        j_last = min(n, i + k) - 1
        recs.append((int((arrival[j_last] - T0) * 1000) + 1, len(raw)))
        i += k
    (tmp_path / "imu.csv").write_bytes(raw.replace(b"\r\n", b"\n"))
    head = b"TIMETAG RTKLIB demo5".ljust(60, b"\0") + struct.pack(
        "<IId", 123456, int(T0), T0 - int(T0)
    )
    body = b"".join(struct.pack("<II", tk, fp) for tk, fp in recs)
    (tmp_path / "imu.csv.tag").write_bytes(head + body)
    return tmp_path / "imu.csv", t_true[keep]


def test_fit_recovers_a_known_clock(tmp_path: Path) -> None:
    p, t_true = _synthetic(tmp_path)
    d = RtklibImuReader(RtklibImuParams(tag_method="fit")).read(p, "imu")
    err = d.t - t_true[1:-1]
    # earliest arrival (5 ms latency, 1 ms ticks) defines the line: a small constant offset
    assert 0.0 < np.median(err) < 0.012 and np.ptp(err) < 0.004
    assert d.meta["clock_rate_ppm"] == pytest.approx(50.0, abs=10.0)
    assert d.columns["acc_mps2"][0] == pytest.approx([0.0980665, -0.196133, 9.80665])
    assert np.allclose(d.columns["gyro_radps"][0], np.deg2rad([0.1, -0.2, 0.3]))


def test_span_formula_and_block_independence(tmp_path: Path) -> None:
    p, _ = _synthetic(tmp_path, n=2000)
    tags = read_time_tags(p.with_name("imu.csv.tag"))
    c = np.array([int(ln.rsplit(",", 1)[1]) for ln in p.read_text().splitlines()])[1:-1]
    expect = tags.t0 + (c - c[0]) * (tags.last_tick_ms * 1e-3) / (c[-1] - c[0])
    r = RtklibImuReader(RtklibImuParams())
    d = check_reader(r, p, "imu", block_rows=300)
    assert np.allclose(d.t, expect, rtol=0, atol=1e-6)
    rel = RtklibImuReader(RtklibImuParams(time="relative")).read(p, "imu")
    assert rel.t[0] == 0.0 and np.allclose(rel.t, expect - expect[0], atol=1e-6)


def test_gaps_and_tag_gaps_are_counted(tmp_path: Path) -> None:
    p, _ = _synthetic(tmp_path, n=3000, pause_s=2.0, drop=slice(2000, 2050))
    d = RtklibImuReader(RtklibImuParams()).read(p, "imu")
    assert d.counts["gaps"] == 1 and d.counts["tag_gaps"] == 1
    assert d.meta["largest_gap_s"] == pytest.approx(0.51, abs=0.02)


def test_partial_edge_lines(tmp_path: Path) -> None:
    p, _ = _synthetic(tmp_path, n=500)
    text = p.read_text()
    p.write_text(text[17:] + "0.010,-0.02")  # cut first line, partial last line
    d = RtklibImuReader(RtklibImuParams()).read(p, "imu")
    assert len(d) == 499 and d.counts["partial_lines"] == 2
    with pytest.raises(InputError, match=r"imu\.csv:1: 5 columns, expected 7 \(acc_x_g,acc_y_g"):
        RtklibImuReader(RtklibImuParams(drop_edge_lines=False)).read(p, "imu")
    d2 = RtklibImuReader(RtklibImuParams(drop_edge_lines=False, on_bad_line="skip")).read(p, "imu")
    assert len(d2) == 499 and d2.counts == {"bad_columns": 2, "skipped_lines": 2}


def test_tag_errors(tmp_path: Path) -> None:
    p, _ = _synthetic(tmp_path, n=400)
    tag = p.with_name("imu.csv.tag")
    good = tag.read_bytes()
    tag.write_bytes(b"NOT A TAG" + good[9:])
    with pytest.raises(InputError, match=r"imu\.csv\.tag:1: not an RTKLIB time-tag file"):
        RtklibImuReader(RtklibImuParams()).read(p, "imu")
    tag.write_bytes(good[: 76 + 8 * 100])  # tags of the first second only
    with pytest.raises(
        InputError,
        match=r"the time tags span \d\.\d+ s but the IMU counter 3\.9\d+ s, "
        r"expected the same recording",
    ):
        RtklibImuReader(RtklibImuParams()).read(p, "imu")
    with pytest.raises(
        InputError, match=r"the tags cover \d+ bytes but .* expected the tags of this file"
    ):
        RtklibImuReader(RtklibImuParams(tag_method="fit")).read(p, "imu")
    tag.unlink()
    with pytest.raises(InputError, match=r"tag_path: no time-tag file .*imu\.csv\.tag"):
        RtklibImuReader(RtklibImuParams()).read(p, "imu")
