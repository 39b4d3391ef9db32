"""One case, either engine, one frozen trajectory: the public simulation API.

>>> from mjtraction import Case, simulate
>>> traj = simulate(Case.from_specs(controller="slip", x_r=50.0, u_max=10.0, duration=40.0))
>>> traj.x[-1]  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .atomic import atomic_path
from .control import Controller, PDController
from .friction import Coulomb, FrictionModel
from .observer import SlipObserver
from .params import PlantParams, check_finite, check_positive
from .plant import ClosedLoop, SimulationError
from .spec import make_controller, make_friction, make_observer

__all__ = ["ENGINES", "Case", "SimulationError", "Trajectory", "simulate"]

ENGINES = ("analytic", "mujoco")
MAX_SAMPLES = 10_000_000


@dataclass(frozen=True)
class Case:
    """Everything that defines one closed-loop run.

    plant: normalized plant (c, g·μmax)
    friction: the plant's friction model (its level is the true g·μmax·scale); None (the
        default) is Coulomb friction at the plant's g·μmax
    controller: eq. (18) or (22), optionally saturated
    observer: slip observer (24)-(25); when set, the controller uses v̂_s
    x_r: step command [m]
    duration: simulated time [s]
    dt: output sampling interval [s] (the analytic solver steps adaptively; MuJoCo uses it
        as the physics time step)
    """

    plant: PlantParams = field(default_factory=PlantParams)
    friction: FrictionModel | None = None
    controller: Controller = field(default_factory=PDController)
    observer: SlipObserver | None = None
    x_r: float = 1.0
    duration: float = 30.0
    dt: float = 0.01

    def __post_init__(self) -> None:
        if self.friction is None and isinstance(self.plant, PlantParams):
            object.__setattr__(self, "friction", Coulomb(level=self.plant.g_mu_max))
        for name, typ in (
            ("plant", PlantParams),
            ("friction", FrictionModel),
            ("controller", Controller),
        ):
            if not isinstance(getattr(self, name), typ):
                raise ValueError(f"{name} must be a {typ.__name__}, got {getattr(self, name)!r}")
        if self.observer is not None and not isinstance(self.observer, SlipObserver):
            raise ValueError(f"observer must be a SlipObserver or None, got {self.observer!r}")
        object.__setattr__(self, "x_r", check_finite("x_r (step command)", self.x_r))
        object.__setattr__(self, "duration", check_positive("duration", self.duration))
        object.__setattr__(self, "dt", check_positive("dt", self.dt))
        if self.dt > self.duration:
            raise ValueError(f"dt ({self.dt:g} s) must not exceed duration ({self.duration:g} s)")
        if self.duration / self.dt > MAX_SAMPLES:
            raise ValueError(
                f"duration/dt = {self.duration / self.dt:.3g} samples is more than "
                f"{MAX_SAMPLES:.0e}; raise dt or shorten duration"
            )

    @classmethod
    def from_specs(
        cls,
        *,
        c: float = 1.0,
        g_mu_max: float = 1.0,
        friction: str | FrictionModel = "coulomb",
        controller: str | Controller = "pd",
        observer: str | SlipObserver | None = None,
        u_max: float | None = None,
        x_r: float = 1.0,
        duration: float = 30.0,
        dt: float = 0.01,
    ) -> Case:
        """A case from the CLI's SPEC strings (see :mod:`mjtraction.spec`)."""
        plant = PlantParams(c=c, g_mu_max=g_mu_max)
        return cls(
            plant=plant,
            friction=make_friction(friction, plant.g_mu_max),
            controller=make_controller(controller, u_max),
            observer=make_observer(observer, plant),
            x_r=x_r,
            duration=duration,
            dt=dt,
        )

    def replace(self, **changes: Any) -> Case:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @property
    def t(self) -> NDArray:
        """Output sample times [s]."""
        n = math.floor(self.duration / self.dt + 1e-9)
        return np.arange(n + 1) * self.dt

    def closed_loop(self) -> ClosedLoop:
        return ClosedLoop(self.plant, self.friction, self.controller, self.observer, self.x_r)


COLUMNS = ("t", "x", "v", "v_s", "u", "f", "v_s_hat")


@dataclass(frozen=True)
class Trajectory:
    """Sampled closed-loop signals; arrays are read-only.

    t [s], x [m], v [m/s], v_s slip velocity [m/s], u drive r τ/J [m/s²],
    f traction per unit mass g·μ [m/s²] (× m for newtons), v_s_hat observer's estimate
    [m/s] (None without an observer).
    """

    t: NDArray
    x: NDArray
    v: NDArray
    v_s: NDArray
    u: NDArray
    f: NDArray
    v_s_hat: NDArray | None
    case: Case
    engine: str = "analytic"

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in COLUMNS:
            a = getattr(self, name)
            if a is None:
                continue
            a = np.array(a, dtype=float)
            if a.shape != (n,):
                raise ValueError(f"trajectory column {name} has shape {a.shape}, expected ({n},)")
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    def columns(self) -> dict[str, NDArray]:
        """The output columns in file order (v_s_hat only with an observer)."""
        return {k: getattr(self, k) for k in COLUMNS if getattr(self, k) is not None}

    def save(self, path: str | os.PathLike) -> Path:
        """Write CSV (header row) or NPZ, whole or not at all.

        Refuses a trajectory with NaN or inf: a file of garbage is worse than none.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".csv", ".npz"):
            raise ValueError(f"output file must end in .csv or .npz, got {path.name!r}")
        cols = self.columns()
        bad = [k for k, a in cols.items() if not np.all(np.isfinite(a))]
        if bad:
            raise SimulationError(f"refusing to write non-finite columns: {', '.join(bad)}")
        with atomic_path(path) as tmp:
            if suffix == ".csv":
                data = np.column_stack(list(cols.values()))
                np.savetxt(
                    tmp, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g"
                )
            else:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **cols)
        return path

    @classmethod
    def load_columns(cls, path: str | os.PathLike) -> dict[str, NDArray]:
        """Read back the columns written by :meth:`save`."""
        path = Path(path)
        if path.suffix.lower() == ".npz":
            with np.load(path) as z:
                return {k: z[k] for k in z.files}
        data = np.genfromtxt(path, delimiter=",", names=True)
        return {k: np.asarray(data[k]) for k in data.dtype.names}


def _simulate_analytic(case: Case, **options: Any) -> Trajectory:
    loop = case.closed_loop()
    t = case.t
    y = loop.integrate(t, **options)
    s = loop.signals(y)
    return Trajectory(
        t=t,
        x=y[0],
        v=y[1],
        v_s=y[2],
        u=s["u"],
        f=s["f"],
        v_s_hat=s["v_s_hat"],
        case=case,
        engine="analytic",
    )


def simulate(case: Case, engine: str = "analytic", **options: Any) -> Trajectory:
    """Run ``case`` on ``engine`` ('analytic' or 'mujoco') and return its trajectory.

    options go to the engine: for 'analytic', solve_ivp's method, rtol, atol, max_step;
    for 'mujoco', see :func:`mjtraction.mjsim.simulate_mujoco`.
    """
    if not isinstance(case, Case):
        raise TypeError(f"case must be a Case, got {type(case).__name__}")
    if engine == "analytic":
        return _simulate_analytic(case, **options)
    if engine == "mujoco":
        from .mjsim import simulate_mujoco

        return simulate_mujoco(case, **options)
    raise ValueError(f"unknown engine {engine!r}; allowed: {', '.join(ENGINES)}")
