"""Plots of trajectories: what a control engineer reads to judge a step response.

Functions take plain data (Trajectory objects), accept ``ax=``/``axes=``, return the figure.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import matplotlib

# Headless by default (scripts, the CLI, workers) -- but not where a backend was chosen:
# MPLBACKEND, or a Jupyter kernel (ipykernel selects its inline backend, and switching to
# Agg would keep every figure out of the notebook).
if not os.environ.get("MPLBACKEND") and "ipykernel" not in sys.modules:
    matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from mjtraction.case import Trajectory

__all__ = ["plot_describing_function", "plot_near_critical", "plot_outcome_map", "plot_trajectory"]

PANELS = ("x", "v", "v_s", "u", "f")
ENGINE_STYLE = {"analytic": "-", "mujoco": "--"}  # line style per engine, in every figure
LABELS = {
    "x": "position x [m]",
    "v": "velocity v [m/s]",
    "v_s": "slip velocity v_s [m/s]",
    "u": "drive u = rτ/J [m/s²]",
    "f": "traction g·μ [m/s²]",
}


MIN_SPAN = {"x": 1e-3, "v": 1e-3, "v_s": 1e-3, "u": 1e-3, "f": 1e-3}
"""The smallest y-span of each panel [its units]: a signal flat to round-off (v_s while the
wheel sticks: 1e-16 m/s) is drawn flat, not autoscaled into what looks like chatter."""


def _keep_min_span(ax: Axes, span: float) -> None:
    """Widen the y-limits about their middle to at least ``span``, autoscaling left on
    (so a later overlay rescales, and this is applied again after it)."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.5 * span, mid + 0.5 * span, auto=True)


def _figure_of(ax: Axes) -> Figure:
    """The figure ``ax`` is drawn in (the root one when ``ax`` is in a subfigure)."""
    fig = ax.get_figure(root=True)
    if fig is None:
        raise ValueError("ax is not in a figure")
    return fig


