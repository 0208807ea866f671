"""GPS time: calendar, Unix-style seconds and (week, seconds of week); UTC via leap seconds.

fusionkit's real-data readers put GPS time on one of three scales (the reader option
``time``):

``gpst_unix``
    Seconds since 1970-01-01 00:00:00 *on the GPS time scale*: the calendar date and
    time of day shown by RTKLIB in GPST, converted with the ordinary (leap-second free)
    calendar arithmetic of Unix time. There are no leap seconds inside GPST, so this is
    a uniform scale; it equals the ``gtime_t`` of RTKLIB and the ``gpst_unix_s`` column of
    the drive_0708 derived IMU file. It is *not* Unix (UTC) time: it runs ahead of it by
    the GPS-UTC offset (18 s since 2017-01-01).
``gps_week_seconds``
    Seconds of the GPS week (week 0 starts 1980-01-06 00:00:00 GPST).
``relative``
    Seconds since a chosen origin.

UTC enters only for NMEA (whose times are UTC): :func:`utc_to_gpst` adds the leap
seconds of :data:`LEAP_SECONDS`.

All functions accept scalars or arrays (broadcasting) and return float64 (or int64 for
calendar fields).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "GPS_EPOCH_UNIX",
    "SECONDS_PER_WEEK",
    "SECONDS_PER_DAY",
    "LEAP_SECONDS",
    "days_from_civil",
    "civil_from_days",
    "calendar_to_gpst",
    "gpst_to_calendar",
    "parse_calendar",
    "format_calendar",
    "gpst_to_week_seconds",
    "week_seconds_to_gpst",
    "gps_minus_utc",
    "utc_to_gpst",
    "gpst_to_utc",
    "check_overlap",
    "MIN_OVERLAP_FRACTION",
    "check_coverage",
]

#: Seconds per day and per GPS week.
SECONDS_PER_DAY: int = 86400
SECONDS_PER_WEEK: int = 604800

#: Start of GPS time, 1980-01-06 00:00:00, as Unix-style seconds (days * 86400).
GPS_EPOCH_UNIX: int = 315964800

#: GPS - UTC [s] from each leap-second date on: ``((year, month, day), offset)``.
#: GPS - UTC was 0 at the GPS epoch; the last leap second was inserted at the end of
#: 2016-12-31 (offset 18 s from 2017-01-01 00:00:00 UTC). Extend when the IERS
#: announces a new one.
LEAP_SECONDS: tuple[tuple[tuple[int, int, int], int], ...] = (
    ((1981, 7, 1), 1),
    ((1982, 7, 1), 2),
    ((1983, 7, 1), 3),
    ((1985, 7, 1), 4),
    ((1988, 1, 1), 5),
    ((1990, 1, 1), 6),
    ((1991, 1, 1), 7),
    ((1992, 7, 1), 8),
    ((1993, 7, 1), 9),
    ((1994, 7, 1), 10),
    ((1996, 1, 1), 11),
    ((1997, 7, 1), 12),
    ((1999, 1, 1), 13),
    ((2006, 1, 1), 14),
    ((2009, 1, 1), 15),
    ((2012, 7, 1), 16),
    ((2015, 7, 1), 17),
    ((2017, 1, 1), 18),
)


def days_from_civil(
    year: np.ndarray | int, month: np.ndarray | int, day: np.ndarray | int
) -> np.ndarray:
    """Days since 1970-01-01 of a proleptic Gregorian date (vectorised, exact integers).

    Parameters
    ----------
    year, month, day : int or int array (broadcast)
        ``month`` 1..12, ``day`` 1..31.

    Returns
    -------
    ndarray of int64
    """
    y = np.asarray(year, dtype=np.int64)
    m = np.asarray(month, dtype=np.int64)
    d = np.asarray(day, dtype=np.int64)
    y = y - (m <= 2)
    era = np.floor_divide(y, 400)
    yoe = y - era * 400
    mp = (m + 9) % 12
    doy = (153 * mp + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return np.asarray(era * 146097 + doe - 719468, dtype=np.int64)


def civil_from_days(days: np.ndarray | int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`days_from_civil`: ``(year, month, day)`` int64 arrays."""
    z = np.asarray(days, dtype=np.int64) + 719468
    era = np.floor_divide(z, 146097)
    doe = z - era * 146097
    yoe = (doe - doe // 1460 + doe // 36524 - doe // 146096) // 365
    y = yoe + era * 400
    doy = doe - (365 * yoe + yoe // 4 - yoe // 100)
    mp = (5 * doy + 2) // 153
    d = doy - (153 * mp + 2) // 5 + 1
    m = np.where(mp < 10, mp + 3, mp - 9)
    return np.asarray(y + (m <= 2)), np.asarray(m), np.asarray(d)


def calendar_to_gpst(
    year: np.ndarray | int,
    month: np.ndarray | int,
    day: np.ndarray | int,
    hour: np.ndarray | float = 0,
    minute: np.ndarray | float = 0,
    second: np.ndarray | float = 0.0,
) -> np.ndarray:
    """GPST calendar date and time -> ``gpst_unix`` seconds (no leap seconds).

    Examples
    --------
    >>> float(calendar_to_gpst(2025, 7, 8, 19, 34, 18.499))
    1752003258.499
    """
    days = days_from_civil(year, month, day)
    sod = np.asarray(hour, dtype=np.float64) * 3600.0 + np.asarray(minute, dtype=np.float64) * 60.0
    return np.asarray(days * float(SECONDS_PER_DAY) + sod + np.asarray(second, dtype=np.float64))


def gpst_to_calendar(
    t: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``gpst_unix`` seconds -> ``(year, month, day, hour, minute, second)``.

    The first five are int64, ``second`` is float64 in [0, 60).
    """
    t = np.asarray(t, dtype=np.float64)
    days = np.floor(t / SECONDS_PER_DAY).astype(np.int64)
    sod = t - days * float(SECONDS_PER_DAY)
    hour = np.floor(sod / 3600.0).astype(np.int64)
    minute = np.floor((sod - hour * 3600.0) / 60.0).astype(np.int64)
    second = sod - hour * 3600.0 - minute * 60.0
    y, m, d = civil_from_days(days)
    return y, m, d, hour, minute, second


def parse_calendar(text: str | Sequence[str]) -> np.ndarray:
    """Calendar strings -> ``gpst_unix`` seconds (the strings are taken to be GPST).

    Accepts ``2025/07/08 19:34:18.499`` (RTKLIB), ``2025-07-08T19:34:18.499`` and
    ``2025-07-08 19:34:18.499`` (ISO 8601, no zone).

    Raises
    ------
    ValueError
        Naming the first string that is not a date and time.
    """
    single = isinstance(text, str)
    items = [text] if isinstance(text, str) else list(text)
    iso = [s.strip().replace("/", "-").replace(" ", "T", 1) for s in items]
    try:
        ns = np.array(iso, dtype="datetime64[ns]").astype(np.int64)
    except ValueError:
        for s, s_iso in zip(items, iso):
            try:
                np.datetime64(s_iso, "ns")
            except ValueError:
                raise ValueError(
                    f"{s!r} is not a date and time (YYYY/MM/DD HH:MM:SS.sss)"
                ) from None
        raise
    sec = np.floor_divide(ns, 1_000_000_000)
    out = sec.astype(np.float64) + (ns - sec * 1_000_000_000).astype(np.float64) * 1e-9
    return out[0] if single else out


def format_calendar(t: float | np.ndarray, decimals: int = 3, sep: str = "/") -> str:
    """``gpst_unix`` seconds -> ``YYYY/MM/DD HH:MM:SS.sss`` (GPST)."""
    scale = 10**decimals
    total = int(round(float(t) * scale))
    whole, frac = divmod(total, scale)
    y, m, d, hh, mm, ss = gpst_to_calendar(float(whole))
    date = f"{int(y):04d}{sep}{int(m):02d}{sep}{int(d):02d}"
    text = f"{date} {int(hh):02d}:{int(mm):02d}:{int(round(float(ss))):02d}"
    if decimals > 0:
        text += f".{frac:0{decimals}d}"
    return text


def gpst_to_week_seconds(t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """``gpst_unix`` -> ``(week, seconds_of_week)``: int64 week and float64 seconds."""
    rel = np.asarray(t, dtype=np.float64) - GPS_EPOCH_UNIX
    week = np.floor(rel / SECONDS_PER_WEEK).astype(np.int64)
    return week, rel - week * float(SECONDS_PER_WEEK)


def week_seconds_to_gpst(week: np.ndarray | int, sow: np.ndarray | float) -> np.ndarray:
    """``(week, seconds_of_week)`` -> ``gpst_unix`` seconds."""
    w = np.asarray(week, dtype=np.int64)
    return np.asarray(
        GPS_EPOCH_UNIX + w * float(SECONDS_PER_WEEK) + np.asarray(sow, dtype=np.float64)
    )


def _leap_table_utc() -> tuple[np.ndarray, np.ndarray]:
    starts = np.array(
        [days_from_civil(*ymd) * SECONDS_PER_DAY for ymd, _ in LEAP_SECONDS], dtype=np.float64
    )
    offsets = np.array([off for _, off in LEAP_SECONDS], dtype=np.float64)
    return starts, offsets


_LEAP_UTC, _LEAP_OFF = _leap_table_utc()


def gps_minus_utc(utc_unix: np.ndarray | float) -> np.ndarray:
    """GPS - UTC [s] in effect at the given UTC (Unix seconds); 0 before 1981-07-01."""
    i = np.searchsorted(_LEAP_UTC, np.asarray(utc_unix, dtype=np.float64), side="right")
    return np.asarray(np.concatenate([[0.0], _LEAP_OFF])[i])


def utc_to_gpst(utc_unix: np.ndarray | float) -> np.ndarray:
    """UTC as Unix seconds (calendar arithmetic) -> ``gpst_unix`` seconds.

    Examples
    --------
    >>> float(utc_to_gpst(calendar_to_gpst(2025, 7, 8, 19, 34, 0.0))) - float(
    ...     calendar_to_gpst(2025, 7, 8, 19, 34, 0.0))
    18.0
    """
    u = np.asarray(utc_unix, dtype=np.float64)
    return np.asarray(u + gps_minus_utc(u))


def gpst_to_utc(gpst_unix: np.ndarray | float) -> np.ndarray:
    """``gpst_unix`` -> UTC as Unix seconds (inverse of :func:`utc_to_gpst`)."""
    g = np.asarray(gpst_unix, dtype=np.float64)
    # the offset at the GPST instant, looked up on the GPST-shifted table
    i = np.searchsorted(_LEAP_UTC + _LEAP_OFF, g, side="right")
    return np.asarray(g - np.concatenate([[0.0], _LEAP_OFF])[i])


def _scale_name(t: float) -> str:
    if t > 1e8:
        return "gpst_unix-like (seconds since 1970)"
    if 0 <= t < SECONDS_PER_WEEK * 1.1:
        return "seconds-of-week-like or relative"
    return "unrecognised"


def check_overlap(
    spans: dict[str, tuple[float, float]],
    sources: dict[str, str] | None = None,
    reference: str = "imu",
) -> None:
    """Check that every stream's time range meets the reference stream's (one time scale).

    Parameters
    ----------
    spans : dict stream -> (t_first, t_last) [s]
        ``t_last`` may be ``inf`` for a stream known only from its start (a streamed IMU).
    sources : dict stream -> file name, for the message
    reference : the stream the others must overlap

    Raises
    ------
    InputError
        ``FILE: inputs.<stream>: time t0..t1 does not overlap <ref file> t0..t1, expected one
        time scale across streams``, with a hint when the two look like different scales.
    """
    from fusionkit.errors import InputError

    if reference not in spans:
        return
    r0, r1 = spans[reference]
    names = sources or {}
    for stream, (a, b) in spans.items():
        if stream == reference or (b >= r0 and a <= r1):
            continue
        sa, sr = _scale_name(a), _scale_name(r0)
        hint = (
            f"; {stream} looks {sa} and {reference} {sr}: give both readers the same time: "
            "option (gpst_unix, gps_week_seconds, relative with one time_origin)"
            if sa != sr
            else "; check time_offset_s and the files"
        )
        raise InputError(
            f"{names.get(stream, stream)}: inputs.{stream}: time {a:.3f}..{b:.3f} does not "
            f"overlap {names.get(reference, reference)} {r0:.3f}..{r1:.3f}, expected one time "
            f"scale across streams{hint}"
        )


#: A stream that shares less than this fraction of the shorter of its own and the reference's
#: time span with the reference ("mostly not overlapping") is an error, like one that does not
#: overlap at all: the run would be pure INS with a handful of aiding epochs.
MIN_OVERLAP_FRACTION = 0.1


def check_coverage(
    spans: dict[str, tuple[float, float]],
    sources: dict[str, str] | None = None,
    reference: str = "imu",
    tolerance_s: float = 0.0,
) -> dict[str, float]:
    """Check the overlap of every stream with the reference's *whole* span (known once streamed).

    Parameters
    ----------
    spans : dict stream -> (t_first, t_last) [s], the reference's real last sample included
    sources : dict stream -> file name, for the message
    reference : the stream the others must overlap
    tolerance_s : less than this outside the reference's span is not counted (an IMU sample
        averages the interval *ending* at its time: the stream covers one interval before it)

    Returns
    -------
    dict stream -> seconds of that stream outside the reference's span (partial overlaps only;
    those epochs are never used, the caller warns about them).

    Raises
    ------
    InputError
        No overlap (as :func:`check_overlap`), or an overlap shorter than
        :data:`MIN_OVERLAP_FRACTION` of the shorter span: ``FILE: inputs.<stream>: time
        t0..t1 overlaps <ref file> t0..t1 for only S s (P% of ...)``.
    """
    from fusionkit.errors import InputError

    check_overlap(spans, sources, reference)
    if reference not in spans:
        return {}
    r0, r1 = spans[reference]
    names = sources or {}
    outside: dict[str, float] = {}
    for stream, (a, b) in spans.items():
        if stream == reference:
            continue
        shared = min(b, r1) - max(a, r0)
        shorter = min(b - a, r1 - r0)
        if shorter > 0 and shared < MIN_OVERLAP_FRACTION * shorter:
            raise InputError(
                f"{names.get(stream, stream)}: inputs.{stream}: time {a:.3f}..{b:.3f} overlaps "
                f"{names.get(reference, reference)} {r0:.3f}..{r1:.3f} for only {shared:.3f} s "
                f"({100.0 * shared / shorter:.1f}% of the shorter span, expected at least "
                f"{100.0 * MIN_OVERLAP_FRACTION:.0f}%); check time_offset_s and the files"
            )
        before, after = r0 - a, b - r1
        gone = (before if before > tolerance_s else 0.0) + (after if after > tolerance_s else 0.0)
        if gone > 0:
            outside[stream] = round(gone, 6)
    return outside
