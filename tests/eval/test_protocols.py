"""Outage protocols: explicit, periodic (drive_0708's rule), by vehicle state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fusionkit.errors import InputError
from fusionkit.eval.protocols import (
    DRIVE_0708_15S,
    DRIVE_0708_30S,
    dynamics,
    resolve_outages,
)


def expected_count(span: float, length: float, gap: float, offset: float, margin: float) -> int:
    """Outages k = 0.. with offset + k (L + G) + L <= span - margin."""
    return math.floor((span - margin - offset - length) / (length + gap) + 1e-12) + 1


@pytest.mark.parametrize("t_first", [0.0, 1435.5, 1.75e9])
def test_drive_0708_rule_gives_11_windows(t_first):
    # 4 Hz GNSS over 549 s, as drive_0708's RTKLIB solution
    t_gps = t_first + np.arange(0, 549 * 4 + 1) * 0.25
    wins = resolve_outages(DRIVE_0708_15S, t_gps)
    assert len(wins) == expected_count(549.0, 15.0, 30.0, 40.0, 30.0) == 11
    assert wins[0][0] == pytest.approx(t_gps[0] + 40.0)
    for a, b in wins:
        assert b - a == pytest.approx(15.0)
        assert b <= t_gps[-1] - 30.0 + 1e-6
    for (_, b0), (a1, _) in zip(wins, wins[1:]):
        assert a1 - b0 == pytest.approx(30.0)  # 30 s of GNSS between outages
    # one more outage would end later than 30 s before the last epoch
    assert wins[-1][1] + 45.0 > t_gps[-1] - 30.0


def test_drive_0708_rule_30s_outages():
    t_gps = np.arange(0, 549 * 4 + 1) * 0.25
    wins = resolve_outages(DRIVE_0708_30S, t_gps)
    assert len(wins) == expected_count(549.0, 30.0, 60.0, 40.0, 30.0)
    assert all(b - a == pytest.approx(30.0) for a, b in wins)
    assert all(a1 - a0 == pytest.approx(90.0) for (a0, _), (a1, _) in zip(wins, wins[1:]))


def test_periodic_with_period_absolute_start_and_count():
    t_gps = np.arange(0.0, 1000.0, 1.0)
    wins = resolve_outages(
        {"kind": "periodic", "length_s": 20, "period_s": 100, "t0_s": 200}, t_gps
    )
    assert wins[0] == (200.0, 220.0) and wins[1] == (300.0, 320.0)
    assert wins[-1][1] <= 999.0
    assert len(wins) == 8  # 200, 300, ..., 900
    wins = resolve_outages(
        {"kind": "periodic", "length_s": 20, "period_s": 100, "t0_s": 200, "count": 3}, t_gps
    )
    assert len(wins) == 3
    wins = resolve_outages(
        {"kind": "periodic", "length_s": 20, "period_s": 100, "t0_s": 200, "t_end_s": 520}, t_gps
    )
    assert wins[-1] == (500.0, 520.0)


def test_explicit_windows_sorted_and_validated():
    wins = resolve_outages({"kind": "explicit", "windows": [[418, 438], [285, 305]]}, [])
    assert wins == [(285.0, 305.0), (418.0, 438.0)]
    with pytest.raises(
        InputError, match=r"outage_protocol.windows\[0\]: outage \[5, 3\] ends before"
    ):
        resolve_outages({"kind": "explicit", "windows": [[5, 3]]}, [])
    with pytest.raises(InputError, match=r"windows\[1\]: expected \[t0, t1\]"):
        resolve_outages({"kind": "explicit", "windows": [[1, 2], [3]]}, [])


def test_list_of_protocols_is_a_union():
    t_gps = np.arange(0.0, 200.0)
    wins = resolve_outages(
        [
            {"kind": "explicit", "windows": [[5, 6]]},
            {"kind": "periodic", "length_s": 10, "gap_s": 40, "offset_s": 20, "count": 2},
        ],
        t_gps,
    )
    assert wins == [(5.0, 6.0), (20.0, 30.0), (70.0, 80.0)]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"kind": "weekly"}, r"outage_protocol.kind: expected one of explicit, periodic, by_state"),
        ({"kind": "periodic", "length_s": 10}, r"give exactly one of period_s .* or gap_s"),
        ({"kind": "periodic", "length_s": 10, "gap_s": 5, "period_s": 15}, r"exactly one of"),
        (
            {"kind": "periodic", "length_s": -1, "gap_s": 5},
            r"outage_protocol.length_s: must be > 0",
        ),
        ({"kind": "periodic", "gap_s": 5}, r"outage_protocol.length_s: required"),
        (
            {"kind": "periodic", "length_s": 10, "period_s": 5},
            r"period_s: 5 is shorter than length_s",
        ),
        (
            {"kind": "periodic", "length_s": 10, "gap_s": 5, "lenght": 3},
            r"outage_protocol.lenght: unknown key",
        ),
        (
            {"kind": "periodic", "length_s": 10, "gap_s": 5, "t0_s": 1, "offset_s": 2},
            r"t0_s or offset_s",
        ),
        (
            {"kind": "periodic", "length_s": "ten", "gap_s": 5},
            r"length_s: expected a number, found 'ten'",
        ),
        ({"kind": "by_state", "state": "maneuver", "length_s": 20}, r"by_state needs a reference"),
        (
            {"kind": "by_state", "state": "parked", "length_s": 20},
            r"state: expected maneuver or constant",
        ),
    ],
)
def test_protocol_errors_are_one_line(spec, message):
    with pytest.raises(InputError, match=message) as info:
        resolve_outages(spec, np.arange(0.0, 100.0))
    assert "\n" not in str(info.value)


def drive() -> dict:
    """A 100 Hz reference: 10 m/s, speeds up at 1 m/s^2 over 100-115 s, turns at 15 deg/s
    over 170-182 s, otherwise straight at constant speed; parked for the first 20 s."""
    t = np.arange(0.0, 300.0, 0.01)
    acc = np.where((t >= 100) & (t < 115), 1.0, 0.0) + np.where((t >= 20) & (t < 30), 1.0, 0.0)
    speed = np.cumsum(acc) * 0.01
    yaw_rate = np.where((t >= 170) & (t < 182), math.radians(15.0), 0.0)
    yaw = np.cumsum(yaw_rate) * 0.01
    vel = np.stack([speed * np.cos(yaw), speed * np.sin(yaw), np.zeros_like(t)], axis=1)
    rpy = np.stack([np.zeros_like(t), np.zeros_like(t), yaw], axis=1)
    return {"t": t, "vel_n_mps": vel, "rpy_rad": rpy}


def test_dynamics_signals():
    ref = drive()
    d = dynamics(ref, smooth_s=0.5)
    t = d["t"]
    assert np.median(d["acc_h_mps2"][(t > 102) & (t < 113)]) == pytest.approx(1.0, rel=1e-3)
    assert np.median(d["turn_rate_dps"][(t > 172) & (t < 180)]) == pytest.approx(15.0, rel=1e-3)
    steady = (t > 40) & (t < 95)
    assert np.max(d["acc_h_mps2"][steady]) < 1e-6
    # without attitude the turn rate comes from the course of the velocity
    d2 = dynamics({"t": ref["t"], "vel_n_mps": ref["vel_n_mps"]}, smooth_s=0.5)
    assert np.median(d2["turn_rate_dps"][(t > 172) & (t < 180)]) == pytest.approx(15.0, rel=1e-2)


def test_by_state_maneuver_and_constant_velocity_windows():
    ref = drive()
    t_gps = np.arange(0.0, 300.0, 1.0)
    man = resolve_outages(
        {"kind": "by_state", "state": "maneuver", "length_s": 10, "count": 2, "offset_s": 40},
        t_gps,
        ref,
    )
    assert len(man) == 2
    for a, b in man:
        assert b - a == 10.0
        # every chosen window lies inside the acceleration or the turn
        assert (100 <= a and b <= 115) or (170 <= a and b <= 182)
    assert {100 <= a <= 105 for a, _ in man} == {True, False}  # one of each manoeuvre
    cv = resolve_outages(
        {
            "kind": "by_state",
            "state": "constant_velocity",
            "length_s": 20,
            "count": 3,
            "offset_s": 40,
        },
        t_gps,
        ref,
    )
    assert len(cv) == 3
    d = dynamics(ref)
    for a, b in cv:
        sel = (d["t"] >= a) & (d["t"] <= b)
        assert np.max(d["acc_h_mps2"][sel]) < 0.5 and np.max(d["turn_rate_dps"][sel]) < 5.0
        assert np.min(d["speed_mps"][sel]) >= 2.0  # moving, not parked
    starts = sorted(a for a, _ in cv)
    assert all(s1 - s0 >= 40.0 for s0, s1 in zip(starts, starts[1:]))  # L + separation apart


def test_by_state_without_candidates_is_an_error():
    ref = drive()
    with pytest.raises(InputError, match=r"no 100 s window at state maneuver"):
        resolve_outages(
            {"kind": "by_state", "state": "maneuver", "length_s": 100}, np.arange(0.0, 300.0), ref
        )


# ------------------------------------------------------------------ named and validation protocols
def test_named_protocols_and_the_drive_0708_validation_protocol_is_disjoint() -> None:
    import numpy as np

    from fusionkit.eval.protocols import DRIVE_0708_15S, NAMED, resolve_outages

    t = 1000.0 + np.arange(0.0, 549.0 + 1e-9, 0.25)  # drive_0708's 549 s of GNSS at 4 Hz
    scored = resolve_outages({"name": "drive_0708_15s"}, t)
    assert scored == resolve_outages(DRIVE_0708_15S, t) and len(scored) == 11
    val = resolve_outages({"name": "drive_0708_validation"}, t)
    assert len(val) == 10 and all(b - a == 15.0 for a, b in val)
    # disjoint from every scored outage, and not a shift of them: the offsets differ
    assert not any(a <= d and c <= b for a, b in scored for c, d in val)
    offsets = {round(c - max(b for a, b in scored if b < c), 6) for c, _ in val}
    assert len(offsets) >= 5
    # GNSS between consecutive validation outages, inside the drive's margins
    assert min(c - b for (_, b), (c, _) in zip(val[:-1], val[1:])) >= 20.0
    assert val[0][0] >= t[0] + 40.0 and val[-1][1] <= t[-1] - 30.0
    assert set(NAMED) == {"drive_0708_15s", "drive_0708_30s", "drive_0708_validation"}


def test_named_and_relative_protocol_errors() -> None:
    import numpy as np

    from fusionkit.eval.protocols import resolve_outages

    t = np.arange(100.0, 200.0, 1.0)
    assert resolve_outages({"kind": "explicit", "windows": [[10, 20]], "relative_to": "first_gnss"}, t) == [
        (110.0, 120.0)
    ]
    with pytest.raises(InputError, match=r"outage_protocol\.name: unknown protocol 'nope'"):
        resolve_outages({"name": "nope"}, t)
    with pytest.raises(InputError, match=r"outage_protocol\.relative_to: expected first_gnss"):
        resolve_outages({"kind": "explicit", "windows": [], "relative_to": "start"}, t)
    with pytest.raises(InputError, match=r"outage_protocol\.count: unknown key next to name"):
        resolve_outages({"name": "drive_0708_15s", "count": 2}, t)
