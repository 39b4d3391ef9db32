"""Deprecated alias of mjtraction.engines.analytic_batch."""

import warnings

from .engines.analytic_batch import *  # noqa: F403
from .engines.analytic_batch import simulate_batch  # noqa: F401
from .engines.batching import BatchResult, check_batch, run_grouped  # noqa: F401

warnings.warn(
    "mjtraction.batch is deprecated: use mjtraction.engines.analytic_batch",
    DeprecationWarning,
    stacklevel=2,
)
