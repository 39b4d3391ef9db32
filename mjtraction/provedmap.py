"""Proved, predicted and simulated stability boundaries on one map (compute, then plot).

- *proved*: :func:`proved_steps`, the largest step from rest that a verified Lyapunov
  certificate (:func:`mjtraction.regions.prove_step`) covers, for each value of a gain;
- *predicted*: :func:`predicted_steps`, the describing function's critical step (below);
- *simulated*: the boundary of an outcome map (a sweep, e.g.
  :func:`mjtraction.sweep.pd_step_map`), as :func:`mjtraction.sweep.critical_boundary`.

The describing function predicts a limit-cycle slip amplitude A* (N(A*) = N*), not a step.
On the boundary N = N* the quasi-linear loop ξ' = A_T(N*) ξ has roots ±jΩ and one real
root; a step from rest, ξ0 = (−x_r, 0, 0), excites the ±jΩ mode with a slip amplitude
proportional to x_r, a_Ω·x_r (a_Ω from the modal decomposition of ξ0). The predicted
critical step is the one whose oscillation has the limit cycle's amplitude, x_r = A*/a_Ω: a
first-harmonic estimate, no bound (at the paper's case: 2.21 m against the simulated 3.28 m).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .absolute import lure_loop
from .analysis import critical_amplitude, critical_gain
from .laws import linear_law
from .regions import prove_step

if TYPE_CHECKING:
    import xarray as xr

    from .case import Case

__all__ = ["plot_proved_region", "predicted_step", "predicted_steps", "proved_steps"]


def _cases(base: Case, axis: str, values: ArrayLike) -> tuple[np.ndarray, list[Case]]:
    from .case import Case
    from .sweep.grid import apply_params

    if not isinstance(base, Case):
        raise ValueError(f"base must be a Case, got {base!r}")
    vals = np.asarray(values, dtype=float)
    if vals.ndim != 1 or vals.size < 1 or not np.all(np.isfinite(vals)):
        raise ValueError(f"values of {axis!r} must be a non-empty 1-D array of finite numbers")
    if axis == "x_r":
        raise ValueError("axis is the gain (or plant/friction field) of the map, not x_r")
    if base.observer is not None:
        raise ValueError("proved regions cover laws (18) and (22) on the measured v_s: no observer")
    return vals, [apply_params(base, {axis: float(v)}) for v in vals]


def proved_steps(
    base: Case, axis: str, values: ArrayLike, *, criterion: str = "popov", **search
) -> xr.Dataset:
    """The largest proved step x_r_max [m] for each value of ``axis`` (e.g. "controller.G2").

    Data variables over ``axis``: x_r_max (0 where nothing is proved), q [s], slip range
    v_range [m/s], drive range u_range [m/s²], sector bounds k1, k2 [1/s] and the LMI
    margin. ``search`` goes to :func:`mjtraction.regions.prove_step`. Every proved step
    |x_r| <= x_r_max converges (the certificate's level set shrinks with x_r).
    """
    import xarray as xr

    vals, cases = _cases(base, axis, values)
    cols: dict[str, list[float]] = {
        k: [] for k in ("x_r_max", "q", "v_range", "u_range", "k1", "k2", "margin")
    }
    for case in cases:
        cert = prove_step(case.plant, case.friction, case.controller, criterion=criterion, **search)
        row = (
            dict.fromkeys(cols, math.nan) | {"x_r_max": 0.0}
            if cert is None
            else {
                "x_r_max": cert.x_r_max,
                "q": cert.q,
                "v_range": cert.sector.v_max,
                "u_range": cert.u_range,
                "k1": cert.sector.lower,
                "k2": cert.sector.upper,
                "margin": cert.margin,
            }
        )
        for k in cols:
            cols[k].append(row[k])
    return xr.Dataset(
        {k: ((axis,), np.asarray(v)) for k, v in cols.items()},
        coords={axis: vals},
        attrs={"criterion": criterion, "friction": base.friction.name},
    )


def predicted_step(case: Case) -> float:
    """The describing function's critical step [m] (module doc); inf where it predicts no
    limit cycle (law (22) with G2 G3 >= G1), nan where its amplitude cannot be found."""
    plant, ctrl = case.plant, linear_law(case.controller)
    n_star = critical_gain(plant, ctrl)
    if not n_star > 0:
        return math.inf
    amp = critical_amplitude(case.friction, plant, ctrl)
    if not amp > 0:
        return math.nan
    loop = lure_loop(plant, ctrl)
    lam, vec = np.linalg.eig(loop.transformed(n_star))
    i = int(np.argmax(np.abs(lam.imag)))
    coef = np.linalg.solve(vec, np.array([-1.0, 0.0, 0.0], dtype=complex))
    per_step = 2.0 * abs(coef[i]) * abs(vec[2, i])  # slip amplitude per metre of step
    return float(amp / per_step)


def predicted_steps(base: Case, axis: str, values: ArrayLike) -> xr.DataArray:
    """:func:`predicted_step` [m] for each value of ``axis``."""
    import xarray as xr

    vals, cases = _cases(base, axis, values)
    return xr.DataArray(
        np.array([predicted_step(c) for c in cases]), coords={axis: vals}, dims=(axis,)
    )


def plot_proved_region(
    outcomes: xr.Dataset,
    proved: xr.Dataset,
    predicted: xr.DataArray | None = None,
    *,
    ax=None,
    **map_options,
):
    """The outcome map with the proved region, the predicted and the simulated boundary.

    outcomes: a two-axis outcome Dataset over x_r and the gain axis of ``proved`` (a sweep's
    Dataset); proved: :func:`proved_steps`; predicted: :func:`predicted_steps` (optional).
    Drawn by :func:`mjtraction.sweep.plot_stability_map` (``map_options`` go to it); the
    proved region (steps up to x_r_max) is hatched and outlined, labelled proved; the
    predicted boundary dashed, the simulated one solid. Returns the figure.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .sweep import critical_boundary, plot_stability_map

    (axis,) = proved["x_r_max"].dims
    fig = plot_stability_map(outcomes, x="x_r", y=str(axis), ax=ax, boundary=False, **map_options)
    ax = fig.axes[0] if ax is None else ax
    legend = ax.get_legend()
    handles = list(legend.legend_handles) if legend is not None else []
    g = proved[axis].values
    xm = proved["x_r_max"].values
    ax.fill_betweenx(g, 0.0, xm, facecolor="none", edgecolor="k", hatch="///", lw=0)
    ax.plot(xm, g, color="navy", lw=2)
    handles.append(
        Patch(
            facecolor="none",
            edgecolor="navy",
            hatch="///",
            label=f"proved ({proved.attrs.get('criterion', '')})",
        )
    )
    if predicted is not None:
        p = predicted.values
        ax.plot(
            np.where(np.isfinite(p), p, np.nan),
            predicted[axis].values,
            "--",
            color="#6a3d9a",
            lw=1.8,
        )
        handles.append(
            Line2D([], [], color="#6a3d9a", ls="--", lw=1.8, label="predicted (describing fn)")
        )
    b = critical_boundary(outcomes.squeeze(), along="x_r")
    est = b["estimate"].values
    ax.plot(np.where(np.isfinite(est), est, np.nan), b[axis].values, "k-", lw=1.5)
    handles.append(Line2D([], [], color="k", lw=1.5, label="simulated boundary"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig
