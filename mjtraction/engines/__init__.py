"""The engines behind one interface: a registry of engines with their defaults.

>>> from mjtraction.engines import ENGINES, simulate, simulate_batch
>>> sorted(ENGINES)
['analytic', 'mujoco']

Every engine runs the one closed loop of :mod:`mjtraction.closedloop`:

- ``analytic``: the reduced model (15)-(17); per case with SciPy
  (:mod:`.analytic`), batched with a fixed-step Rosenbrock method (:mod:`.analytic_batch`).
- ``mujoco``: the MJCF cart; per case a step-level :class:`~.cart.Cart` with the passive
  callback (:mod:`.cart`), batched in ``mujoco.batch`` with ``qfrc_applied``
  (:mod:`.cart_batch`).

Times: ``case.output_dt`` is the output sampling interval on every engine; the analytic
solver steps adaptively (``max_step``), MuJoCo steps ``physics_dt`` (an engine option).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mjtraction.case import Case, Trajectory
from mjtraction.engines.batching import BatchResult
from mjtraction.registry import Registry

__all__ = ["ENGINES", "Engine", "check_options", "simulate", "simulate_batch"]


@dataclass(frozen=True)
class Engine:
    """One engine: its per-case and batched entry points and their options.

    output_dt: the output interval [s] the CLI uses by default on this engine
    options, batch_options: the keyword options each entry point accepts
    """

    name: str
    description: str
    output_dt: float
    options: tuple[str, ...]
    batch_options: tuple[str, ...]
    run: Callable[..., Trajectory]
    run_batch: Callable[..., BatchResult]


def _analytic(case: Case, **options: Any) -> Trajectory:
    from mjtraction.engines.analytic import simulate_analytic

    return simulate_analytic(case, **options)


def _analytic_batch(cases: Sequence[Case], **options: Any) -> BatchResult:
    from mjtraction.engines.analytic_batch import simulate_batch as run

    return run(cases, **options)


def _mujoco(case: Case, **options: Any) -> Trajectory:
    from mjtraction.engines.cart import simulate_mujoco

    return simulate_mujoco(case, **options)


def _mujoco_batch(cases: Sequence[Case], **options: Any) -> BatchResult:
    from mjtraction.engines.cart_batch import simulate_batch_mujoco

    return simulate_batch_mujoco(cases, **options)


def _check_engine(label: str, obj: Any) -> Engine:
    if not isinstance(obj, Engine):
        raise ValueError(f"{label} is {obj!r}, not an mjtraction.engines.Engine")
    return obj


ENGINES: Registry[Engine] = Registry(
    "engines",
    "engine",
    {
        e.name: e
        for e in (
            Engine(
                "analytic",
                "the reduced model (15)-(17), SciPy per case, Rosenbrock batches",
                0.01,
                ("method", "rtol", "atol", "max_step", "compiled"),
                ("max_step", "bound", "compiled"),
                _analytic,
                _analytic_batch,
            ),
            Engine(
                "mujoco",
                "the MJCF cart in MuJoCo, passive callback per case, mujoco.batch batches",
                0.001,
                (
                    "contact",
                    "physics_dt",
                    "physical",
                    "integrator",
                    "native",
                    "control_dt",
                    "wheel_contacts",
                    "compiled",
                ),
                (
                    "nthread",
                    "physics_dt",
                    "integrator",
                    "bound",
                    "control_dt",
                    "wheel_contacts",
                    "compiled",
                    "rolling_tail",
                ),
                _mujoco,
                _mujoco_batch,
            ),
        )
    },
    _check_engine,
)
"""The engines by name: the built-ins and plug-ins (:mod:`mjtraction.registry`)."""


def _engine(name: str) -> Engine:
    return ENGINES.lookup(name)


def check_options(engine: str, options: Mapping[str, Any], *, batch: bool = False) -> Engine:
    """The engine named ``engine``, after refusing options its per-case (or, with
    ``batch``, batched) entry point does not take; a ValueError names them and the allowed."""
    e = _engine(engine)
    allowed = e.batch_options if batch else e.options
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        what = "simulate_batch" if batch else "simulate"
        raise ValueError(
            f"unknown option(s) {', '.join(unknown)} for the {e.name} engine's {what}; "
            f"allowed: {', '.join(allowed)}"
        )
    return e


def simulate(case: Case, engine: str = "analytic", **options: Any) -> Trajectory:
    """Run ``case`` on ``engine`` ('analytic' or 'mujoco') and return its trajectory.

    options go to the engine: for 'analytic', those of
    :func:`~.analytic.simulate_analytic` (solve_ivp's method, rtol, atol, max_step);
    for 'mujoco', those of :class:`mjtraction.engines.cart.Cart` (contact, physics_dt, ...).
    Both take ``compiled`` as :func:`simulate_batch` does: None (default) the compiled path
    where the case is eligible, True requires it (a ValueError names what is missing),
    False the Python path; the Trajectory's ``path`` and ``path_reason`` say which ran.
    """
    if not isinstance(case, Case):
        raise TypeError(f"case must be a Case, got {type(case).__name__}")
    traj = check_options(engine, options).run(case, **options)
    # the options go with the trajectory (its files carry them: Trajectory.metadata)
    return dataclasses.replace(traj, options=dict(options)) if options else traj


def simulate_batch(
    cases: Sequence[Case],
    engine: str = "analytic",
    *,
    metrics: Any = None,
    trajectories: bool = True,
    **options: Any,
) -> BatchResult:
    """Run many cases together on ``engine``: one lane per case (see each engine's module).

    metrics: a :class:`~.recording.StreamSpec` to compute outcome and step metrics as the
    run goes; trajectories: keep the full signals (False: metrics only).
    """
    e = check_options(engine, options, batch=True)
    return e.run_batch(cases, metrics=metrics, trajectories=trajectories, **options)
