"""Deprecated alias of mjtraction.engines.cart."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

from .engines.cart import Cart, simulate_mujoco  # noqa: F401
from .engines.cartmodel import NativeContact, build_model, physical_params  # noqa: F401

if TYPE_CHECKING:
    from .case import Case

warnings.warn(
    "mjtraction.mjsim is deprecated: use mjtraction.engines.cart", DeprecationWarning, stacklevel=2
)


class CartSim(Cart):
    """The old name of :class:`~mjtraction.engines.cart.Cart`, with its old time step rule
    (case.dt was the physics step) and its control_dt argument."""

    def __init__(self, case: Case, *, control_dt: float | None = None, **options: Any) -> None:
        if control_dt is not None:
            case = case.replace(control_dt=control_dt)
        options.setdefault("physics_dt", case.output_dt)
        super().__init__(case, **options)
