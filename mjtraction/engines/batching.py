"""What the batched engines share: the case check, grouping by structure, the result."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Case, Trajectory
from mjtraction.closedloop import structure_key
from mjtraction.engines.paths import PYTHON, combine

__all__ = ["SIGNALS", "BatchResult", "check_batch", "run_grouped"]

SIGNALS = ("x", "v", "v_s", "u", "f", "v_s_hat")


@dataclass(frozen=True)
class BatchResult:
    """Sampled signals of N cases at the common times t.

    t [s] (n,); x [m], v [m/s], v_s [m/s], u [m/s²], f [m/s²], v_s_hat [m/s] (NaN in lanes
    without an observer): (N, n) arrays, NaN after a lane's runaway; None when the run
    was asked for metrics only (``trajectories=False``).
    runaway_time: (N,) the first output time [s] after the lane left the bound or went NaN
        or inf, from which its samples are NaN (NaN if it never did).
    failure: (N,) str: why the lane failed (a friction model, law or step produced NaN or
        inf; its outcome is "failed", e.g. "friction model X returned nan at t = 0.31 s"),
        '' where it did not (a lane with a runaway_time and no failure ran away: "diverged").
    metrics: None, or (with ``metrics=StreamSpec(...)``) the streamed outcome and step
        metrics, (N,) arrays keyed as :func:`mjtraction.studies.sweep.metrics_arrays`'s, plus
        exit_time [s] (NaN unless the lane exited early: :mod:`.recording`).
    rolling_from: batched MuJoCo only, (N,): the time [s] from which the lane's last stick
        phase ran on MuJoCo's step recurrence instead of ``mj_step`` (:mod:`.rolling`);
        NaN where MuJoCo stepped the whole run; None on the other engines.
    path, path_reason: the path the lanes ran ("compiled", "python", or "mixed" across
        structure groups) and why not compiled (:mod:`.paths`).
    """

    t: NDArray
    x: NDArray | None
    v: NDArray | None
    v_s: NDArray | None
    u: NDArray | None
    f: NDArray | None
    v_s_hat: NDArray | None
    runaway_time: NDArray
    cases: tuple[Case, ...]
    engine: str = "analytic-batch"
    metrics: dict[str, NDArray] | None = None
    rolling_from: NDArray | None = None
    path: str = "python"
    path_reason: str = ""
    failure: NDArray | None = None  # None only where built by hand: no lane failed

    def __len__(self) -> int:
        return len(self.cases)

    @property
    def ran_away(self) -> NDArray[np.bool_]:
        """(N,) True where the lane left the runaway bound (diverged; NaN after), False
        where it did not or failed: what :func:`mjtraction.analysis.describing.outcome_arrays` takes
        as ``ran_away`` for these lanes' NaN traces."""
        failed = np.zeros(len(self), bool) if self.failure is None else self.failure != ""
        return np.isfinite(self.runaway_time) & ~failed

    def trajectory(self, i: int) -> Trajectory:
        """Lane i as a per-case Trajectory (refused for a runaway lane: it has NaN)."""
        if self.x is None:
            raise ValueError("this batch kept metrics only (trajectories=False)")
        # the signals are kept (or dropped) together: run_grouped
        assert self.v is not None and self.v_s is not None and self.u is not None
        assert self.f is not None and self.v_s_hat is not None
        if self.failure is not None and self.failure[i]:
            raise ValueError(f"lane {i} failed: {self.failure[i]}; it has no full trajectory")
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
            path=self.path,
            path_reason=self.path_reason,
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
    run_group: Callable[[list[Case]], dict[str, Any]],
    engine: str,
) -> BatchResult:
    """Run each structure group of ``cases`` with ``run_group``; lanes back in case order.

    One group (the usual sweep) is returned as computed, without a second copy. A group's
    result holds the SIGNALS (or None each, metrics only), runaway_time, failure and "metrics"
    (a dict of (N,) arrays, or None), and may hold "path" and "path_reason" (:mod:`.paths`).
    """
    groups: dict[tuple, list[int]] = {}
    for i, case in enumerate(cases):
        groups.setdefault(structure_key(case), []).append(i)
    t = cases[0].t
    cols: dict[str, NDArray | None]
    metrics: dict[str, NDArray] | None
    rolling: NDArray | None = None
    paths: list[tuple[str, str]] = []
    if len(groups) == 1:
        res = run_group(list(cases))
        paths.append((res.get("path", PYTHON), res.get("path_reason", "")))
        cols, runaway = {k: res[k] for k in SIGNALS}, res["runaway_time"]
        failure = res["failure"]
        metrics = res["metrics"]
        rolling = res.get("rolling_from")
    else:
        kept: dict[str, NDArray] = {}
        metrics = None
        runaway = np.full(len(cases), np.nan)
        failure = np.full(len(cases), "", dtype=object)
        for idx in groups.values():
            res = run_group([cases[i] for i in idx])
            paths.append((res.get("path", PYTHON), res.get("path_reason", "")))
            for k in SIGNALS:
                if res[k] is not None:
                    if k not in kept:
                        kept[k] = np.full((len(cases), len(t)), np.nan)
                    kept[k][idx] = res[k]
            if res["metrics"] is not None:
                if metrics is None:
                    metrics = {
                        k: np.empty(len(cases), dtype=object if a.dtype.kind == "U" else a.dtype)
                        for k, a in res["metrics"].items()
                    }
                for k, a in res["metrics"].items():
                    metrics[k][idx] = a
            runaway[idx] = res["runaway_time"]
            failure[idx] = res["failure"]
            if res.get("rolling_from") is not None:
                if rolling is None:
                    rolling = np.full(len(cases), np.nan)
                rolling[idx] = res["rolling_from"]
        cols = {k: kept.get(k) for k in SIGNALS}
        failure = failure.astype(str)
        if metrics is not None:  # texts were gathered as objects: no group's width truncates
            metrics = {k: a.astype(str) if a.dtype == object else a for k, a in metrics.items()}
    path, reason = combine(paths)
    return BatchResult(
        t=t,
        runaway_time=runaway,
        cases=cases,
        engine=engine,
        metrics=metrics,
        rolling_from=rolling,
        path=path,
        path_reason=reason,
        failure=failure,
        **cols,
    )
