"""Deprecated alias of mjtraction.engines.cart."""

import warnings

from .engines.cart import Cart, simulate_mujoco  # noqa: F401
from .engines.cartmodel import NativeContact, build_model, physical_params  # noqa: F401

warnings.warn(
    "mjtraction.mjsim is deprecated: use mjtraction.engines.cart", DeprecationWarning, stacklevel=2
)


class CartSim(Cart):
    """The old name of :class:`~mjtraction.engines.cart.Cart`, with its old time step rule
    (case.dt was the physics step) and its control_dt argument."""

    def __init__(self, case, *, control_dt=None, **options):
        if control_dt is not None:
            case = case.replace(control_dt=control_dt)
        options.setdefault("physics_dt", case.output_dt)
        super().__init__(case, **options)
