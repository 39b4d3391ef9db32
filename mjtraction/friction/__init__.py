"""Friction models of section 2 of the paper (see :mod:`mjtraction.friction.models`).

- :mod:`.base`: :class:`FrictionModel`, the base class (and how to write a model),
  the discrete stick correction;
- :mod:`.kernels`: the built-in models' equations, one scalar kernel each;
- :mod:`.models`: the built-in models, one small frozen class each (the slip-ratio tyre
  curves, Pacejka's and Burckhardt's, in :mod:`.tyres`);
- :mod:`.surfaces`: named road surfaces from published coefficient tables.
"""

from mjtraction.friction.base import FrictionModel, exp_step, stick_correction
from mjtraction.friction.models import (
    FRICTION_MODELS,
    Adhesion,
    Burckhardt,
    Coulomb,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    LuGreServo,
    LuGreTyre,
    ResetIntegrator,
    SoftCoulomb,
)
from mjtraction.friction.surfaces import SURFACES, Surface, surface

__all__ = [
    "FRICTION_MODELS",
    "SURFACES",
    "Adhesion",
    "Burckhardt",
    "Coulomb",
    "FrictionModel",
    "FriedlandHysteresis",
    "Hysteresis",
    "LuGre",
    "LuGreServo",
    "LuGreTyre",
    "ResetIntegrator",
    "SoftCoulomb",
    "Surface",
    "exp_step",
    "stick_correction",
    "surface",
]
