"""fusionkit.io.timescale: GPST calendar, week/seconds, UTC leap seconds."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from fusionkit.io import timescale as ts


def test_gps_epoch_is_week_zero() -> None:
    t = ts.calendar_to_gpst(1980, 1, 6)
    assert float(t) == ts.GPS_EPOCH_UNIX == 315964800
    week, sow = ts.gpst_to_week_seconds(t)
    assert (int(week), float(sow)) == (0, 0.0)


def test_drive_0708_first_epoch() -> None:
    # 2025-07-08 is a Tuesday: day 2 of its GPS week
    assert dt.date(2025, 7, 8).isoweekday() == 2
    t = ts.parse_calendar("2025/07/08 19:34:18.499")
    assert t == pytest.approx(1752003258.499, abs=1e-6)
    week, sow = ts.gpst_to_week_seconds(t)
    n_weeks = (dt.date(2025, 7, 6) - dt.date(1980, 1, 6)).days // 7
    assert int(week) == n_weeks == 2374
    assert float(sow) == pytest.approx(2 * 86400 + 19 * 3600 + 34 * 60 + 18.499, abs=1e-6)
    assert float(ts.week_seconds_to_gpst(week, sow)) == pytest.approx(float(t), abs=1e-6)
    assert ts.format_calendar(t) == "2025/07/08 19:34:18.499"


def test_calendar_round_trip_against_datetime() -> None:
    rng = np.random.default_rng(3)
    days = rng.integers(-20000, 40000, 500)
    y, m, d = ts.civil_from_days(days)
    base = dt.date(1970, 1, 1)
    for k, yy, mm, dd in zip(days[:50], y[:50], m[:50], d[:50]):
        assert base + dt.timedelta(days=int(k)) == dt.date(int(yy), int(mm), int(dd))
    assert np.array_equal(ts.days_from_civil(y, m, d), days)
    t = rng.uniform(0, 4e9, 1000)
    back = ts.calendar_to_gpst(*ts.gpst_to_calendar(t))
    assert np.max(np.abs(back - t)) < 1e-6


def test_parse_calendar_formats_and_error() -> None:
    a = ts.parse_calendar(
        ["2025/07/08 19:34:18.499", "2025-07-08T19:34:18.499", "2025-07-08 19:34:18.5"]
    )
    assert np.allclose(a, [1752003258.499, 1752003258.499, 1752003258.5], atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="'2025/13/08 00:00:00' is not a date and time"):
        ts.parse_calendar(["2025/07/08 00:00:00", "2025/13/08 00:00:00"])


def test_leap_seconds_around_2017() -> None:
    before = ts.calendar_to_gpst(2016, 12, 31, 23, 59, 59.0)  # as UTC calendar seconds
    after = ts.calendar_to_gpst(2017, 1, 1, 0, 0, 0.0)
    assert float(ts.gps_minus_utc(before)) == 17.0
    assert float(ts.gps_minus_utc(after)) == 18.0
    assert float(ts.gps_minus_utc(ts.calendar_to_gpst(1980, 1, 6))) == 0.0
    assert float(ts.gps_minus_utc(ts.calendar_to_gpst(2025, 7, 8))) == 18.0
    # the inserted second: 1 s of UTC took 2 s of GPST
    assert float(ts.utc_to_gpst(after) - ts.utc_to_gpst(before)) == 2.0
    u = np.array([before, after, ts.calendar_to_gpst(2025, 7, 8, 19, 34, 0.25)])
    assert np.array_equal(ts.gpst_to_utc(ts.utc_to_gpst(u)), u)


def test_check_overlap_names_the_stream_and_hints_the_scale() -> None:
    from fusionkit.errors import InputError

    ts.check_overlap({"imu": (100.0, 200.0), "gps": (150.0, 300.0)})
    ts.check_overlap({"imu": (100.0, float("inf")), "gps": (1e6, 1e6 + 5)})
    with pytest.raises(
        InputError,
        match=r"^gnss\.pos: inputs\.gps: time 1752003258\.499\.\.1752003807"
        r"\.000 does not overlap imu\.txt 243000\.000\.\.243549\.000, "
        r"expected one time scale across streams; gps looks gpst_unix",
    ):
        ts.check_overlap(
            {"imu": (243000.0, 243549.0), "gps": (1752003258.499, 1752003807.0)},
            {"imu": "imu.txt", "gps": "gnss.pos"},
        )
