"""Outage protocols: where to withhold GNSS for an evaluation.

A protocol is a small mapping (config key ``outage_protocol``) that
:func:`resolve_outages` turns into windows ``[(t0, t1), ...]`` (GPS withheld for
``t0 <= t <= t1``, the semantics of the top-level ``outages`` list). Times are
on the input files' time scale; ``offset_s`` and ``end_margin_s`` are relative
to the first and last GNSS epoch. Kinds (full reference: ``docs/ablations.md``):

``explicit``
    ``{kind: explicit, windows: [[t0, t1], ...], relative_to: first_gnss}``
    (``relative_to`` optional: the times count from the first GNSS epoch).
``periodic``
    ``{kind: periodic, length_s: L, period_s: P | gap_s: G, offset_s | t0_s,
    end_margin_s | t_end_s, count}``: outages of ``L`` seconds starting every ``P``
    seconds (or with ``G`` seconds of GNSS between them), the first at
    ``t0_s`` (absolute) or ``offset_s`` after the first GNSS epoch, none ending
    later than ``t_end_s`` or ``end_margin_s`` before the last GNSS epoch.
    drive_0708 (docs/real-data.md): ``{length_s: 15, gap_s: 30, offset_s: 40,
    end_margin_s: 30}`` gives 11 outages on its 549 s of GNSS.
``by_state``
    ``{kind: by_state, state: maneuver | constant_velocity, length_s, count, ...}``:
    the paper's two cases (section VI: [285, 305] s with variable velocity,
    [418, 438] s at nearly constant velocity), found from the reference's
    horizontal acceleration and turn rate.

A list of protocols gives the union of their windows. ``{name: NAME}`` is one of the
shipped protocols of :data:`NAMED` (``drive_0708_15s``, ``drive_0708_30s``,
``drive_0708_validation``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fusionkit.errors import InputError

__all__ = [
    "KINDS",
    "DRIVE_0708_15S",
    "DRIVE_0708_30S",
    "DRIVE_0708_VALIDATION",
    "NAMED",
    "resolve_outages",
    "explicit_windows",
    "periodic_windows",
    "dynamics",
    "state_windows",
]

#: Protocol kinds understood by :func:`resolve_outages`.
KINDS: tuple[str, ...] = ("explicit", "periodic", "by_state")

#: The drive_0708 protocol (docs/real-data.md): 15 s outages, 30 s of GNSS between them.
DRIVE_0708_15S: dict[str, Any] = {
    "kind": "periodic",
    "length_s": 15.0,
    "gap_s": 30.0,
    "offset_s": 40.0,
    "end_margin_s": 30.0,
}
#: The same with 30 s outages and 60 s of GNSS between them.
DRIVE_0708_30S: dict[str, Any] = {
    "kind": "periodic",
    "length_s": 30.0,
    "gap_s": 60.0,
    "offset_s": 40.0,
    "end_margin_s": 30.0,
}

#: drive_0708's validation protocol: ten 15 s outages, each inside one of the 30 s GNSS
#: stretches between the scored 15 s outages (DRIVE_0708_15S), so no validation outage overlaps a
#: scored one; their places in the stretches vary (2-13 s after its start), so they are not the
#: scored windows shifted, and 22-37 s of GNSS separate consecutive ones. Times from the first
#: GNSS epoch. Choose a drive_0708 setting (time offset, noise figures) on this protocol, score it
#: on DRIVE_0708_15S.
DRIVE_0708_VALIDATION: dict[str, Any] = {
    "kind": "explicit",
    "relative_to": "first_gnss",
    "windows": [
        [57.0, 72.0],
        [109.0, 124.0],
        [149.0, 164.0],
        [202.0, 217.0],
        [241.0, 256.0],
        [293.0, 308.0],
        [330.0, 345.0],
        [381.0, 396.0],
        [418.0, 433.0],
        [470.0, 485.0],
    ],
}

#: Shipped protocols by name (``outage_protocol: {name: NAME}``).
NAMED: dict[str, dict[str, Any]] = {
    "drive_0708_15s": DRIVE_0708_15S,
    "drive_0708_30s": DRIVE_0708_30S,
    "drive_0708_validation": DRIVE_0708_VALIDATION,
}

#: Tolerance on window bounds [s] (floating-point sums of periods).
_EPS = 1e-9

_COMMON = {"kind", "t0_s", "offset_s", "t_end_s", "end_margin_s", "count", "length_s"}
_KEYS = {
    "explicit": {"kind", "windows", "relative_to"},
    "periodic": _COMMON | {"period_s", "gap_s"},
    "by_state": _COMMON
    | {
        "state",
        "acc_threshold_mps2",
        "turn_rate_threshold_dps",
        "min_speed_mps",
        "min_fraction",
        "min_separation_s",
        "smooth_s",
    },
}


def _num(
    spec: Mapping[str, Any],
    key: str,
    where: str,
    default: Any = None,
    positive: bool = False,
    nonneg: bool = False,
) -> Any:
    if key not in spec or spec[key] is None:
        if default is ...:
            raise InputError(f"{where}.{key}: required, not given")
        return default
    v = spec[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InputError(f"{where}.{key}: expected a number, found {v!r}")
    v = float(v)
    if positive and not v > 0:
        raise InputError(f"{where}.{key}: must be > 0, found {v:g}")
    if nonneg and v < 0:
        raise InputError(f"{where}.{key}: must be >= 0, found {v:g}")
    return v


def _count(spec: Mapping[str, Any], where: str, default: int | None) -> int | None:
    v = spec.get("count", default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise InputError(f"{where}.count: expected an integer >= 1, found {v!r}")
    return int(v)


def _bounds(spec: Mapping[str, Any], t_gps: np.ndarray, where: str) -> tuple[float, float]:
    """Earliest start (``t0_s|offset_s``) and latest end (``t_end_s|end_margin_s``) of windows."""
    for a, b in (("t0_s", "offset_s"), ("t_end_s", "end_margin_s")):
        if spec.get(a) is not None and spec.get(b) is not None:
            raise InputError(f"{where}: give {a} or {b}, not both")
    need_gps = spec.get("t0_s") is None or spec.get("t_end_s") is None
    if need_gps and t_gps.size == 0:
        raise InputError(f"{where}: no GNSS epochs to place the outages on (give t0_s and t_end_s)")
    if spec.get("t0_s") is not None:
        start = _num(spec, "t0_s", where)
    else:
        start = float(t_gps[0]) + _num(spec, "offset_s", where, 0.0, nonneg=True)
    if spec.get("t_end_s") is not None:
        end = _num(spec, "t_end_s", where)
    else:
        end = float(t_gps[-1]) - _num(spec, "end_margin_s", where, 0.0, nonneg=True)
    return start, end


def explicit_windows(
    windows: Any, where: str = "outage_protocol.windows"
) -> list[tuple[float, float]]:
    """Validate explicit ``[[t0, t1], ...]`` windows, sorted by start.

    Raises
    ------
    InputError
        Not a list of pairs, non-finite values, or ``t1 < t0``.
    """
    if not isinstance(windows, (list, tuple)):
        raise InputError(f"{where}: expected a list of [t0, t1] pairs, found {windows!r}")
    out = []
    for i, w in enumerate(windows):
        if (
            not isinstance(w, (list, tuple))
            or len(w) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in w)
        ):
            raise InputError(f"{where}[{i}]: expected [t0, t1] (numbers), found {w!r}")
        a, b = float(w[0]), float(w[1])
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError(f"{where}[{i}]: times must be finite, found {w!r}")
        if b < a:
            raise InputError(f"{where}[{i}]: outage [{a:g}, {b:g}] ends before it starts")
        out.append((a, b))
    return sorted(out)


def periodic_windows(
    length_s: float,
    period_s: float,
    start_s: float,
    end_s: float,
    count: int | None = None,
) -> list[tuple[float, float]]:
    """Windows ``[start + k P, start + k P + L]`` for ``k = 0, 1, ...`` ending by ``end_s``.

    Parameters
    ----------
    length_s : float
        Outage length ``L`` [s].
    period_s : float
        Start-to-start spacing ``P`` [s] (``L`` plus the GNSS gap).
    start_s : float
        Start of the first outage [s].
    end_s : float
        No outage ends later than this [s].
    count : int, optional
        At most this many outages.

    Returns
    -------
    list of (t0, t1)

    Examples
    --------
    drive_0708's rule on 549 s of GNSS from t = 0 (first at 40 s, 30 s of GNSS
    between 15 s outages, none ending after 549 - 30 s):

    >>> len(periodic_windows(15.0, 45.0, 40.0, 549.0 - 30.0))
    11
    """
    out: list[tuple[float, float]] = []
    k = 0
    while count is None or k < count:
        a = start_s + k * period_s
        b = a + length_s
        if b > end_s + _EPS:
            break
        out.append((a, b))
        k += 1
    return out


def dynamics(reference: Mapping[str, Any], smooth_s: float = 1.0) -> dict[str, np.ndarray]:
    """Vehicle-dynamics signals of a reference trajectory.

    Parameters
    ----------
    reference : mapping
        ``t (N,)`` [s] and ``vel_n_mps (N, 3)`` [m/s]; ``rpy_rad (N, 3)`` optional
        (turn rate from the yaw; otherwise from the course of the velocity).
    smooth_s : float
        Moving-average length applied to the velocity before differentiation [s].

    Returns
    -------
    dict
        ``t``; ``speed_mps`` horizontal speed; ``acc_h_mps2`` magnitude of the
        horizontal acceleration (along-track and centripetal) [m/s^2];
        ``turn_rate_dps`` |yaw rate| [deg/s].
    """
    t = np.asarray(reference["t"], dtype=np.float64)
    if "vel_n_mps" not in reference or reference["vel_n_mps"] is None:
        raise ValueError("reference needs vel_n_mps")
    v = np.asarray(reference["vel_n_mps"], dtype=np.float64)[:, :2].copy()
    n = t.size
    if n < 3:
        raise ValueError("reference too short")
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(smooth_s / dt))) if dt > 0 else 1
    if w > 1:
        kernel = np.ones(w) / w
        for i in range(2):
            col = np.nan_to_num(v[:, i])
            pad = np.pad(col, (w // 2, w - 1 - w // 2), mode="edge")
            v[:, i] = np.convolve(pad, kernel, mode="valid")
    acc = np.stack([np.gradient(v[:, i], t) for i in range(2)], axis=1)
    speed = np.hypot(v[:, 0], v[:, 1])
    if "rpy_rad" in reference and reference["rpy_rad"] is not None:
        yaw = np.unwrap(np.asarray(reference["rpy_rad"], dtype=np.float64)[:, 2])
    else:
        yaw = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
        yaw[speed < 1.0] = np.nan
        good = np.isfinite(yaw)
        yaw = np.interp(t, t[good], yaw[good]) if good.any() else np.zeros(n)
    turn = np.degrees(np.abs(np.gradient(yaw, t)))
    return {
        "t": t,
        "speed_mps": speed,
        "acc_h_mps2": np.hypot(acc[:, 0], acc[:, 1]),
        "turn_rate_dps": turn,
    }


def state_windows(
    reference: Mapping[str, Any],
    candidates: np.ndarray,
    state: str,
    length_s: float,
    count: int = 1,
    start_s: float = -math.inf,
    end_s: float = math.inf,
    acc_threshold_mps2: float = 0.5,
    turn_rate_threshold_dps: float = 5.0,
    min_speed_mps: float = 2.0,
    min_fraction: float = 0.5,
    min_separation_s: float | None = None,
    smooth_s: float = 1.0,
) -> list[tuple[float, float]]:
    """Outage windows that start when the vehicle manoeuvres or drives at constant velocity.

    A reference epoch is *manoeuvring* when its horizontal acceleration exceeds
    ``acc_threshold_mps2`` or its turn rate ``turn_rate_threshold_dps``. Its score
    is ``max(acc / acc_threshold, turn / turn_threshold)``. A candidate window
    ``[s, s + L]`` (``s`` from ``candidates``, within ``start_s .. end_s``) qualifies

    - for ``maneuver`` when at least ``min_fraction`` of its epochs manoeuvre;
      the windows with the highest mean score are taken;
    - for ``constant_velocity`` when none of its epochs manoeuvres and the speed
      stays at or above ``min_speed_mps`` (moving, not parked); the lowest mean
      score wins.

    Windows are picked greedily, best first, at least ``min_separation_s`` apart
    (default ``length_s``), and returned sorted by time.

    Returns
    -------
    list of (t0, t1)
        Possibly fewer than ``count``.
    """
    if state not in ("maneuver", "constant_velocity"):
        raise ValueError(f"state must be maneuver or constant_velocity, found {state!r}")
    dyn = dynamics(reference, smooth_s)
    t = dyn["t"]
    score = np.maximum(
        dyn["acc_h_mps2"] / acc_threshold_mps2, dyn["turn_rate_dps"] / turn_rate_threshold_dps
    )
    score = np.nan_to_num(score, nan=0.0)
    moving = dyn["speed_mps"] >= min_speed_mps
    man = score >= 1.0
    sep = length_s if min_separation_s is None else float(min_separation_s)
    c = np.asarray(candidates, dtype=np.float64)
    c = np.unique(c[(c >= start_s - _EPS) & (c + length_s <= end_s + _EPS)])
    if c.size == 0:
        return []
    # window sums by cumulative sums over the reference epochs inside [s, s+L]
    i0 = np.searchsorted(t, c - _EPS, side="left")
    i1 = np.searchsorted(t, c + length_s + _EPS, side="right")
    cnt = i1 - i0

    def wsum(x: np.ndarray) -> np.ndarray:
        cs = np.concatenate([[0.0], np.cumsum(x, dtype=np.float64)])
        return cs[i1] - cs[i0]

    with np.errstate(invalid="ignore", divide="ignore"):
        mean_score = wsum(score) / cnt
        frac_man = wsum(man.astype(float)) / cnt
        frac_moving = wsum(moving.astype(float)) / cnt
    ok = cnt >= 2
    if state == "maneuver":
        ok &= frac_man >= min_fraction
        order = np.lexsort((c, -mean_score))
    else:
        ok &= (frac_man == 0.0) & (frac_moving == 1.0)
        order = np.lexsort((c, mean_score))
    chosen: list[float] = []
    for j in order:
        if not ok[j]:
            continue
        s = float(c[j])
        if all(abs(s - q) >= length_s + sep - _EPS for q in chosen):
            chosen.append(s)
            if len(chosen) >= count:
                break
    return [(s, s + length_s) for s in sorted(chosen)]


def _unknown(spec: Mapping[str, Any], kind: str, where: str) -> None:
    extra = sorted(set(spec) - _KEYS[kind])
    if extra:
        raise InputError(
            f"{where}.{extra[0]}: unknown key for kind {kind}, "
            f"expected one of {', '.join(sorted(_KEYS[kind]))}"
        )


def resolve_outages(
    spec: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    t_gps: Any,
    reference: Mapping[str, Any] | None = None,
    where: str = "outage_protocol",
) -> list[tuple[float, float]]:
    """Turn an outage protocol into windows.

    Parameters
    ----------
    spec : mapping or list of mappings
        The protocol (module docstring, ``docs/ablations.md``); a list gives the
        sorted union of its members' windows.
    t_gps : array_like, shape (K,)
        GNSS epoch times [s] (for ``offset_s``/``end_margin_s`` and the candidate
        starts of ``by_state``).
    reference : mapping, optional
        ``t``, ``vel_n_mps`` (and ``rpy_rad``) of the reference trajectory, needed by
        ``by_state`` (simulation: the truth; real data: the GNSS solution).
    where : str
        Prefix of error messages (the config file and dotted path).

    Returns
    -------
    list of (t0, t1)
        GPS withheld for ``t0 <= t <= t1``, sorted by start.

    Raises
    ------
    InputError
        An unknown kind or key, a missing or invalid number, or a ``by_state``
        protocol that finds no window.
    """
    t = np.sort(np.asarray(t_gps, dtype=np.float64).ravel())
    t = t[np.isfinite(t)]
    if isinstance(spec, (list, tuple)):
        out: list[tuple[float, float]] = []
        for i, s in enumerate(spec):
            out.extend(resolve_outages(s, t, reference, f"{where}[{i}]"))
        return sorted(out)
    if not isinstance(spec, Mapping):
        raise InputError(
            f"{where}: expected a mapping with kind: {'|'.join(KINDS)}, found {spec!r}"
        )
    if "name" in spec and "kind" not in spec:
        extra = sorted(set(spec) - {"name"})
        if extra:
            raise InputError(f"{where}.{extra[0]}: unknown key next to name (a named protocol)")
        named = NAMED.get(str(spec["name"]))
        if named is None:
            raise InputError(
                f"{where}.name: unknown protocol {spec['name']!r}, expected one of "
                f"{', '.join(NAMED)}"
            )
        return resolve_outages(named, t, reference, where)
    kind = spec.get("kind")
    if kind not in KINDS:
        raise InputError(f"{where}.kind: expected one of {', '.join(KINDS)}, found {kind!r}")
    _unknown(spec, kind, where)
    if kind == "explicit":
        if "windows" not in spec:
            raise InputError(f"{where}.windows: required, not given")
        wins = explicit_windows(spec["windows"], f"{where}.windows")
        rel = spec.get("relative_to")
        if rel is None:
            return wins
        if rel != "first_gnss":
            raise InputError(f"{where}.relative_to: expected first_gnss, found {rel!r}")
        if t.size == 0:
            raise InputError(f"{where}.relative_to: first_gnss, but there are no GNSS epochs")
        return [(float(t[0]) + a, float(t[0]) + b) for a, b in wins]

    length = _num(spec, "length_s", where, ..., positive=True)
    start, end = _bounds(spec, t, where)
    if kind == "periodic":
        if (spec.get("period_s") is None) == (spec.get("gap_s") is None):
            raise InputError(
                f"{where}: give exactly one of period_s (start to start) or gap_s (GNSS between)"
            )
        if spec.get("period_s") is not None:
            period = _num(spec, "period_s", where, positive=True)
            if period < length:
                raise InputError(
                    f"{where}.period_s: {period:g} is shorter than length_s {length:g}"
                )
        else:
            period = length + _num(spec, "gap_s", where, nonneg=True)
        return periodic_windows(length, period, start, end, _count(spec, where, None))

    # by_state
    state = spec.get("state")
    if state not in ("maneuver", "constant_velocity"):
        raise InputError(f"{where}.state: expected maneuver or constant_velocity, found {state!r}")
    if reference is None or reference.get("vel_n_mps") is None:
        raise InputError(
            f"{where}: kind by_state needs a reference trajectory with velocities "
            "(inputs.reference, a simulated truth, or the GNSS solution)"
        )
    count = _count(spec, where, 1) or 1
    kwargs = {
        k: _num(spec, k, where, None, positive=True)
        for k in ("acc_threshold_mps2", "turn_rate_threshold_dps", "smooth_s")
        if spec.get(k) is not None
    }
    for k in ("min_speed_mps", "min_separation_s"):
        if spec.get(k) is not None:
            kwargs[k] = _num(spec, k, where, None, nonneg=True)
    if spec.get("min_fraction") is not None:
        mf = _num(spec, "min_fraction", where)
        if not 0.0 < mf <= 1.0:
            raise InputError(f"{where}.min_fraction: must be in (0, 1], found {mf:g}")
        kwargs["min_fraction"] = mf
    wins = state_windows(reference, t, state, length, count, start, end, **kwargs)
    if not wins:
        raise InputError(
            f"{where}: no {length:g} s window at state {state} found "
            f"between {start:g} s and {end:g} s "
            "(lower the thresholds or the length)"
        )
    return wins
