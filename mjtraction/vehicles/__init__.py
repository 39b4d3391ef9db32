"""Vehicles beyond the paper's one-axle cart: the four-wheel cart with load transfer.

- :class:`Cart4Params`: its parameters and the ``cart4:key=value`` SPEC;
- :func:`build_cart4`: its MjModel (models/scene4.xml through mujoco.MjSpec);
- :class:`Cart4` / :func:`simulate_cart4`: the MuJoCo cart stepped with the case's closed
  loop (native or injected friction);
- :func:`simulate_reduced4`: the analytic reduced model with quasi-static load transfer.

The paper's cart (mjtraction.engines.cart) stays the package's default vehicle.
"""

from mjtraction.vehicles.cart4 import Cart4, simulate_cart4
from mjtraction.vehicles.model import build_cart4
from mjtraction.vehicles.params import DIFFERENTIALS, DRIVES, VEHICLES, Cart4Params, parse_vehicle
from mjtraction.vehicles.reduced import simulate_reduced4
from mjtraction.vehicles.result import Cart4Result

__all__ = [
    "DIFFERENTIALS",
    "DRIVES",
    "VEHICLES",
    "Cart4",
    "Cart4Params",
    "Cart4Result",
    "build_cart4",
    "parse_vehicle",
    "simulate_cart4",
    "simulate_reduced4",
]
