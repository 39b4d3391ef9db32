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
- observer: none, or :class:`~mjtraction.observer.SlipObserver` with a kernel friction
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

Compiling takes about 1-2 s per structure (friction class, law, observer, sampled or not)
and process, once (kept in a per-process table). It is not cached on disk: the stepper is a
closure over the kernels' dispatchers, and numba keys a closure's cache on the pickled
closure contents, which differ from process to process for dispatchers (tried: every
process wrote a new cache entry and none loaded one). The kernels' own ufuncs stay cached.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numba.np.unsafe.ndarray import to_fixed_tuple

from ..jitable import numba as register_model_helpers
from ..observer import SlipObserver, slip_estimate, slip_rate

register_model_helpers()  # mjtraction.jitable: before anything here compiles

__all__ = ["build", "key", "why_not"]

_lock = threading.Lock()
_steppers: dict[tuple, Callable[..., None]] = {}


def why_not(loop: Any) -> str | None:
    """Why the lane loop ``loop`` (a ClosedLoop of lane models) cannot run compiled."""
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    if loop.extended or loop.devices or loop.estimator is not None:
        return "the road, grade, resistance, brake, sensors, actuator or estimator"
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
    return (
        fr.force_kernel.py,
        fr.dz_kernel.py if fr.n_states else None,
        len(fr.kernel_fields),
        ctrl.kernel()[0] if cont else None,
        len(ctrl.kernel_fields) if cont else 0,
        ctrl.uses_slip if cont else False,
        obs.friction.force_kernel.py if cont and obs is not None else None,
        len(obs.friction.kernel_fields) if cont and obs is not None else 0,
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
    keeps its last state, gets ``bad[i] = True`` and stops.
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
    return fn, (consts, fp, lp, op)


GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


def _make(force, dz, n_fp, law, n_lp, uses_slip, o_force, n_op) -> Callable[..., None]:
    """Compile the stepper of one structure (the :func:`key`)."""
    j_force = numba.njit(force)
    j_dz = numba.njit(dz) if dz is not None else _no_dz
    j_law = numba.njit(law) if law is not None else _no_law
    j_obs = numba.njit(o_force) if o_force is not None else _no_force
    n_fp, n_lp, n_op = max(1, n_fp), max(1, n_lp), max(1, n_op)  # no empty tuples
    NZ = 1 if dz is not None else 0
    HW = 1 if o_force is not None else 0
    CONT = law is not None
    NS = 1 + NZ + HW  # stiff columns: v_s, z, w
    NY = 2 + NS
    gamma = GAMMA

    @numba.njit
    def rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, y):
        # ClosedLoop.rhs for one lane: y = (x, v, v_s, [z], [w]) -> dy
        y0, y1, y2, y3, y4 = y[0], y[1], y[2], y[3], y[4]
        z = y3 if NZ else 0.0
        w = y4 if NZ else y3
        if CONT:  # ClosedLoop.drive
            if HW:
                vh = slip_estimate(K1, K2, y0, y1, w)
                u = j_law(*lp, x_r, y0, y1, vh)
            else:
                seen = y2 if uses_slip else 0.0
                u = j_law(*lp, x_r, y0, y1, seen)
            u = -u_max if u < -u_max else (u_max if u > u_max else u)  # np.clip
        else:
            u = uh
        hold = u / c
        a = j_force(*fp, y2, z, y1, hold)
        d2 = c * (hold - a)
        d3 = j_dz(*fp, y2, z) if NZ else 0.0
        dw = 0.0
        if HW:
            vh = slip_estimate(K1, K2, y0, y1, w)
            o_hold = u / oc
            a_hat = j_obs(*op, vh, 0.0, y1, o_hold)
            dw = slip_rate(oc, K1, K2, y1, u, a_hat)
        if NZ:
            return y1, a, d2, d3, dw
        return y1, a, d2, dw, 0.0

    @numba.njit
    def column(f0, g, d):  # (F(y + d e_j) − F(y)) / d
        return (
            (g[0] - f0[0]) / d,
            (g[1] - f0[1]) / d,
            (g[2] - f0[2]) / d,
            (g[3] - f0[3]) / d,
            (g[4] - f0[4]) / d,
        )

    @numba.njit
    def bump(y, j, d):  # y with y_j + d (the other entries untouched)
        return (
            y[0],
            y[1],
            y[2] + d if j == 2 else y[2],
            y[3] + d if j == 3 else y[3],
            y[4] + d if j == 4 else y[4],
        )

    @numba.njit
    def solve(W, J0, J1, J2, gh, r):  # ros2_step's solve: k_s = W r_s, k_xv = r_xv + γh J k_s
        # the sums of einsum, from index 0 up (unused terms of W are never added)
        k2 = 0.0 + W[0] * r[2]
        k3 = k4 = 0.0
        if NS > 1:
            k2 += W[1] * r[3]
            k3 = 0.0 + W[3] * r[2]
            k3 += W[4] * r[3]
        if NS > 2:
            k2 += W[2] * r[4]
            k3 += W[5] * r[4]
            k4 = 0.0 + W[6] * r[2]
            k4 += W[7] * r[3]
            k4 += W[8] * r[4]
        s0 = 0.0 + (gh * J0[0]) * k2
        s1 = 0.0 + (gh * J0[1]) * k2
        if NS > 1:
            s0 += (gh * J1[0]) * k3
            s1 += (gh * J1[1]) * k3
        if NS > 2:
            s0 += (gh * J2[0]) * k4
            s1 += (gh * J2[1]) * k4
        return (r[0] + s0, r[1] + s1, k2, k3, k4)

    @numba.njit
    def step(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, h, y):
        gh = gamma * h
        f0 = rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, y)
        zero = (0.0, 0.0, 0.0, 0.0, 0.0)
        d = 1e-7 * max(1.0, abs(y[2]))
        J0 = column(f0, rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, bump(y, 2, d)), d)
        J1 = J2 = zero
        if NS > 1:
            d = 1e-7 * max(1.0, abs(y[3]))
            J1 = column(f0, rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, bump(y, 3, d)), d)
        if NS > 2:
            d = 1e-7 * max(1.0, abs(y[4]))
            J2 = column(f0, rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, bump(y, 4, d)), d)
        W = _inverse(NS, gh, J0, J1, J2)
        k1 = solve(W, J0, J1, J2, gh, f0)
        hk = h
        y1 = (
            y[0] + hk * k1[0],
            y[1] + hk * k1[1],
            y[2] + hk * k1[2],
            y[3] + hk * k1[3],
            y[4] + hk * k1[4],
        )
        f1 = rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, y1)
        r2 = (
            f1[0] - 2.0 * k1[0],
            f1[1] - 2.0 * k1[1],
            f1[2] - 2.0 * k1[2],
            f1[3] - 2.0 * k1[3],
            f1[4] - 2.0 * k1[4],
        )
        k2 = solve(W, J0, J1, J2, gh, r2)
        a1, a2 = 1.5 * h, 0.5 * h
        return (
            y[0] + a1 * k1[0] + a2 * k2[0],
            y[1] + a1 * k1[1] + a2 * k2[1],
            y[2] + a1 * k1[2] + a2 * k2[2],
            y[3] + a1 * k1[3] + a2 * k2[3],
            y[4] + a1 * k1[4] + a2 * k2[4],
        )

    @numba.njit
    def steps(consts, FP, LP, OP, y, alive, bad, u_held, h, m, bound):
        for i in range(y.shape[0]):
            if not alive[i]:
                continue
            fp = to_fixed_tuple(FP[i], n_fp)  # type: ignore[call-arg,var-annotated]  # numba
            lp = to_fixed_tuple(LP[i], n_lp)
            op = to_fixed_tuple(OP[i], n_op)
            c, x_r, u_max = consts[i, 0], consts[i, 1], consts[i, 2]
            K1 = consts[i, 3] if HW else 0.0
            K2 = consts[i, 4] if HW else 0.0
            oc = consts[i, 5] if HW else 1.0
            uh = u_held[i]
            yy = (
                y[i, 0],
                y[i, 1],
                y[i, 2],
                y[i, 3] if NY > 3 else 0.0,
                y[i, 4] if NY > 4 else 0.0,
            )
            for _s in range(m):
                r = step(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, h, yy)
                ok = True
                for q in range(NY):
                    if not (math.isfinite(r[q]) and abs(r[q]) <= bound):
                        ok = False
                if not ok:
                    bad[i] = True
                    break
                yy = r
            for q in range(NY):
                y[i, q] = yy[q]

    return steps


