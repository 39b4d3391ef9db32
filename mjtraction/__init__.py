"""mjtraction: traction control of a friction-driven cart, after Friedland's
*Aspects of Traction Control*, in a reduced analytic model (SciPy) and in MuJoCo."""

from .control import PDController, SlipController
from .friction import (
    Adhesion,
    Coulomb,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    ResetIntegrator,
    SoftCoulomb,
)
from .observer import SlipObserver
from .params import PhysicalParams, PlantParams
from .plant import SimulationError
from .sim import Case, Trajectory, simulate

__version__ = "0.1.0"

__all__ = [
    "Adhesion",
    "Case",
    "Coulomb",
    "FriedlandHysteresis",
    "Hysteresis",
    "LuGre",
    "PDController",
    "PhysicalParams",
    "PlantParams",
    "ResetIntegrator",
    "SimulationError",
    "SlipController",
    "SlipObserver",
    "SoftCoulomb",
    "Trajectory",
    "simulate",
]
