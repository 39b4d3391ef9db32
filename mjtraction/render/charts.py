"""Strip charts beside the 3-D view: x against x_r, v_s (and v̂_s), u, the current time marked.

Drawn with matplotlib twice, once per video, not once per frame: an image of the axes with
every trace drawn in full and one of the same axes with no trace. Frame k shows the first
image left of the cursor column (the traces up to time t_k) and the second right of it, then
a cursor line and a dot on each trace at t_k, all numpy copies of pixel blocks. Time is the
shared horizontal axis of the three panels, so one column maps to one time in all of them.
scripts/bench_video.py measures this against redrawing the figure for every frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Trajectory

__all__ = ["ChartLimits", "StripCharts", "chart_limits", "u_limit"]

CURSOR = np.array([40, 40, 40], dtype=np.uint8)
# Trace colours (matplotlib's tab10): drawn as lines by matplotlib, as dots per frame here.
COLOURS = {"x": "#1f77b4", "v_s": "#d62728", "v_s_hat": "#ff7f0e", "u": "#2ca02c"}


def u_limit(traj: Trajectory) -> float | None:
    """The case's torque limit |u| <= u_max [m/s²], None when unlimited."""
    return getattr(traj.case.controller, "u_max", None)


@dataclass(frozen=True)
class ChartLimits:
    """The charts' axis ranges: t [s] and one (low, high) per panel ('x', 'v_s', 'u')."""

    t: tuple[float, float]
    y: dict[str, tuple[float, float]]


