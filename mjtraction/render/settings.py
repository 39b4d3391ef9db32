"""What a video looks like (:class:`VideoSettings`) and when its frames are taken."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Trajectory

__all__ = ["VideoSettings", "frame_times", "qpos_track"]


@dataclass(frozen=True)
class VideoSettings:
    """How one case is drawn.

    width, height: the frame of one case [px] (even, for H.264): the 3-D view on the left,
        the strip charts on the right (``--compare`` puts two such frames side by side);
    fps: frames per second [1/s]; speed: simulated seconds per video second [-];
    slip_full: |v_s| at which the wheels are drawn fully red [m/s];
    distance: the ``track`` camera's distance from the cart's centre of mass [m] (None: the
        MJCF's own, 1.0 m, where a wheel is 30 % of the view's height);
    overlay: draw the t/x/v_s text line, the gate's arrow and the slip legend;
    charts: draw the strip charts of x and x_r, v_s (and v̂_s), u beside the view;
    chart_share: the charts' share of the width [-].
    """

    width: int = 960
    height: int = 432
    fps: int = 30
    speed: float = 1.0
    slip_full: float = 0.5
    distance: float | None = None
    overlay: bool = True
    charts: bool = True
    chart_share: float = 0.4

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 16 or v > 4096 or v % 2:
                raise ValueError(f"{name} must be an even integer in [16, 4096] pixels, got {v!r}")
        if not isinstance(self.fps, int) or not 1 <= self.fps <= 240:
            raise ValueError(f"fps must be an integer in [1, 240], got {self.fps!r}")
        for name in ("speed", "slip_full", "distance"):
            v = getattr(self, name)
            if name == "distance" and v is None:
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if not (isinstance(self.chart_share, int | float) and 0.1 <= self.chart_share <= 0.9):
            raise ValueError(f"chart_share must be in [0.1, 0.9], got {self.chart_share!r}")

    @property
    def chart_width(self) -> int:
        """Width of the strip charts [px], even; 0 without charts."""
        if not self.charts:
            return 0
        return max(2, 2 * round(self.width * self.chart_share / 2))

    @property
    def view_width(self) -> int:
        """Width of the 3-D view [px], even."""
        return self.width - self.chart_width


def frame_times(duration: float, fps: int, speed: float = 1.0) -> NDArray:
    """Simulated times [s] of the frames: one every speed/fps seconds, from 0 to duration."""
    n = math.floor(duration * fps / speed + 1e-9) + 1
    return np.arange(n) * (speed / fps)


def qpos_track(traj: Trajectory, r: float) -> tuple[NDArray, NDArray]:
    """(x [m], axle angle [rad]) at the trajectory's samples, for r the wheel radius [m].

    The angle integrates ω = (v + v_s)/r by the trapezoid rule from 0.
    """
    omega = (np.asarray(traj.v) + np.asarray(traj.v_s)) / r
    theta = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(traj.t))))
    return np.asarray(traj.x, dtype=float), theta
