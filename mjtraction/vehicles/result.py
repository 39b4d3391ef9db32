"""What a four-wheel run returns: the package's Trajectory plus the per-axle and per-wheel
columns only a four-wheel cart has."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Trajectory
from mjtraction.vehicles.params import WHEELS

__all__ = ["Cart4Result"]


@dataclass(frozen=True)
class Cart4Result:
    """A four-wheel run sampled every ``case.output_dt``; arrays are read-only.

    trajectory: the package's columns (x [m] and v [m/s] of the vehicle's centre of mass,
        v_s the mean slip of the driven wheels [m/s], u = r τ / J [m/s²] with τ the total
        drive torque and J the drive inertia, f the total traction over m [m/s²])
    n_front, n_rear: normal force on the front and rear axle [N]
    slip: each wheel's slip velocity [m/s], keys fl, fr, rl, rr
    yaw: heading angle [rad] (counterclockwise seen from above: toward +y, the left)
    """

    trajectory: Trajectory
    n_front: NDArray
    n_rear: NDArray
    slip: dict[str, NDArray]
    yaw: NDArray

    def __post_init__(self) -> None:
        n = len(self.trajectory.t)
        if set(self.slip) != set(WHEELS):
            raise ValueError(f"slip needs the wheels {', '.join(WHEELS)}, got {sorted(self.slip)}")
        arrays = {"n_front": self.n_front, "n_rear": self.n_rear, "yaw": self.yaw}
        arrays.update({f"slip_{w}": self.slip[w] for w in WHEELS})
        frozen = {}
        for name, a in arrays.items():
            a = np.array(a, dtype=float)
            if a.shape != (n,):
                raise ValueError(f"column {name} has shape {a.shape}, expected ({n},)")
            a.flags.writeable = False
            frozen[name] = a
        for name in ("n_front", "n_rear", "yaw"):
            object.__setattr__(self, name, frozen[name])
        object.__setattr__(self, "slip", {w: frozen[f"slip_{w}"] for w in WHEELS})

    def columns(self) -> dict[str, NDArray]:
        """The trajectory's columns, then n_front, n_rear, slip_fl ... slip_rr, yaw."""
        out = dict(self.trajectory.columns())
        out.update(n_front=self.n_front, n_rear=self.n_rear)
        out.update({f"slip_{w}": self.slip[w] for w in WHEELS})
        out["yaw"] = self.yaw
        return out