def _span(values: Sequence[NDArray | float]) -> tuple[float, float]:
    finite = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values])
    finite = finite[np.isfinite(finite)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    pad = 0.08 * (hi - lo) if hi > lo else max(1.0, abs(hi))
    return lo - pad, hi + pad


def chart_limits(trajs: Sequence[Trajectory]) -> ChartLimits:
    """Axis ranges that hold every trajectory given (one range for the cases compared)."""
    xs: list[NDArray | float] = []
    vs: list[NDArray | float] = []
    us: list[NDArray | float] = []
    for tr in trajs:
        xs += [tr.x, tr.case.x_r, 0.0]
        vs += [tr.v_s, 0.0]
        if tr.v_s_hat is not None:
            vs.append(tr.v_s_hat)
        lim = u_limit(tr)
        us += [tr.u, 0.0]
        if lim is not None:
            us += [-lim, lim]
    t0 = min(float(tr.t[0]) for tr in trajs)
    t1 = max(float(tr.t[-1]) for tr in trajs)
    return ChartLimits(
        t=(t0, t1 if t1 > t0 else t0 + 1.0), y=dict(x=_span(xs), v_s=_span(vs), u=_span(us))
    )


def _lines(traj: Trajectory) -> dict[str, list[tuple[str, NDArray, dict]]]:
    """Per panel: (key, values, matplotlib style) of each trace."""
    vs = [("v_s", traj.v_s, dict(color=COLOURS["v_s"], label="v_s"))]
    if traj.v_s_hat is not None:
        vs.append(("v_s_hat", traj.v_s_hat, dict(color=COLOURS["v_s_hat"], ls="--", label="v̂_s")))
    return {
        "x": [("x", traj.x, dict(color=COLOURS["x"], label="x"))],
        "v_s": vs,
        "u": [("u", traj.u, dict(color=COLOURS["u"], label="u"))],
    }


class StripCharts:
    """The charts of one trajectory, ``width`` × ``height`` px; :meth:`at` draws time t."""

    PANELS = (("x", "x [m]"), ("v_s", "v_s [m/s]"), ("u", "u [m/s²]"))

    def __init__(
        self, traj: Trajectory, width: int, height: int, limits: ChartLimits | None = None
    ) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.traj = traj
        self.width, self.height = width, height
        limits = limits or chart_limits([traj])
        dpi = 100
        fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
        canvas = FigureCanvasAgg(fig)
        size = float(np.clip(height / 48, 4.0, 9.0))  # font [pt]: readable, never crowding
        left = min(0.45, 4.2 * size / 72 * dpi / width)
        fig.subplots_adjust(
            left=left, right=0.97, top=0.97, bottom=2.6 * size / 72 * dpi / height, hspace=0.25
        )
        axes = fig.subplots(3, 1, sharex=True)
        lines = _lines(traj)
        self._traces = []  # (panel index, values) of each trace, for the dots
        drawn = []
        for i, (ax, (key, label)) in enumerate(zip(axes, self.PANELS, strict=True)):
            ax.set_xlim(*limits.t)
            ax.set_ylim(*limits.y[key])
            ax.set_ylabel(label, fontsize=size, labelpad=1)
            ax.tick_params(labelsize=size * 0.85, length=2, pad=1)
            ax.grid(True, lw=0.4, alpha=0.5)
            ax.axhline(0.0, color="0.6", lw=0.6)
            if key == "x":
                ax.axhline(traj.case.x_r, color="k", ls=":", lw=1.0, label="x_r")
            lim = u_limit(traj)
            if key == "u" and lim is not None:
                for s in (-lim, lim):
                    ax.axhline(s, color="k", ls=":", lw=0.8)
            for name, values, style in lines[key]:
                (ln,) = ax.plot(traj.t, values, lw=1.2, **style)
                drawn.append(ln)
                self._traces.append((i, name, np.asarray(values, dtype=float)))
            if len(ax.get_legend_handles_labels()[0]) > 1:
                ax.legend(
                    loc="upper right",
                    fontsize=size * 0.8,
                    frameon=True,
                    borderpad=0.2,
                    handlelength=1.5,
                    labelspacing=0.2,
                )
        axes[-1].set_xlabel("t [s]", fontsize=size, labelpad=1)

        canvas.draw()
        self.full = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        for ln in drawn:
            ln.set_visible(False)
        canvas.draw()
        self.empty = np.asarray(canvas.buffer_rgba())[..., :3].copy()

        # Pixel geometry: each panel's box (rows r0:r1, columns c0:c1) and the linear maps
        # t -> column and y -> row (display y counts up from the bottom; rows count down).
        self._boxes, self._rows = [], []
        for ax in axes:
            bb = ax.get_window_extent()
            c0, c1 = int(np.ceil(bb.x0)), int(np.floor(bb.x1))
            r0, r1 = int(np.ceil(height - bb.y1)), int(np.floor(height - bb.y0))
            self._boxes.append((r0, r1, c0, c1))
            (xa, ya), (xb, yb) = ax.transData.transform([(limits.t[0], 0.0), (limits.t[1], 1.0)])
            self._rows.append((height - ya, -(yb - ya)))  # row = a + b y
        self._col = (xa, (xb - xa) / (limits.t[1] - limits.t[0]), limits.t[0])
        # Legends (inside a panel) are drawn in both images: keep them whole, never wiped.
        self._legends = []
        for ax in axes:
            leg = ax.get_legend()
            if leg is not None:
                bb = leg.get_window_extent()
                self._legends.append(
                    (
                        int(height - bb.y1) - 1,
                        int(height - bb.y0) + 2,
                        int(bb.x0) - 1,
                        int(bb.x1) + 2,
                    )
                )
        self.dot = max(1, round(size / 3))

    def column(self, t: float) -> float:
        """The pixel column of time t [s] (fractional)."""
        a, b, t0 = self._col
        return a + b * (t - t0)

    def row(self, panel: int, y: float) -> float:
        """The pixel row of value y in panel 0, 1 or 2 (fractional)."""
        a, b = self._rows[panel]
        return a + b * y

    def at(self, t: float) -> NDArray:
        """The charts at time t [s]: traces up to t, a cursor at t, a dot on each trace."""
        img = self.empty.copy()
        col = self.column(t)
        cut = round(col)
        for r0, r1, c0, c1 in self._boxes:
            k = min(max(cut, c0), c1)
            img[r0:r1, c0:k] = self.full[r0:r1, c0:k]
        for r0, r1, c0, c1 in self._legends:  # the legend as drawn, over no trace
            img[r0:r1, c0:c1] = self.empty[r0:r1, c0:c1]
        for r0, r1, c0, c1 in self._boxes:
            if c0 <= cut < c1:
                img[r0:r1, max(c0, cut - 1) : cut + 1] = CURSOR
        d = self.dot
        for panel, name, values in self._traces:
            y = float(np.interp(t, self.traj.t, values))
            r0, r1, c0, c1 = self._boxes[panel]
            row = round(self.row(panel, y))
            if r0 <= row < r1 and c0 <= cut < c1:
                rgb = np.array([int(COLOURS[name][i : i + 2], 16) for i in (1, 3, 5)], np.uint8)
                img[max(r0, row - d) : min(r1, row + d + 1), max(c0, cut - d) : cut + d + 1] = rgb
        return img
