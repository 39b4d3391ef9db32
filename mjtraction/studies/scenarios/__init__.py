"""Named scenarios: the roads and manoeuvres a traction engineer tests on, as data.

Each scenario is a TOML file in this package: a description, its ``kind`` (``accelerate``:
from rest, the headline is the time to ``distance`` [m]; ``brake``: from v0, the headline is
the stopping distance against the ideal v0²/(2·g μ_peak)), a default controller SPEC, and a
``[case]`` table of :meth:`mjtraction.Case.from_specs` arguments. ``mjtraction scenario
list`` and ``mjtraction scenario run NAME`` are the CLI; :func:`run` and :func:`metrics` the
Python API. Anyone's scenario (a :class:`Scenario`, a TOML file of the same form, or a function
returning either) enters :data:`SCENARIOS` by ``@register_scenario`` or an entry point in
group ``mjtraction.scenarios`` (:mod:`mjtraction.registry`); :func:`names` and :func:`load`,
and so the CLI and the benchmark, find it. The metrics are computed from the trajectory alone:

- ``distance`` [m] travelled, ``duration`` [s];
- accelerate: ``time_to`` [s], the first time x >= distance (NaN if never);
- brake: ``stop_distance`` [m] and ``stop_time`` [s] (the first sample with v <= 0.05 m/s),
  ``ideal`` [m] = v0²/(2 A) with A the road's best traction (the friction's peak at v0's
  road level), ``stop_ratio`` = stop_distance/ideal, ``longest_lock`` [s] (braking slip >
  0.95 above 2 m/s);
- ``peak_slip`` [m/s] max |v_s|; ``rms_slip_error`` [-] RMS of ρ − ρ* while |v| > 0.5 m/s
  (ρ* the dry adhesion peak, the sign of the manoeuvre's); ``utilisation`` [-] the mean of
  |traction| / available (the friction's peak × the road's level under the wheel) while
  moving; ``peak_jerk`` [m/s³] from the acceleration over 10 ms windows; ``effort`` [m/s²]
  the mean |u|.
"""

from __future__ import annotations

import math
import os
import tomllib
import types
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mjtraction.case import Case, Trajectory
from mjtraction.control.slipcontrol import DRY_PEAK
from mjtraction.registry import Registry

__all__ = ["KINDS", "SCENARIOS", "Scenario", "from_toml", "load", "metrics", "names", "run"]

KINDS = ("accelerate", "brake")


@dataclass(frozen=True)
class Scenario:
    """One scenario (see the module doc).

    name: its file's stem; description: one line; kind: 'accelerate' or 'brake'
    controller: the default controller SPEC; distance: accelerate's target [m]
    case: Case.from_specs keyword arguments
    vehicle: None (the paper's cart) or a ``cart4[:k=v]`` SPEC, run with
        ``vehicle_options`` (:class:`mjtraction.vehicles.Cart4`'s: contact, split, brake)
        on the MuJoCo engine only; its metrics add ``yaw`` [rad] and ``peak_yaw_rate``
        [rad/s]
    """

    name: str
    description: str
    kind: str
    controller: str
    distance: float = 50.0
    case: dict[str, Any] = field(default_factory=dict)
    vehicle: str | None = None
    vehicle_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(
                f"scenario {self.name}: kind must be one of {KINDS}, got {self.kind!r}"
            )

    def make_case(self, controller: str | None = None) -> Case:
        """The case with ``controller`` (a SPEC; default: the scenario's own)."""
        return Case.from_specs(x_r=0.0, controller=controller or self.controller, **self.case)