@numba.njit
def _inverse(ns, gh, J0, J1, J2):
    """analytic_batch._inverse of I − γh J_ss for one lane (ns <= 3), the same operations;
    J0..J2: the Jacobian's columns 2.. (J_ss[a][b] = J_b[2 + a]). Row-major 3 × 3 result."""
    a00, a01, a02 = 1.0 - gh * J0[2], 0.0 - gh * J1[2], 0.0 - gh * J2[2]
    a10, a11, a12 = 0.0 - gh * J0[3], 1.0 - gh * J1[3], 0.0 - gh * J2[3]
    a20, a21, a22 = 0.0 - gh * J0[4], 0.0 - gh * J1[4], 1.0 - gh * J2[4]
    z = 0.0
    if ns == 1:
        return (1.0 / a00, z, z, z, z, z, z, z, z)
    if ns == 2:
        det = a00 * a11 - a01 * a10
        return (a11 / det, -a01 / det, z, -a10 / det, a00 / det, z, z, z, z)
    # c_r = cross(row p, row q), (p, q) = (1, 2), (2, 0), (0, 1); adj's column r is c_r
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    c10, c11, c12 = a21 * a02 - a22 * a01, a22 * a00 - a20 * a02, a20 * a01 - a21 * a00
    c20, c21, c22 = a01 * a12 - a02 * a11, a02 * a10 - a00 * a12, a00 * a11 - a01 * a10
    det = 0.0 + a00 * c00
    det += a01 * c01
    det += a02 * c02
    return (
        c00 / det, c10 / det, c20 / det,
        c01 / det, c11 / det, c21 / det,
        c02 / det, c12 / det, c22 / det,
    )  # fmt: skip


@numba.njit
def _no_dz(*args):
    return 0.0


@numba.njit
def _no_law(*args):
    return 0.0


@numba.njit
def _no_force(*args):
    return 0.0
