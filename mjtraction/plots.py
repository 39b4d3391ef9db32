"""Plots of trajectories: what a control engineer reads to judge a step response.

Functions take plain data (Trajectory objects), accept ``ax=``/``axes=``, return the figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = ["plot_trajectory"]

PANELS = ("x", "v", "v_s", "u", "f")
LABELS = {
    "x": "position x [m]",
    "v": "velocity v [m/s]",
    "v_s": "slip velocity v_s [m/s]",
    "u": "drive u = rτ/J [m/s²]",
    "f": "traction g·μ [m/s²]",
}


def plot_trajectory(
    traj,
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
        fig = axes[0].figure
    if len(axes) != len(PANELS):
        raise ValueError(f"axes must hold {len(PANELS)} axes ({', '.join(PANELS)})")
    label = label or traj.engine
    for ax, key in zip(axes, PANELS, strict=True):
        ax.plot(traj.t, getattr(traj, key), style, label=label, lw=1.2)
        ax.set_ylabel(LABELS[key], fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].axhline(traj.case.x_r, color="k", ls=":", lw=1, label="command x_r")
    if traj.v_s_hat is not None:
        axes[2].plot(traj.t, traj.v_s_hat, "--", lw=1, label=f"{label} estimate v̂_s")
    for ax in axes[:3]:
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time t [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
