"""The benchmark's statistics: a mean with its 95 % confidence interval per cell, and a
ranking only where the intervals separate.

Which interval and why: Student's t-interval, mean ± t_{0.975, n−1} · s/√n. The benchmark
draws few replicates per cell (5 by default: the cost is whole simulations), and at n = 5 a
percentile bootstrap's interval is too narrow (it resamples only the 5 values seen; its
coverage of a 95 % interval is near 80 % for normal data), while the t-interval is exact for
normal data and robust for the near-symmetric spread that sensor noise, mass and surface
level give a stopping distance. A cell whose runs did not all finish (a NaN headline:
never stopped, never reached the distance) has no interval: it is "never" and ranks last.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Interval", "mean_ci", "rank", "separated"]


@dataclass(frozen=True)
class Interval:
    """A mean and its confidence interval.

    mean, lo, hi: [the values' unit]; n: how many values; never: how many were NaN (then
    mean, lo and hi are +inf: the cell ranks last and separates from no other)
    """

    mean: float
    lo: float
    hi: float
    n: int
    never: int = 0

    @property
    def half(self) -> float:
        return (self.hi - self.lo) / 2.0


def mean_ci(values: Sequence[float], level: float = 0.95) -> Interval:
    """The t-interval of the mean of ``values`` at ``level`` (see the module doc); one
    value: a zero-width interval; any NaN: a 'never' cell."""
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        raise ValueError("values is empty: give at least one")
    never = int(np.count_nonzero(np.isnan(a)))
    if never:
        return Interval(math.inf, math.inf, math.inf, int(a.size), never)
    m = float(a.mean())
    if a.size == 1:
        return Interval(m, m, m, 1)
    from scipy.stats import t

    half = float(t.ppf(0.5 + level / 2.0, a.size - 1) * a.std(ddof=1) / math.sqrt(a.size))
    return Interval(m, m - half, m + half, int(a.size))


def separated(a: Interval, b: Interval) -> bool:
    """True when the intervals do not overlap (a 'never' cell separates from a finite
    one: it did not finish, the other did in every run)."""
    if a.never and b.never:
        return False
    if a.never or b.never:
        return True
    return a.hi < b.lo or b.hi < a.lo


def rank(cells: dict[str, Interval]) -> dict[str, int]:
    """Ranks (1 = best: the lowest mean) where the intervals separate: sorted by mean, a
    cell gets a new rank only if its interval separates from every cell of the rank above;
    cells that do not separate share a rank."""
    order = sorted(cells, key=lambda k: (cells[k].mean, k))
    out: dict[str, int] = {}
    group: list[str] = []
    r = 0
    for k in order:
        if not group or all(separated(cells[k], cells[g]) for g in group):
            r += 1
            group = [k]
        else:
            group.append(k)
        out[k] = r
    return out
