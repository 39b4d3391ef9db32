"""The batched analytic engine's ROS2 steps compiled by numba: same kernels, same arithmetic.

:func:`.analytic_batch.ros2_step` advances all lanes with NumPy: each of its 3-5
right-hand-side evaluations is a dozen whole-array operations, so at 1,000 lanes most of the
time is spent creating arrays. This module compiles the same step, lane by lane, into one
numba function that runs many steps of every live lane in registers, for the loops whose
pieces are all scalar kernels:

- friction: a built-in model (``FrictionModel._kernel_path``: its ``force_kernel`` and, with
  one state, ``dz_kernel``), at most one state;
- law: a memoryless built-in (``Controller.kernel``: eqs. (18), (22)), continuous in time,
  or any law when sampled (``control_dt``: the engine then holds u, sampled in Python);
- observer: none, or :class:`~mjtraction.control.observer.SlipObserver` with a kernel friction
  (eqs. (24)-(25): ``slip_estimate``, ``slip_rate``) when continuous (its w is a state);
- the paper's road, no brake, ideal sensors and actuator, no friction estimator.

Everything else (a friction model, law or observer written in Python by a user, a road, a
brake, devices) runs on the NumPy path, which is the definition (docs/engines.md).

The compiled step is :func:`.analytic_batch.ros2_step` and :meth:`ClosedLoop.rhs
<mjtraction.closedloop.ClosedLoop.rhs>` written out for one lane, operation for operation in
NumPy's order (the finite-difference Jacobian with δ = 1e-7·max(1, |y_j|), the closed-form
inverse of ``_inverse``, the sums of ``einsum`` from index 0 up), calling the kernels the
NumPy path calls as ufuncs; tests/test_analytic_compiled.py checks the two paths give
bit-identical results on every friction model × law × observer. Lanes are independent, so a
lane that has exited or run away is simply skipped (no compaction needed).

Compiling takes about 1-2 s per structure (friction kernels, law, observer, sampled or
not); the step is generated per structure from the template :mod:`.analytic_loop` and
cached on disk (:mod:`.codegen`), so a later process loads it (its first result about
0.4 s after its imports instead of 1.8 s: scripts/bench_sweep.py --only startup). Kernels
without an importable module file (``__main__``, a notebook, a closure) compile in-process
only. Within a process each structure is built once (a per-process table).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mjtraction.control.observer import SlipObserver
from mjtraction.engines import codegen
from mjtraction.scalar.jit import numba as register_model_helpers
from mjtraction.scalar.kernel import resistance_at

register_model_helpers()  # mjtraction.scalar.jit: before anything here compiles

__all__ = ["build", "key", "why_not"]

_lock = threading.Lock()
_steppers: dict[tuple, Callable[..., None]] = {}


def why_not(loop: Any) -> str | None:
    """Why the lane loop ``loop`` (a ClosedLoop of lane models) cannot run compiled."""
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    if loop.extended and loop.continuous:
        return "a road, grade, resistance or brake under a law in continuous time"
    road = loop.road
    if loop.extended and road.rolling > 0.0:
        return "rolling resistance (NumPy's tanh on lanes is not libm's to the last bit)"
    if loop.extended and not road.uniform and road.mu_scale_kernel() is None:
        return f"road profile {road.friction_profile.describe()} has no mu_scale_kernel"
    if loop.extended and fr.kernel_fields[:1] != ("level",):
        return f"friction {fr.name}'s level is not its first kernel parameter (a road scales it)"
    # sensors and an actuator act in the sample, which a sampled law takes in NumPy (the
    # stepper is handed the held u); they need a sampled law
    if loop.continuous and loop.devices:
        return "sensors or an actuator in continuous time"
    if loop.estimator is not None:
        return "the friction estimator (the batched engines refuse it)"
    if not fr._kernel_path():
        return f"friction {type(fr).__name__} is not defined by scalar kernels"
    if fr.n_states > 1 or (fr.n_states and fr.dz_kernel is None):
        return f"friction {fr.name} has more than one state"
    if loop.continuous:
        if ctrl.kernel() is None:
            return f"controller {type(ctrl).__name__} has no law kernel"
        if obs is not None and (
            obs.kernel() is None
            or type(obs).dw is not SlipObserver.dw
            or type(obs).w0 is not SlipObserver.w0
        ):
            return f"observer {type(obs).__name__} is not defined by its kernels"
    return None


def key(loop: Any) -> tuple:
    """What the compiled code depends on: the kernels and the branches (not parameters)."""
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    cont = loop.continuous
    road, ext = loop.road, bool(loop.extended)
    scaled = ext and not (road.uniform and road.flat)
    return (
        fr.force_kernel.py,
        fr.dz_kernel.py if fr.n_states else None,
        len(fr.kernel_fields),
        ctrl.kernel()[0] if cont else None,
        len(ctrl.kernel_fields) if cont else 0,
        ctrl.uses_slip if cont else False,
        obs.friction.force_kernel.py if cont and obs is not None else None,
        len(obs.friction.kernel_fields) if cont and obs is not None else 0,
        # the road and the brake (ClosedLoop.forces' extended branch)
        (ext, ext and bool(loop.braking), ext and road.resists, scaled, scaled and not road.flat),
        road.mu_scale_kernel()[0] if scaled else None,
    )


def _lanes(values, n: int) -> np.ndarray:
    """(n, len(values)) C-contiguous float array, lane i's parameters in row i."""
    if not values:
        return np.zeros((n, 1))  # one unused column: the stepper's tuples are never empty
    return np.ascontiguousarray(
        np.stack([np.broadcast_to(np.asarray(v, float), (n,)) for v in values], 1)
    )


