"""Friction models of section 2 of the paper (see :mod:`mjtraction.friction.models`).

- :mod:`.base`: :class:`FrictionModel`, the base class (and how to write a model),
  the discrete stick correction;
- :mod:`.kernels`: the built-in models' equations, one scalar kernel each;
- :mod:`.models`: the built-in models, one small frozen class each.
"""

from .base import FrictionModel, exp_step, stick_correction
from .models import (
    FRICTION_MODELS,
    Adhesion,
    Coulomb,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    LuGreServo,
    ResetIntegrator,
    SoftCoulomb,
)

__all__ = [
    "FRICTION_MODELS",
    "Adhesion",
    "Coulomb",
    "FrictionModel",
    "FriedlandHysteresis",
    "Hysteresis",
    "LuGre",
    "LuGreServo",
    "ResetIntegrator",
    "SoftCoulomb",
    "exp_step",
    "stick_correction",
]
