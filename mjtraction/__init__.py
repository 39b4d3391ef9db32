"""mjtraction: traction control of a friction-driven cart, after Friedland's
*Aspects of Traction Control*, in a reduced analytic model (SciPy) and in MuJoCo."""

from mjtraction._version import version
from mjtraction.case import Case, Trajectory
from mjtraction.closedloop import ClosedLoop
from mjtraction.control.laws import (
    BrakeController,
    Controller,
    PDController,
    SlipController,
    TorqueController,
)
from mjtraction.control.observer import SlipObserver
from mjtraction.engines import ENGINES, simulate, simulate_batch
from mjtraction.engines.batching import BatchResult
from mjtraction.errors import Diverged, SimulationError
from mjtraction.files.caseio import load
from mjtraction.friction import (
    Adhesion,
    Coulomb,
    FrictionModel,
    FriedlandHysteresis,
    Hysteresis,
    LuGre,
    LuGreServo,
    ResetIntegrator,
    SoftCoulomb,
)
from mjtraction.params import PhysicalParams, PlantParams
from mjtraction.road import Road

__version__ = version()

__all__ = [
    "ENGINES",
    "Adhesion",
    "BatchResult",
    "BrakeController",
    "Case",
    "ClosedLoop",
    "Controller",
    "Coulomb",
    "Diverged",
    "FrictionModel",
    "FriedlandHysteresis",
    "Hysteresis",
    "LuGre",
    "LuGreServo",
    "PDController",
    "PhysicalParams",
    "PlantParams",
    "ResetIntegrator",
    "Road",
    "SimulationError",
    "SlipController",
    "SlipObserver",
    "SoftCoulomb",
    "TorqueController",
    "Trajectory",
    "load",
    "simulate",
    "simulate_batch",
]