def build(loop: Any, n: int) -> tuple[Callable[..., None], tuple]:
    """The compiled stepper for ``loop``'s structure and its per-lane constants.

    Returns (fn, args): ``fn(*args, y, alive, bad, u, h, m)`` advances every lane i with
    ``alive[i]`` by m ROS2 steps of size h [s] in place in y (n, n_y), u (n,) the held drive
    (ignored in continuous time); a lane whose state leaves ``bound`` or stops being finite
    keeps its last state, gets its stop code in ``bad[i]`` (int8: 1 past the bound, 2 NaN
    or inf; :func:`.recording.stop_codes`) and stops.
    """
    k = key(loop)
    with _lock:
        fn = _steppers.get(k)
        if fn is None:
            fn = _steppers[k] = _make(*k)
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    u_max = ctrl.u_max
    consts = _lanes(
        [loop.c, loop.x_r, math.inf if u_max is None else u_max]
        + ([obs.K1, obs.K2, obs.c] if k[6] is not None else []),
        n,
    )
    fp = _lanes(fr.params(), n)
    lp = _lanes(ctrl.kernel()[1] if k[3] is not None else (), n)
    op = _lanes(obs.friction.params() if k[6] is not None else (), n)
    road = loop.road
    ex = _lanes([loop.brake_rate, math.cos(road.theta), *road.resistance_params()], n)
    found = road.mu_scale_kernel() if k[9] is not None else None
    xs = np.zeros(1) if found is None else np.ascontiguousarray(found[1], dtype=float)
    return fn, (consts, fp, lp, op, ex, xs)


_TEMPLATE = Path(__file__).with_name("analytic_loop.py")


def _make(force, dz, n_fp, law, n_lp, uses_slip, o_force, n_op, ext, scale) -> Callable[..., None]:
    """The stepper of one structure (the :func:`key`): :mod:`.analytic_loop` specialised,
    compiled or loaded from the disk cache (:mod:`.codegen`)."""
    src = codegen.specialise(
        _TEMPLATE,
        dict(
            NZ=int(dz is not None),
            HW=int(o_force is not None),
            CONT=law is not None,
            USES_SLIP=bool(uses_slip),
            N_FP=max(1, n_fp),  # no empty tuples
            N_LP=max(1, n_lp),
            N_OP=max(1, n_op),
            EXT=ext[0],
            BRAKE=ext[1],
            RESISTS=ext[2],
            SCALED=ext[3],
            GRADE=ext[4],
        ),
    )
    kernels = dict(
        _force_py=force,
        _dz_py=_zero if dz is None else dz,
        _law_py=_zero if law is None else law,
        _obs_py=_zero if o_force is None else o_force,
        _scale_py=_zero if scale is None else scale,
        _resist_py=resistance_at if ext[2] else _zero,
    )
    return codegen.load("analytic", src, kernels).steps


def _zero(*args):
    """Stands in for a kernel the structure does not call."""
    return 0.0
