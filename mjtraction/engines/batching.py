"""What the batched engines share: the case check, grouping by structure, the result."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..case import Case, Trajectory
from ..closedloop import structure_key

__all__ = ["SIGNALS", "BatchResult", "check_batch", "run_grouped"]

SIGNALS = ("x", "v", "v_s", "u", "f", "v_s_hat")


@dataclass(frozen=True)
class BatchResult:
    """Sampled signals of N cases at the common times t.

    t [s] (n,); x [m], v [m/s], v_s [m/s], u [m/s²], f [m/s²], v_s_hat [m/s] (NaN in lanes
    without an observer): (N, n) arrays, NaN after a lane's runaway.
    runaway_time: (N,) the first output time [s] after the lane left the bound, from which
        its samples are NaN (NaN if it never did).
    """

    t: NDArray
    x: NDArray
    v: NDArray
    v_s: NDArray
    u: NDArray
    f: NDArray
    v_s_hat: NDArray
    runaway_time: NDArray
    cases: tuple[Case, ...]
    engine: str = "analytic-batch"

    def __len__(self) -> int:
        return len(self.cases)

    def trajectory(self, i: int) -> Trajectory:
        """Lane i as a per-case Trajectory (refused for a runaway lane: it has NaN)."""
        if np.isfinite(self.runaway_time[i]):
            raise ValueError(
                f"lane {i} ran away at t = {self.runaway_time[i]:.4g} s; it has no full trajectory"
            )
        case = self.cases[i]
        return Trajectory(
            t=self.t,
            x=self.x[i],
            v=self.v[i],
            v_s=self.v_s[i],
            u=self.u[i],
            f=self.f[i],
            v_s_hat=None if case.observer is None else self.v_s_hat[i],
            case=case,
            engine=self.engine,
        )


def check_batch(cases: Sequence[Case], what: str) -> tuple[Case, ...]:
    """The cases as a tuple, refused unless they are Cases sharing one time grid."""
    cases = tuple(cases)
    if not cases:
        raise ValueError(f"{what} needs at least one case")
    for k in cases:
        if not isinstance(k, Case):
            raise TypeError(f"cases must be Case objects, got {type(k).__name__}")
    if any(k.estimator is not None for k in cases):
        raise ValueError(
            f"{what}: a friction estimator's mu_hat is logged per case only; run the cases "
            "one by one (simulate)"
        )
    grids = {(k.duration, k.output_dt, k.control_dt) for k in cases}
    if len(grids) != 1:
        raise ValueError(
            "all cases of a batch must share duration, output_dt and control_dt; got "
            f"{sorted(grids, key=str)}"
        )
    return cases


def run_grouped(
    cases: tuple[Case, ...],
    run_group: Callable[[list[Case]], dict[str, NDArray]],
    engine: str,
) -> BatchResult:
    """Run each structure group of ``cases`` with ``run_group``; lanes back in case order.

    One group (the usual sweep) is returned as computed, without a second copy.
    """
    groups: dict[tuple, list[int]] = {}
    for i, k in enumerate(cases):
        groups.setdefault(structure_key(k), []).append(i)
    t = cases[0].t
    if len(groups) == 1:
        res = run_group(list(cases))
        cols, runaway = {k: res[k] for k in SIGNALS}, res["runaway_time"]
    else:
        cols = {k: np.full((len(cases), len(t)), np.nan) for k in SIGNALS}
        runaway = np.full(len(cases), np.nan)
        for idx in groups.values():
            res = run_group([cases[i] for i in idx])
            for name in cols:
                cols[name][idx] = res[name]
            runaway[idx] = res["runaway_time"]
    return BatchResult(t=t, runaway_time=runaway, cases=cases, engine=engine, **cols)