def plot_trajectory(
    traj: Trajectory,
    axes: Sequence[Axes] | None = None,
    *,
    label: str | None = None,
    style: str = "-",
    title: str | None = None,
) -> Figure:
    """Five stacked panels: x against the command, v, v_s (and v̂_s), u, traction.

    Pass the ``axes`` of an earlier call to overlay another trajectory (e.g. the other
    engine); ``label`` names this one in the legend.
    """
    if axes is None:
        fig, axes = plt.subplots(len(PANELS), 1, sharex=True, figsize=(7, 9), layout="constrained")
    else:
        fig = _figure_of(axes[0])
    if len(axes) != len(PANELS):
        raise ValueError(f"axes must hold {len(PANELS)} axes ({', '.join(PANELS)})")
    label = label or traj.engine
    for ax, key in zip(axes, PANELS, strict=True):
        ax.plot(traj.t, getattr(traj, key), style, label=label, lw=1.2)
        ax.set_ylabel(LABELS[key], fontsize=8)
        ax.grid(True, alpha=0.3)
    if "command x_r" not in axes[0].get_legend_handles_labels()[1]:  # once per overlay
        axes[0].axhline(traj.case.x_r, color="k", ls=":", lw=1, label="command x_r")
    if traj.v_s_hat is not None:
        axes[2].plot(traj.t, traj.v_s_hat, "--", lw=1, label=f"{label} estimate v̂_s")
    for ax in axes[:3]:
        ax.legend(fontsize=7, loc="best")
    for ax, key in zip(axes, PANELS, strict=True):
        ax.relim()
        ax.autoscale_view()
        _keep_min_span(ax, MIN_SPAN[key])
    axes[-1].set_xlabel("time t [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


OUTCOME_COLORS = {
    "converged": "#2ca02c",
    "undecided": "#ffbf00",
    "diverged": "#d62728",
    "failed": "#7f7f7f",
}


def plot_describing_function(
    amplitude,
    gains: dict,
    n_star: float,
    a_star: dict | None = None,
    measured: dict | None = None,
    ax: Axes | None = None,
) -> Figure:
    """N(A) of each friction model against the stability boundary N* of eq. (20).

    amplitude: slip amplitudes A [m/s]; gains: {model name: N(A) [1/s]} (real parts);
    n_star: boundary G1/(c G2) [1/s]; a_star: {model: predicted A* [m/s]};
    measured: {label: simulated orbit slip amplitude [m/s]} drawn as vertical lines.
    Below the boundary (right of A*) the describing function predicts instability.
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    else:
        fig = _figure_of(ax)
    for name, n in gains.items():
        ax.loglog(amplitude, n, lw=1.5, label=f"N(A), {name}")
    ax.axhline(n_star, color="k", ls="--", lw=1, label=f"N* = G1/(c G2) = {n_star:.3g} 1/s")
    for name, a in (a_star or {}).items():
        ax.plot([a], [n_star], "o", ms=6, label=f"A* {name} = {a:.3g} m/s")
    styles = iter(("-.", ":", (0, (5, 2)), (0, (1, 3))))
    for label, a in (measured or {}).items():
        ax.axvline(a, color="0.3", ls=next(styles, "-."), lw=1, label=f"simulated orbit, {label}")
    ax.set_xlabel("slip amplitude A [m/s]")
    ax.set_ylabel("describing function N [1/s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("eq. (20): stable where N(A) > N*", fontsize=9)
    return fig


def plot_near_critical(
    near: dict,
    shadow: dict | None = None,
    omega: float | None = None,
    a_star: float | None = None,
    axes: Sequence[Axes] | None = None,
) -> Figure:
    """Runs either side of the critical step, and the orbit shadowed at it.

    near: {engine: (below, above)} trajectories (steps just under / over the critical
    step); shadow: {engine: trajectory at the critical step}; omega: eq. (21) Ω [rad/s];
    a_star: describing-function slip amplitude [m/s], drawn as ±A* on the slip panel.
    """
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, layout="constrained")
    else:
        fig = _figure_of(axes[0])
    for engine, (lo, hi) in near.items():
        st = ENGINE_STYLE.get(engine, "-.")
        axes[0].plot(
            lo.t,
            lo.x - lo.case.x_r,
            st,
            color="C0",
            lw=1,
            label=f"{engine}, step {lo.case.x_r:.4g}",
        )
        axes[0].plot(
            hi.t,
            hi.x - hi.case.x_r,
            st,
            color="C3",
            lw=1,
            label=f"{engine}, step {hi.case.x_r:.4g}",
        )
    axes[0].set_ylabel("error x − x_r [m]", fontsize=8)
    lim = max((abs(lo.case.x_r) for lo, _ in near.values()), default=1.0) * 2
    axes[0].set_ylim(-lim, lim)
    for engine, tr in (shadow or {}).items():
        axes[1].plot(
            tr.t,
            tr.v_s,
            ENGINE_STYLE.get(engine, "-."),
            lw=1,
            label=f"{engine}, step {tr.case.x_r:.5g}",
        )
    if a_star is not None:
        for sgn in (1, -1):
            axes[1].axhline(
                sgn * a_star,
                color="k",
                ls=":",
                lw=1,
                label="±A* (describing fn)" if sgn > 0 else None,
            )
    title = "slip velocity at the critical step"
    if omega is not None:
        title += f" (eq. 21: period 2π/Ω = {2 * 3.141592653589793 / omega:.3g} s)"
    axes[1].set_title(title, fontsize=8)
    axes[1].set_ylabel("slip velocity v_s [m/s]", fontsize=8)
    axes[1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    return fig


def plot_outcome_map(steps, scales, outcomes, ax: Axes | None = None, boundary=None) -> Figure:
    """Converge/diverge over step command [m] (x) × observer friction level [× true] (y).

    outcomes: array (len(scales), len(steps)) of 'converged'|'undecided'|'diverged'|'failed'.
    boundary: optional (len(scales),) bisected first failing step per level [m] (NaN: none),
    drawn as black diamonds. The dashed line is the true level: below it the observer
    underestimates the friction. Drawn by the package's one map figure,
    :func:`mjtraction.studies.sweep.plot_stability_map`.
    """
    import numpy as np
    import xarray as xr

    from mjtraction.studies.sweep.plots import plot_stability_map

    outcomes = np.asarray(outcomes)
    if outcomes.shape != (len(scales), len(steps)):
        raise ValueError(
            f"outcomes must have shape ({len(scales)}, {len(steps)}), got {outcomes.shape}"
        )
    ds = xr.Dataset(
        {"outcome": (("observer.scale", "x_r"), outcomes)},
        coords={"observer.scale": np.asarray(scales, float), "x_r": np.asarray(steps, float)},
    )
    fig = plot_stability_map(
        ds,
        x="x_r",
        y="observer.scale",
        ax=ax,
        log=("x_r",),
        reference={"observer.scale": 1.0},
        reference_label="true level",
        labels={
            "x_r": "step command x_r [m]",
            "observer.scale": "observer friction level [× true g·μmax]",
        },
        title="law (22) with the slip observer (dashed: true level)",
    )
    if boundary is not None and len(boundary) == len(scales):
        b = np.asarray(boundary, dtype=float)
        ok = np.isfinite(b)
        fig_ax = ax if ax is not None else fig.axes[0]
        fig_ax.plot(b[ok], np.asarray(scales, float)[ok], "kD", ms=4, label="boundary (bisected)")
        fig_ax.legend(loc="lower right", fontsize=7)
    return fig
