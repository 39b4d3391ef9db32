"""The task distribution of the suite's environments: what a reset draws, and how.

A :class:`Randomisation` gives a range (low, high) for each continuous quantity and a tuple of
surfaces to choose from; ``reset(seed=...)`` draws from it with the environment's own
``np_random`` (so one seed gives one episode, bit for bit), and ``reset(options=...)``
fixes any of the drawn quantities for that episode (``options={"surface": "snow",
"v0": 12.0}``). A range of equal ends is a fixed value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from mjtraction.friction.surfaces import SURFACES

__all__ = ["MASS_MAX", "PAPER", "Draw", "Randomisation"]

PAPER = "paper"  # the paper's Coulomb friction at g·μmax = 1 m/s² (not a library surface)
MASS_MAX = 10.0  # [kg] the cart's mass at which c = 1 + m r²/J reaches 1.01 (J of c = 1)


@dataclass(frozen=True)
class Draw:
    """One episode's task.

    target: the step command x_r [m] (tracking)
    v0: initial speed [m/s], rolling without slip
    surface: a name of :data:`mjtraction.friction.surfaces.SURFACES`, or ``paper``
    mass: the cart's mass m [kg] (the wheels' inertia J held: c = 1 + m r²/J moves)
    noise: standard deviation of the sensor noise, in the observation's scaled units [-]
    """

    target: float
    v0: float
    surface: str
    mass: float
    noise: float


def _range(name: str, lo_hi: Any, *, lo_min: float = -math.inf, hi_max: float = math.inf):
    try:
        lo, hi = (float(x) for x in lo_hi)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {lo_hi!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo_min <= lo <= hi <= hi_max):
        raise ValueError(
            f"{name} must be finite with {lo_min:g} <= low <= high <= {hi_max:g}, got {lo_hi!r}"
        )
    return lo, hi


def _surface(name: Any, what: str = "surface") -> str:
    if name != PAPER and name not in SURFACES:
        raise ValueError(f"{what} must be {PAPER!r} or one of {', '.join(SURFACES)}, got {name!r}")
    return str(name)


@dataclass(frozen=True)
class Randomisation:
    """Ranges a reset draws from, uniformly (see module doc).

    target: x_r range [m]; v0: initial-speed range [m/s] (>= 0); mass: range [kg] in
    (0, MASS_MAX]; noise: sensor-noise standard deviation range [-] (>= 0);
    surfaces: the surfaces to draw from, each equally likely
    """

    target: tuple[float, float] = (5.0, 5.0)
    v0: tuple[float, float] = (0.0, 0.0)
    mass: tuple[float, float] = (1.0, 1.0)
    noise: tuple[float, float] = (0.0, 0.0)
    surfaces: tuple[str, ...] = (PAPER,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", _range("target", self.target))
        object.__setattr__(self, "v0", _range("v0", self.v0, lo_min=0.0))
        mass = _range("mass", self.mass, lo_min=0.0, hi_max=MASS_MAX)
        if mass[0] <= 0:
            raise ValueError(f"mass must be > 0 [kg], got {self.mass!r}")
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "noise", _range("noise", self.noise, lo_min=0.0))
        if isinstance(self.surfaces, str) or not self.surfaces:
            raise ValueError(f"surfaces must be a non-empty tuple of names, got {self.surfaces!r}")
        object.__setattr__(self, "surfaces", tuple(_surface(s) for s in self.surfaces))

    def with_(self, **changes: Any) -> Randomisation:
        """A copy with some ranges changed (validated as at construction)."""
        return replace(self, **changes)

    def draw(self, rng: np.random.Generator, options: dict[str, Any] | None = None) -> Draw:
        """One episode's task from ``rng``; ``options`` fixes any of Draw's fields.

        Every quantity is drawn whether fixed or not, so an option changes that quantity
        alone and not the others' draws.
        """
        names = [f.name for f in fields(Draw)]
        options = dict(options or {})
        unknown = sorted(set(options) - set(names))
        if unknown:
            raise ValueError(f"reset options {unknown} unknown; allowed: {', '.join(names)}")
        got: dict[str, Any] = {}
        for name in ("target", "v0", "mass", "noise"):
            lo, hi = getattr(self, name)
            got[name] = float(rng.uniform(lo, hi))
        got["surface"] = self.surfaces[int(rng.integers(len(self.surfaces)))]
        for name, value in options.items():
            if name == "surface":
                got[name] = _surface(value, "options['surface']")
                continue
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"options[{name!r}] must be a number, got {value!r}") from None
            low = {"target": -math.inf, "v0": 0.0, "mass": 0.0, "noise": 0.0}[name]
            if not (math.isfinite(value) and value >= low) or (
                name == "mass" and not (0.0 < value <= MASS_MAX)
            ):
                allowed = f"in (0, {MASS_MAX:g}]" if name == "mass" else f">= {low:g}"
                raise ValueError(f"options[{name!r}] must be finite and {allowed}, got {value!r}")
            got[name] = value
        return Draw(**got)
