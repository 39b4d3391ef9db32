"""Deprecated alias of mjtraction.laws."""

import warnings

from .laws import *  # noqa: F403
from .laws import CONTROLLERS, Controller, PDController, SlipController  # noqa: F401

warnings.warn(
    "mjtraction.control is deprecated: use mjtraction.laws", DeprecationWarning, stacklevel=2
)
