"""The paper's two maps as sweeps: law (18) over (G2 × step), law (22) over (observer × step)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from mjtraction.case import Case
from mjtraction.studies.sweep.grid import Grid
from mjtraction.studies.sweep.run import sweep

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["observer_scale_map", "pd_step_map"]


def _default_dt(engine: str, dt: float | None) -> float:
    """The engine's default output interval [s] (see mjtraction.engines.ENGINES)."""
    from mjtraction.engines import ENGINES

    return ENGINES[engine.removesuffix("-per-case")].output_dt if dt is None else dt


def pd_step_map(
    engine: str = "analytic",
    *,
    steps: ArrayLike | None = None,
    G2: ArrayLike | None = None,
    friction: str = "coulomb",
    duration: float = 60.0,
    dt: float | None = None,
    **sweep_options: Any,
) -> xr.Dataset:
    """Outcome map of law (18) over (step command x_r [m] × G2 [1/s]), G1 = 1, c = 1.

    The paper's Figures 5-6 setting; the critical step is ``critical_boundary(ds)``.
    Defaults: 64 × 64, x_r 0.5..8 m, G2 0.5..4.
    """
    steps = np.linspace(0.5, 8.0, 64) if steps is None else steps
    G2 = np.linspace(0.5, 4.0, 64) if G2 is None else G2
    base = Case.from_specs(
        friction=friction, controller="pd", duration=duration, output_dt=_default_dt(engine, dt)
    )
    return sweep(base, Grid.of({"controller.G2": G2, "x_r": steps}), engine=engine, **sweep_options)


def observer_scale_map(
    engine: str = "analytic",
    *,
    steps: ArrayLike | None = None,
    scales: ArrayLike | None = None,
    friction: str = "soft-coulomb",
    u_max: float = 10.0,
    duration: float = 120.0,
    dt: float | None = None,
    **sweep_options: Any,
) -> xr.Dataset:
    """Outcome map of law (22) on the observer's v̂_s over (x_r [m] × observer friction scale).

    Scale is the observer's friction level over the true one: < 1 underestimates (the paper
    finds it safe), > 1 overestimates (unstable for large steps). The paper's Figure 8
    setting as the reproduction report runs it: soft Coulomb (sharpness 100 s/m) in plant
    and observer, K1 = 0, K2 = 1, gains G1 = 1, G2 = 4, G3 = 25, |u| <= 10 m/s².
    Defaults: 32 × 32, x_r 2..100 m log-spaced, scale 0.25..3, 120 s (enough for the
    slowest underestimating observer at the largest step to settle). Draw it with
    ``plot_stability_map(ds, x="x_r", y="observer.scale", log=("x_r",),
    reference={"observer.scale": 1.0})``.
    """
    steps = np.geomspace(2.0, 100.0, 32) if steps is None else steps
    scales = np.linspace(0.25, 3.0, 32) if scales is None else scales
    base = Case.from_specs(
        friction=friction,
        controller="slip",
        observer=f"{friction}:K1=0,K2=1",
        u_max=u_max,
        duration=duration,
        output_dt=_default_dt(engine, dt),
    )
    return sweep(
        base, Grid.of({"observer.scale": scales, "x_r": steps}), engine=engine, **sweep_options
    )