def from_toml(path: str | os.PathLike, name: str | None = None) -> Scenario:
    """The scenario in a TOML file of the packaged ones' form; name: default the file's stem."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"scenario file {str(path)!r} cannot be read: {e}") from None
    try:
        return Scenario(name=name or path.stem, **data)
    except TypeError as e:  # a key Scenario does not have, or one missing
        raise ValueError(f"scenario file {str(path)!r}: {e}") from None


def _packaged() -> dict[str, Scenario]:
    files = resources.files(__package__).iterdir()
    stems = sorted(p.name[: -len(".toml")] for p in files if p.name.endswith(".toml"))
    root = resources.files(__package__)
    return {
        n: Scenario(name=n, **tomllib.loads(root.joinpath(f"{n}.toml").read_text())) for n in stems
    }


def _check(label: str, obj: Any) -> Scenario:
    """A Scenario; a TOML path or a Python function of no arguments returning one is made
    one (only a ``def``: a ``module:Name`` naming a builtin such as os.abort is not called)."""
    if isinstance(obj, types.FunctionType):
        try:
            obj = obj()
        except (TypeError, ValueError) as e:
            raise ValueError(f"{label}: calling {obj!r} failed: {e}") from None
    if isinstance(obj, (str, os.PathLike)):
        obj = from_toml(obj)
    if not isinstance(obj, Scenario):
        raise ValueError(
            f"{label} is {obj!r}, not a Scenario (or a TOML path, or a function returning one)"
        )
    return obj


SCENARIOS: Registry[Scenario] = Registry("scenarios", "scenario", _packaged(), _check)
"""The scenarios by name: the packaged TOML files and plug-ins (:mod:`mjtraction.registry`)."""


def names() -> list[str]:
    """The scenarios: the packaged ones, sorted, then the registered and installed ones."""
    return list(SCENARIOS)


def load(name: str) -> Scenario:
    """The scenario called ``name`` (a ValueError listing the names if there is none)."""
    return SCENARIOS.lookup(name)


def metrics(scenario: Scenario, traj: Trajectory) -> dict[str, float]:
    """The scenario's metrics of one run (see the module doc)."""
    case = traj.case
    t, x, v, vs, u, f = traj.t, traj.x, traj.v, traj.v_s, traj.u, traj.f
    out: dict[str, float] = {"distance": float(x[-1] - x[0]), "duration": float(t[-1])}
    moving = np.abs(v) > 0.5
    sign = 1.0 if scenario.kind == "accelerate" else -1.0
    rho = vs / np.maximum(np.abs(v), 0.5)
    err = rho[moving] - sign * DRY_PEAK
    out["rms_slip_error"] = float(np.sqrt(np.mean(err**2))) if err.size else math.nan
    out["peak_slip"] = float(np.max(np.abs(vs)))
    available = case.friction.peak * np.asarray(case.road.level_scale(x))
    out["utilisation"] = (
        float(np.mean(np.abs(f[moving]) / available[moving])) if moving.any() else math.nan
    )
    w = max(1, round(0.01 / case.output_dt))
    vv = v[::w]
    acc = np.diff(vv) / (w * case.output_dt)
    out["peak_jerk"] = (
        float(np.max(np.abs(np.diff(acc))) / (w * case.output_dt)) if acc.size > 1 else math.nan
    )
    out["effort"] = float(np.mean(np.abs(u)))
    if scenario.kind == "accelerate":
        reached = x >= scenario.distance
        out["time_to"] = float(t[np.argmax(reached)]) if reached.any() else math.nan
    else:
        stopped = v <= 0.05
        i = int(np.argmax(stopped)) if stopped.any() else None
        out["stop_distance"] = float(x[i] - x[0]) if i is not None else math.nan
        out["stop_time"] = float(t[i]) if i is not None else math.nan
        best = case.friction.peak * float(case.road.level_scale(0.0))
        out["ideal"] = case.v0**2 / (2.0 * best)
        out["stop_ratio"] = out["stop_distance"] / out["ideal"]
        lam = -vs / np.maximum(np.abs(v), 0.1)
        locked = (lam > 0.95) & (v > 2.0)
        longest = run_ = 0
        for flag in locked:
            run_ = run_ + 1 if flag else 0
            longest = max(longest, run_)
        out["longest_lock"] = longest * case.output_dt
    return out


def run(
    name: str | Scenario, controller: str | None = None, engine: str = "analytic", **options: Any
) -> tuple[Trajectory, dict[str, float]]:
    """Run a scenario with ``controller`` (default: its own) on ``engine``: the trajectory
    and its metrics."""
    from mjtraction.engines import simulate

    sc = name if isinstance(name, Scenario) else load(name)
    case = sc.make_case(controller)
    if sc.vehicle is None:
        traj = simulate(case, engine, **options)
        return traj, metrics(sc, traj)
    if engine != "mujoco":
        raise ValueError(f"scenario {sc.name} runs the four-wheel cart on the mujoco engine only")
    from mjtraction.vehicles import parse_vehicle, simulate_cart4

    opts = dict(sc.vehicle_options)
    if "split" in opts:
        opts["split"] = tuple(opts["split"])
    res = simulate_cart4(case, parse_vehicle(sc.vehicle), v0=case.v0, **opts, **options)
    out = metrics(sc, res.trajectory)
    yaw = np.asarray(res.yaw)
    out["yaw"] = float(yaw[-1])
    out["peak_yaw_rate"] = float(np.max(np.abs(np.diff(yaw))) / case.output_dt)
    return res.trajectory, out
