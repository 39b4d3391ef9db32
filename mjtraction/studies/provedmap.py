"""Proved, predicted and simulated stability boundaries on one map (compute, then plot).

- *proved*: :func:`proved_steps`, the largest step from rest that a verified Lyapunov
  certificate (:func:`mjtraction.analysis.regions.prove_step`) covers, for each value of a gain;
- *predicted*: :func:`predicted_steps`, the describing function's critical step (below);
- *simulated*: the boundary of an outcome map (a sweep, e.g.
  :func:`mjtraction.studies.sweep.pd_step_map`), as
  :func:`mjtraction.studies.sweep.critical_boundary`.

The describing function predicts a limit-cycle slip amplitude A* (N(A*) = N*), not a step.
On the boundary N = N* the quasi-linear loop ξ' = A_T(N*) ξ has roots ±jΩ and one real
root; a step from rest, ξ0 = (−x_r, 0, 0), excites the ±jΩ mode with a slip amplitude
proportional to x_r, a_Ω·x_r (a_Ω from the modal decomposition of ξ0). The predicted
critical step is the one whose oscillation has the limit cycle's amplitude, x_r = A*/a_Ω: a
first-harmonic estimate, no bound (at the paper's case: 2.21 m against the simulated 3.28 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from mjtraction.analysis.describing import critical_amplitude, critical_gain
from mjtraction.analysis.regions import default_slip_ranges, prove_step
from mjtraction.analysis.scope import DESCRIBING_FUNCTION, PROVE, Scope
from mjtraction.analysis.sliploop import slip_loop
from mjtraction.control.laws import linear_law

if TYPE_CHECKING:
    import xarray as xr

    from mjtraction.case import Case

__all__ = [
    "FAST_SEARCH",
    "ProvedMap",
    "key_numbers",
    "plot_proved_region",
    "predicted_step",
    "predicted_steps",
    "proved_map",
    "proved_steps",
]

FAST_SEARCH: dict[str, Any] = {"points": 7, "span": (0.1, 10.0)}
"""A coarser slip-range scan (7 values over v_ref·[0.1, 10], then the same golden section):
on law (18) over G2 = 0.5..4 and law (22) at |u| <= 10 its proved steps equal the default
scan's (25 values over v_ref·[0.02, 50]) to 1.1e-6 relative, at a third of the LMIs."""


def _cases(base: Case, axis: str, values: ArrayLike, scope: Scope) -> tuple[np.ndarray, list[Case]]:
    from mjtraction.case import Case
    from mjtraction.studies.sweep.grid import apply_params

    if not isinstance(base, Case):
        raise ValueError(f"base must be a Case, got {base!r}")
    scope.check(base)  # what the analysis does not model, named before any work
    vals = np.asarray(values, dtype=float)
    if vals.ndim != 1 or vals.size < 1 or not np.all(np.isfinite(vals)):
        raise ValueError(f"values of {axis!r} must be a non-empty 1-D array of finite numbers")
    if axis == "x_r":
        raise ValueError("axis is the gain (or plant/friction field) of the map, not x_r")
    cases = [apply_params(base, {axis: float(v)}) for v in vals]
    for case in cases:  # an axis may change the friction model's type (none does today)
        scope.check(case)
    return vals, cases


