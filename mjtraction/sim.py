"""Deprecated alias of mjtraction.case / mjtraction.engines."""

import warnings

from .case import Case, Trajectory  # noqa: F401
from .engines import simulate  # noqa: F401
from .errors import SimulationError  # noqa: F401

warnings.warn(
    "mjtraction.sim is deprecated: use mjtraction.case / mjtraction.engines",
    DeprecationWarning,
    stacklevel=2,
)
