"""The statistics of a claim across seeds: a t interval of the mean and the verdict it gives.

:func:`verdict` judges a claim against 0 (holds / contradicted / not shown);
:func:`target_verdict` judges a real-road measure against its target (meets / misses / not
shown).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy.stats

LEVEL = 0.95

HOLDS, NOT_SHOWN, CONTRADICTED = "holds", "not shown", "contradicted"
POSITIVE, NEGATIVE = "> 0", "< 0"

MEETS, MISSES = "meets", "misses"
AT_LEAST, AT_MOST = ">=", "<="


def t_interval(values: Sequence[float | None], level: float = LEVEL
               ) -> tuple[float | None, float | None, float | None]:
    """``(mean, low, high)``: mean ± t((1 + level) / 2, n - 1) · sd / √n over the non-null values.

    The interval is ``None`` with fewer than two values (no spread to estimate); the mean is
    ``None`` with none.
    """
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return None, None, None
    mean = float(x.mean())
    if len(x) < 2:
        return mean, None, None
    half = float(scipy.stats.t.ppf((1 + level) / 2, len(x) - 1) * x.std(ddof=1)
                 / math.sqrt(len(x)))
    return mean, mean - half, mean + half


def verdict(low: float | None, high: float | None, expected: str) -> str:
    """``holds`` when the interval lies on the ``expected`` side of 0, ``contradicted`` when on
    the other, else ``not shown`` (also without an interval)."""
    if low is None or high is None:
        return NOT_SHOWN
    if expected == POSITIVE:
        return HOLDS if low > 0 else CONTRADICTED if high < 0 else NOT_SHOWN
    if expected == NEGATIVE:
        return HOLDS if high < 0 else CONTRADICTED if low > 0 else NOT_SHOWN
    raise ValueError(f"expected must be {POSITIVE!r} or {NEGATIVE!r}, not {expected!r}")


def target_verdict(low: float | None, high: float | None, target: float,
                   comparison: str) -> str:
    """``meets`` when the whole interval is on the target's side (the target itself included),
    ``misses`` when it is entirely on the other side, else ``not shown`` (also without an
    interval)."""
    if low is None or high is None:
        return NOT_SHOWN
    if comparison == AT_LEAST:
        return MEETS if low >= target else MISSES if high < target else NOT_SHOWN
    if comparison == AT_MOST:
        return MEETS if high <= target else MISSES if low > target else NOT_SHOWN
    raise ValueError(f"comparison must be {AT_LEAST!r} or {AT_MOST!r}, not {comparison!r}")


def spearman_ttlc(ttlc_s: Sequence[float | None], mean: Sequence[float | None]) -> float | None:
    """Spearman correlation of TTLC and the mean LC probability over the non-empty bins.

    ``None`` when fewer than three bins are filled or either column is constant (undefined).
    """
    pairs = [(t, m) for t, m in zip(ttlc_s, mean, strict=True) if t is not None and m is not None]
    if len(pairs) < 3:
        return None
    t, m = np.array(pairs, dtype=float).T
    if np.ptp(t) == 0 or np.ptp(m) == 0:
        return None
    return float(scipy.stats.spearmanr(t, m)[0])
