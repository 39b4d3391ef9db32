"""Deprecated alias of mjtraction.engines.cart_batch."""

import warnings

from .engines.cart_batch import simulate_batch_mujoco  # noqa: F401

warnings.warn(
    "mjtraction.batch_mujoco is deprecated: use mjtraction.engines.cart_batch",
    DeprecationWarning,
    stacklevel=2,
)
