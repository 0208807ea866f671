"""nmea: sentences generated from a known truth, dates across midnight, golden errors."""

from __future__ import annotations

from functools import reduce
from pathlib import Path

import numpy as np
import pytest
from fusionkit_builtins.readers import NmeaParams, NmeaReader

from fusionkit.errors import InputError
from fusionkit.io import timescale as ts
from fusionkit.testing import check_reader

KNOT = 1852.0 / 3600.0


def _cs(body: str) -> str:
    return f"${body}*{reduce(lambda a, c: a ^ ord(c), body, 0):02X}"


def _dm(x: float, deg_digits: int, hemi: str) -> str:
    a = abs(x)
    d = int(a)
    return f"{d:0{deg_digits}d}{(a - d) * 60:010.7f},{hemi[0] if x >= 0 else hemi[1]}"


TRUTH_START = ts.calendar_to_gpst(2025, 7, 8, 23, 59, 57.0)  # UTC, as calendar seconds


def _truth(k: int) -> dict[str, float]:
    return {
        "utc": float(TRUTH_START) + k,
        "lat": 40.0966268 + 1e-5 * k,
        "lon": -105.1474483 + 2e-5 * k,
        "alt": 1617.5 + 0.1 * k,
        "sep": -16.0,
        "speed": 10.0 + k,
        "course": 45.0 + 10 * k,
    }


def _epoch(k: int, kinds: str = "GGA,RMC,VTG,GST,GSA") -> list[str]:
    tr = _truth(k)
    y, mo, d, hh, mm, ss = ts.gpst_to_calendar(tr["utc"])
    hms = f"{int(hh):02d}{int(mm):02d}{float(ss):05.2f}"
    date = f"{int(d):02d}{int(mo):02d}{int(y) % 100:02d}"
    lat, lon = _dm(tr["lat"], 2, "NS"), _dm(tr["lon"], 3, "EW")
    kn, cog = f"{tr['speed'] / KNOT:.4f}", f"{tr['course']:.2f}"
    out = {
        "GGA": f"GNGGA,{hms},{lat},{lon},4,{12 + k},0.8,{tr['alt']:.3f},M,{tr['sep']:.1f},M,1.0,0",
        "RMC": f"GNRMC,{hms},A,{lat},{lon},{kn},{cog},{date},,,R",
        "VTG": f"GNVTG,{cog},T,,M,{kn},N,{tr['speed'] * 3.6:.4f},K,R",
        "GST": f"GNGST,{hms},0.01,0.02,0.01,30.0,0.011,0.012,0.025",
        "GSA": "GNGSA,A,3,01,03,05,07,09,11,,,,,,,1.6,0.8,1.3,1",
    }
    return [_cs(out[k_]) for k_ in kinds.split(",")]


def _write(tmp_path: Path, lines: list[str], name: str = "log.nmea") -> Path:
    p = tmp_path / name
    p.write_text("\r\n".join(lines) + "\r\n")
    return p


def test_epochs_match_the_truth_across_midnight(tmp_path: Path) -> None:
    lines = [ln for k in range(6) for ln in _epoch(k)] + [_cs("GPGSV,3,1,11,01,45,120,40")]
    d = check_reader(NmeaReader(NmeaParams()), _write(tmp_path, lines), "gps", block_rows=4)
    tr = [_truth(k) for k in range(6)]
    utc = np.array([x["utc"] for x in tr])
    assert np.allclose(d.t, utc + 18.0, rtol=0, atol=1e-6)  # UTC -> GPST: +18 s in 2025
    assert np.allclose(np.rad2deg(d.columns["lat_rad"]), [x["lat"] for x in tr], rtol=0, atol=1e-9)
    assert np.allclose(np.rad2deg(d.columns["lon_rad"]), [x["lon"] for x in tr], rtol=0, atol=1e-9)
    assert np.allclose(d.columns["h_m"], [x["alt"] + x["sep"] for x in tr])  # ellipsoidal
    c = np.deg2rad([x["course"] for x in tr])
    v = np.array([x["speed"] for x in tr])
    assert np.allclose(d.columns["vel_n_mps"][:, 0], v * np.cos(c), atol=1e-4)
    assert np.allclose(d.columns["vel_n_mps"][:, 1], v * np.sin(c), atol=1e-4)
    assert np.all(np.isnan(d.columns["vel_n_mps"][:, 2]))
    assert np.array_equal(d.columns["sats"], 12 + np.arange(6))
    assert np.all(d.columns["quality"] == 1)  # GGA 4 = RTK fixed = RTKLIB Q 1
    assert np.allclose(d.columns["pdop"], 1.6) and np.allclose(d.columns["hdop"], 0.8)
    assert np.allclose(d.columns["pos_std_m"], [0.011, 0.012, 0.025])
    assert d.counts == {"ignored_sentences": 1}
    assert d.meta["pdop_from"] == "GSA"