def proved_steps(
    base: Case,
    axis: str,
    values: ArrayLike,
    *,
    criterion: str = "popov",
    fast: bool = False,
    **search,
) -> xr.Dataset:
    """The largest proved step x_r_max [m] for each value of ``axis`` (e.g. "controller.G2").

    Data variables over ``axis``: x_r_max (0 where nothing is proved), q [s], slip range
    v_range [m/s], drive range u_range [m/s²], sector bounds k1, k2 [1/s] and the LMI
    margin. ``search`` goes to :func:`mjtraction.analysis.regions.prove_step`; ``fast``: the
    :data:`FAST_SEARCH` scan of slip ranges. Every proved step |x_r| <= x_r_max converges
    (the certificate's level set shrinks with x_r).
    """
    import xarray as xr

    vals, cases = _cases(base, axis, values, PROVE)
    cols: dict[str, list[float]] = {
        k: [] for k in ("x_r_max", "q", "v_range", "u_range", "k1", "k2", "margin")
    }
    for case in cases:
        extra: dict[str, Any] = dict(search)
        if fast and "slip_ranges" not in extra:
            extra["slip_ranges"] = default_slip_ranges(
                case.plant, case.friction, case.controller, **FAST_SEARCH
            )
        cert = prove_step(case.plant, case.friction, case.controller, criterion=criterion, **extra)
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
    limit cycle (law (22) with G2 G3 >= G1), nan where its amplitude cannot be found.
    A case the prediction does not model (:data:`mjtraction.analysis.scope.DESCRIBING_FUNCTION`: a
    drive limit, an observer, a grade, hysteresis, ...) is a ValueError naming the feature."""
    DESCRIBING_FUNCTION.check(case)
    plant, ctrl = case.plant, linear_law(case.controller)
    n_star = critical_gain(plant, ctrl)
    if not n_star > 0:
        return math.inf
    amp = critical_amplitude(case.friction, plant, ctrl)
    if not amp > 0:
        return math.nan
    loop = slip_loop(plant, ctrl)
    lam, vec = np.linalg.eig(loop.transformed(n_star))
    i = int(np.argmax(np.abs(lam.imag)))
    coef = np.linalg.solve(vec, np.array([-1.0, 0.0, 0.0], dtype=complex))
    per_step = 2.0 * abs(coef[i]) * abs(vec[2, i])  # slip amplitude per metre of step
    return float(amp / per_step)


def predicted_steps(base: Case, axis: str, values: ArrayLike) -> xr.DataArray:
    """:func:`predicted_step` [m] for each value of ``axis``."""
    import xarray as xr

    vals, cases = _cases(base, axis, values, DESCRIBING_FUNCTION)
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
    Drawn by :func:`mjtraction.studies.sweep.plot_stability_map` (``map_options`` go to it); the
    proved region (steps up to x_r_max) is hatched and outlined, labelled proved; the
    predicted boundary dashed, the simulated one solid. Returns the figure.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from mjtraction.studies.sweep import critical_boundary, plot_stability_map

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


@dataclass(frozen=True)
class ProvedMap:
    """Law (18) over step × G2: the simulated outcomes, the proved and predicted steps.

    outcomes: the sweep Dataset (x_r × controller.G2); proved: :func:`proved_steps`;
    predicted: :func:`predicted_steps`; engine: the simulated map's engine.
    """

    outcomes: xr.Dataset
    proved: xr.Dataset
    predicted: xr.DataArray
    engine: str

    AXIS: ClassVar[str] = "controller.G2"

    def frame(self):
        """One row per G2 (pandas): proved step [m] and its certificate (q [s], slip range
        [m/s], drive range [m/s²]), the predicted step [m], the simulated boundary's bracket
        [m] (last converged step, first failed one: inf if none failed) and its midpoint."""
        import pandas as pd

        from mjtraction.studies.sweep import critical_boundary

        b = critical_boundary(self.outcomes.squeeze(), along="x_r")
        g = self.proved[self.AXIS].values
        sel = {self.AXIS: g}
        return pd.DataFrame(
            {
                "G2": g,
                "proved_x_r": self.proved["x_r_max"].values,
                "q": self.proved["q"].values,
                "slip_range": self.proved["v_range"].values,
                "drive_range": self.proved["u_range"].values,
                "predicted_x_r": self.predicted.values,
                "simulated_lower": b["lower"].sel(sel).values,
                "simulated_upper": b["upper"].sel(sel).values,
                "simulated_x_r": b["estimate"].sel(sel).values,
            }
        )

    def markdown(self) -> str:
        """The table of :meth:`frame` in Markdown (steps [m], 3 significant digits)."""
        rows = [
            f"| G2 [1/s] | proved x_r [m] ({self.proved.attrs.get('criterion', '')}) "
            f"| predicted (DF) [m] | simulated ({self.engine}) [m] |",
            "|---|---|---|---|",
        ]
        for r in self.frame().itertuples():
            sim = (
                f"{r.simulated_lower:.3g} to {r.simulated_upper:.3g}"
                if math.isfinite(r.simulated_upper)
                else f"> {r.simulated_lower:.3g}"
            )
            rows.append(f"| {r.G2:.3g} | {r.proved_x_r:.3g} | {r.predicted_x_r:.3g} | {sim} |")
        return "\n".join(rows) + "\n"

    def plot(self, *, ax=None, **map_options):
        """:func:`plot_proved_region` of this map (labels and title filled in)."""
        map_options.setdefault(
            "labels", {"x_r": "step command x_r [m]", self.AXIS: "velocity gain G2 [1/s]"}
        )
        map_options.setdefault(
            "title",
            f"law (18), {self.proved.attrs.get('friction', '')}: proved / predicted / "
            f"simulated ({self.engine})",
        )
        return plot_proved_region(self.outcomes, self.proved, self.predicted, ax=ax, **map_options)


def proved_map(
    steps: ArrayLike | None,
    G2: ArrayLike | None,
    *,
    friction: str = "coulomb",
    engine: str = "analytic",
    criterion: str = "popov",
    fast: bool = True,
    outcomes: xr.Dataset | None = None,
    **sweep_options,
) -> ProvedMap:
    """Law (18) (G1 = 1, c = 1) over ``steps`` [m] × ``G2`` [1/s]: the outcome map
    (:func:`mjtraction.studies.sweep.pd_step_map` on ``engine``, or ``outcomes`` if given, a sweep
    over the same axes), the proved steps (``fast``: the :data:`FAST_SEARCH` scan) and the
    describing function's predicted steps (nan where it does not model the friction:
    hysteresis, its reason in ``predicted.attrs["not_modelled"]``). ``sweep_options`` go to
    the sweep. What the proof does not model is refused before the sweep starts."""
    from mjtraction.case import Case
    from mjtraction.studies.sweep import pd_step_map

    base = Case.from_specs(friction=friction, controller="pd")
    PROVE.check(base)
    if outcomes is None:
        outcomes = pd_step_map(engine, steps=steps, G2=G2, friction=friction, **sweep_options)
    g2 = np.asarray(outcomes[ProvedMap.AXIS].values, dtype=float)
    proved = proved_steps(base, ProvedMap.AXIS, g2, criterion=criterion, fast=fast)
    why = DESCRIBING_FUNCTION.refusal(base)
    if why is None:
        predicted = predicted_steps(base, ProvedMap.AXIS, g2)
    else:
        import xarray as xr

        predicted = xr.DataArray(
            np.full(g2.shape, math.nan),
            coords={ProvedMap.AXIS: g2},
            dims=(ProvedMap.AXIS,),
            attrs={"not_modelled": why},
        )
    return ProvedMap(outcomes, proved, predicted, engine)


def key_numbers(friction: str = "coulomb", *, u_max: float = 10.0, fast: bool = True) -> dict:
    """The proved and predicted steps [m] at the paper's gains: law (18) (G1 = 1,
    G2 = 1.414) and law (22) (G1 = 1, G2 = 4, G3 = 25, |u| <= ``u_max``) on ``friction``.

    Keys: pd_proved, pd_predicted, slip_proved (0 where nothing is proved), and the
    certificates pd_cert, slip_cert (None where nothing is proved)."""
    from mjtraction.case import Case

    out: dict = {}
    for key, spec in (
        ("pd", dict(controller="pd")),
        ("slip", dict(controller="slip", u_max=u_max)),
    ):
        case = Case.from_specs(friction=friction, **spec)
        search: dict[str, Any] = (
            {
                "slip_ranges": default_slip_ranges(
                    case.plant, case.friction, case.controller, **FAST_SEARCH
                )
            }
            if fast
            else {}
        )
        cert = prove_step(case.plant, case.friction, case.controller, **search)
        out[f"{key}_cert"] = cert
        out[f"{key}_proved"] = 0.0 if cert is None else cert.x_r_max
        if key == "pd":
            out["pd_predicted"] = predicted_step(case)
    return out
