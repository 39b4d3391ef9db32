"""The observer map of section 3.3: law (22) with the slip observer over step command ×
observer friction level, and each failing level's boundary bisected (batched engine)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from mjtraction.analysis.describing import outcome
from mjtraction.case import Case
from mjtraction.engines import simulate
from mjtraction.paper.cases import minimum_time, slip_case
from mjtraction.paper.records import ObserverMap

if TYPE_CHECKING:
    from mjtraction.paper.records import Settings

__all__ = [
    "observer_case",
    "observer_outcome",
    "observer_outcomes",
    "run_observer_map",
]


def observer_case(scale: float, x_r: float) -> Case:
    """One cell of the observer map: law (22), soft Coulomb plant and observer at ``scale``
    [× true level], step ``x_r`` [m]."""
    # Long enough to settle: four minimum times 2√x_r plus room for a slow
    # (underestimating) observer; 0.25× at step 100 needs about 70 s.
    # Rounded up to the 0.02 s output grid (a duration is a whole number of outputs).
    duration = math.ceil((40.0 + 4.0 * minimum_time(x_r, 1.0)) / 0.02) * 0.02
    return slip_case(
        "soft-coulomb", f"soft-coulomb:scale={scale:g},K1=0,K2=1", x_r, duration
    ).replace(output_dt=0.02)


def observer_outcome(scale: float, x_r: float) -> str:
    """The outcome of :func:`observer_case` on the per-case engine (SciPy LSODA): the
    reference the batched map is tested against. A runaway is 'diverged', a NaN 'failed'."""
    from mjtraction.errors import Diverged, SimulationError

    try:
        return outcome(simulate(observer_case(scale, x_r)))
    except Diverged:  # a state past the runaway bound
        return "diverged"
    except SimulationError:  # NaN or inf from a model or the solver
        return "failed"


def observer_outcomes(cells: Sequence[tuple[float, float]]) -> list[str]:
    """The outcomes of many (scale, x_r) cells at once, on the batched analytic engine.

    The cells' run lengths differ (they grow with x_r), so every lane runs to the longest
    and each is judged on its own [0, duration]: the fixed-step integration is causal, so
    a lane cut at its duration is bit-identical to a run of that duration (tested), and the
    window criterion sees exactly the samples a run of its own length has.
    """
    from mjtraction.analysis.describing import outcome_arrays
    from mjtraction.engines.analytic_batch import simulate_batch

    cases = [observer_case(s, x) for s, x in cells]
    longest = max(c.duration for c in cases)
    res = simulate_batch([c.replace(duration=longest) for c in cases])
    assert res.x is not None  # trajectories are kept by default
    out = []
    for i, c in enumerate(cases):
        n = c.n_samples
        x = res.x[i, :n]
        # NaN within its own run: diverged if the lane left the bound, failed if it went NaN
        away = not np.isfinite(x).all() and not (res.failure is not None and res.failure[i])
        out.append(str(outcome_arrays(res.t[:n], x, c.x_r, x0=x[0], ran_away=away)))
    return out


def run_observer_map(settings: Settings, tick: Callable) -> ObserverMap:
    """Law (22) with the observer over ``settings.map_steps`` × ``settings.map_scales``,
    then, per level that fails, the boundary bisected to ``settings.map_rtol``.

    On the batched analytic engine (fixed 2.5 ms ROS2 steps, compiled): all cells in one
    batch, then one batch per bisection round (one lane per failing level). Its outcomes
    equal per-case LSODA on the whole default grid (measured, 96 of 96) and tests check a
    sample of cells and both ends of a bisected bracket against :func:`observer_outcome`.
    The bisection assumes one boundary per level (steps below it converge): what the grid
    shows, and what the claim tests.
    """
    steps = np.asarray(settings.map_steps, dtype=float)
    scales = np.asarray(settings.map_scales, dtype=float)
    grid = [(float(s), float(x)) for s in scales for x in steps]
    out = np.array(observer_outcomes(grid), dtype=object).reshape(len(scales), len(steps))
    for s, x in grid:
        tick(f"map {s:g}x, step {x:g}")
    lower = np.full(len(scales), np.nan)
    upper = np.full(len(scales), np.nan)
    for i in range(len(scales)):
        bad = np.nonzero(out[i] != "converged")[0]
        if len(bad) and bad[0] > 0:
            lower[i], upper[i] = steps[bad[0] - 1], steps[bad[0]]
    rows = [i for i in range(len(scales)) if np.isfinite(upper[i])]
    while True:
        rows = [i for i in rows if upper[i] - lower[i] > settings.map_rtol * lower[i]]
        if not rows:
            break
        mids = [(float(scales[i]), 0.5 * (lower[i] + upper[i])) for i in rows]
        for i, (_, mid), r in zip(rows, mids, observer_outcomes(mids), strict=True):
            if r == "converged":
                lower[i] = mid
            else:
                upper[i] = mid
    tick("observer boundaries")
    return ObserverMap(steps, scales, out.astype(str), lower, upper, settings.map_rtol)