def test_dates_are_filled_around_the_first_rmc(tmp_path: Path) -> None:
    # GGA only for the first epochs (before and after midnight), then RMC with the date
    lines = [ln for k in range(4) for ln in _epoch(k, "GGA")] + _epoch(4, "GGA,RMC")
    d = NmeaReader(NmeaParams()).read(_write(tmp_path, lines), "gps")
    utc = np.array([_truth(k)["utc"] for k in range(5)])
    assert np.allclose(d.t, utc + 18.0, atol=1e-6)
    assert d.meta["pdop_from"] == "HDOP (no GSA)" and np.allclose(d.columns["pdop"], 0.8)
    lines = [ln for k in range(3) for ln in _epoch(k, "GGA")]
    with pytest.raises(
        InputError,
        match=r"log\.nmea:1: no RMC or ZDA sentence with a date, expected one or "
        r"the reader option date: YYYY-MM-DD",
    ):
        NmeaReader(NmeaParams()).read(_write(tmp_path, lines), "gps")
    d = NmeaReader(NmeaParams(date="2025-07-08", time="relative")).read(
        _write(tmp_path, lines), "gps"
    )
    assert np.allclose(d.t, [0.0, 1.0, 2.0])


@pytest.mark.parametrize(
    ("bad", "match", "kind"),
    [
        (
            lambda s: s[:-2] + ("00" if s[-2:] != "00" else "01"),
            r"log\.nmea:4: checksum '\w\w' but the "
            r"sentence sums to \w\w, expected a valid NMEA checksum",
            "bad_checksum",
        ),
        (
            lambda s: s[: s.rfind("*")],
            r"log\.nmea:4: sentence without checksum, expected '\*hh' at the end",
            "bad_checksum",
        ),
        (
            lambda s: "\x00\x01\xb5b binary",
            r"log\.nmea:4: not an NMEA sentence, expected a line",
            "bad_sentences",
        ),
        (
            lambda s: _cs("GNGGA,235958.00,40x5.7,N,10508.8,W,4,12,0.8,1617.5,M,-16.0,M,,"),
            r"log\.nmea:4: bad GGA sentence \(.*\), expected NMEA 0183 fields",
            "bad_sentences",
        ),
    ],
)
def test_golden_errors_and_skip(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, bad: object, match: str, kind: str
) -> None:
    lines = [ln for k in range(3) for ln in _epoch(k, "GGA,RMC,VTG")]
    lines[3] = bad(lines[3])  # type: ignore[operator]  # the GGA of the second epoch
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, lines)
    with pytest.raises(InputError, match=match):
        NmeaReader(NmeaParams()).read(Path("log.nmea"), "gps")
    d = NmeaReader(NmeaParams(on_bad_line="skip")).read(Path("log.nmea"), "gps")
    assert d.counts[kind] == 1 and d.counts["skipped_lines"] == 1
    assert len(d) == 3  # the epoch survives on its RMC position
    assert np.isnan(d.columns["h_m"][1]) and np.isfinite(d.columns["h_m"][0])


def test_no_fix_and_quality_gating(tmp_path: Path) -> None:
    lines = []
    for k in range(4):
        ep = _epoch(k, "GGA,RMC")
        if k == 1:  # fix quality 0: no position
            body = ep[0][1 : ep[0].rfind("*")].split(",")
            body[6] = "0"
            ep = [_cs(",".join(body)), _cs(ep[1][1 : ep[1].rfind("*")].replace(",A,", ",V,", 1))]
        if k == 2:  # DGPS
            body = ep[0][1 : ep[0].rfind("*")].split(",")
            body[6] = "2"
            ep[0] = _cs(",".join(body))
        lines += ep
    d = NmeaReader(NmeaParams()).read(_write(tmp_path, lines), "gps")
    assert len(d) == 3 and d.counts["no_fix"] == 1
    assert d.columns["quality"].tolist() == [1.0, 4.0, 1.0]
    g = NmeaReader(NmeaParams(min_quality=2)).read(_write(tmp_path, lines), "gps")
    assert len(g) == 2 and g.counts["quality_rejected"] == 1
