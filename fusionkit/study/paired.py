"""Paired comparisons of ablation variants: differences against a baseline, intervals, wins.

Two variants run on the same units (the same seeds of a simulation, the same outage windows of
a real drive) are compared unit by unit: ``d_i = variant_i - baseline_i``. The summary gives the
mean difference with a two-sided 95 % Student-t interval over the paired units
(``mean(d) +- t_{0.975, n-1} s_d / sqrt(n)``; the t-interval, not a bootstrap, so that it is
exact for normal differences and reproducible), and the win count: the units where the variant's
error is strictly lower than the baseline's (ties counted apart).

Examples
--------
>>> r = paired_difference([1.0, 2.0, 3.0], [2.0, 3.0, 4.5])
>>> r["n"], r["mean"], r["wins"], r["ties"]
(3, -1.1666666666666667, 3, 0)
>>> round(r["ci_low"], 4), round(r["ci_high"], 4)
(-1.8838, -0.4496)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

__all__ = ["paired_difference", "t_quantile"]


def t_quantile(p: float, dof: int) -> float:
    """Quantile ``p`` of Student's t with ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(p, dof))


def paired_difference(
    variant: Sequence[float], baseline: Sequence[float], level: float = 0.95
) -> dict[str, Any]:
    """Mean paired difference ``variant - baseline`` with its t-interval and the win count.

    Parameters
    ----------
    variant, baseline : sequences of float, the same length
        The metric per paired unit (NaN or None units are dropped from both).
    level : float
        Two-sided confidence level of the interval.

    Returns
    -------
    dict
        ``n``, ``mean``, ``std`` (of the differences, n - 1), ``ci_low``, ``ci_high`` (None for
        n < 2), ``wins`` (variant lower), ``losses``, ``ties``, ``identical`` (every difference
        exactly 0).
    """
    if len(variant) != len(baseline):
        raise ValueError("paired_difference: the two sequences differ in length")
    d: list[float] = []
    for a, b in zip(variant, baseline, strict=True):
        if a is None or b is None:
            continue
        fa, fb = float(a), float(b)
        if math.isfinite(fa) and math.isfinite(fb):
            d.append(fa - fb)
    n = len(d)
    out: dict[str, Any] = {
        "n": n,
        "mean": None,
        "std": None,
        "ci_low": None,
        "ci_high": None,
        "wins": sum(1 for x in d if x < 0),
        "losses": sum(1 for x in d if x > 0),
        "ties": sum(1 for x in d if x == 0),
        "identical": n > 0 and all(x == 0 for x in d),
    }
    if not n:
        return out
    mean = math.fsum(d) / n
    out["mean"] = mean
    if n >= 2:
        std = math.sqrt(math.fsum((x - mean) ** 2 for x in d) / (n - 1))
        half = t_quantile(0.5 + level / 2.0, n - 1) * std / math.sqrt(n)
        out["std"] = std
        out["ci_low"] = mean - half
        out["ci_high"] = mean + half
    return out
