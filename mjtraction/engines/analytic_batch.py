"""Batched analytic engine: many cases of eqs. (15)-(17) advance together, one lane per case.

Cases are grouped by structure (:func:`mjtraction.closedloop.structure_key`: the model
classes, duration, output_dt, control_dt); within a group every parameter may differ from
lane to lane. A group is simulated by one :class:`~mjtraction.closedloop.ClosedLoop` of lane
models, the same closed loop and equations the per-case SciPy engine
(:mod:`mjtraction.engines.analytic`) integrates. With ``control_dt`` set, the law and the
observer are sampled at t_k = k·control_dt (held between), as on every engine.

Integrator: ROS2, the two-stage Rosenbrock W-method of Verwer, Spee, Blom & Hundsdorfer
(1999, SIAM J. Sci. Comput. 20(4)), γ = 1 + 1/√2:

    (I − γ h J) k1 = F(y_n)
    (I − γ h J) k2 = F(y_n + h k1) − 2 k1
    y_{n+1} = y_n + (3/2) h k1 + (1/2) h k2

Why this one: the plant is stiff only in a few lane-local states (the slip velocity under a
sticking or sharp friction law, a LuGre bristle state, the observer's w), and ROS2 is second
order for *any* matrix J (a W-method), L-stable when J is the exact Jacobian. So J is a
per-lane finite-difference Jacobian over those stiff columns only (v_s, friction state,
observer state), the x and v columns are treated explicitly (their rates are the gains
G1, G2 ~ 1/s), and each step costs three to five right-hand-side evaluations on all lanes
and one batched small-matrix inverse, with no Newton iteration and no step-size control to
serialize the lanes. At the friction laws' kinks (Coulomb's stick/slip switch, saturation
of u) every one-step method drops to first order; the step is therefore fixed by
``max_step`` and accuracy against LSODA is stated in the tests and docs/sweeps.md.

A lane whose state leaves ``bound`` is a runaway (outcome "diverged"); one whose state
stops being finite failed (outcome "failed", :attr:`BatchResult.failure` says which piece
went NaN or inf and when: :func:`.recording.failure_reason`). Either lane is frozen, its
samples after that time are NaN, and :attr:`BatchResult.runaway_time` records when; the
per-case engine raises Diverged or SimulationError in the same situations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Case
from mjtraction.closedloop import RUNAWAY, ClosedLoop
from mjtraction.engines import analytic_compiled
from mjtraction.engines.batching import BatchResult, check_batch, run_grouped
from mjtraction.engines.paths import COMPILED, PYTHON, check_compiled, python_reason, warn_slow
from mjtraction.engines.recording import (
    FAILED,
    Recorder,
    StreamSpec,
    check_outputs,
    failure_reason,
    stop_codes,
)

__all__ = ["ros2_step", "simulate_batch", "step_size"]

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)

MAX_STEP = 0.0025
"""Default ROS2 step [s]. Measured on the benchmark's 1,000 cases of law (18) (Coulomb,
30 s, scripts/bench_sweep.py) against per-case LSODA: 10 ms flips 6 outcomes, 5 ms 1,
4 ms and 2.5 ms none; 2.5 ms keeps a margin, affordable with the compiled step."""


def ros2_step(loop: ClosedLoop, t: float, y: NDArray, h: float, u: NDArray | None) -> NDArray:
    """One ROS2 step of size h [s] for every lane (see module doc); u: the held drive or None.

    J has nonzero columns only for the stiff states s, so I − γhJ is block triangular:
    the stiff block (I − γh J_ss), at most 3 × 3, is inverted in closed form lane by
    lane, and the x, v rows follow by substitution, k_xv = F_xv + γh J_xv,s k_s.
    """
    f0 = loop.rhs(t, y, u)
    cols = loop.stiff_columns()
    jac = np.empty((y.shape[0], y.shape[1], len(cols)))  # ∂F/∂y_s, lanes first
    for m, j in enumerate(cols):
        delta = 1e-7 * np.maximum(1.0, np.abs(y[:, j]))
        yp = y.copy()
        yp[:, j] += delta
        jac[:, :, m] = (loop.rhs(t, yp, u) - f0) / delta[:, None]
    gh = GAMMA * h
    w_ss = _inverse(np.eye(len(cols)) - gh * jac[:, cols, :])
    j_xs = gh * jac[:, :2, :]

    def solve(rhs: NDArray) -> NDArray:
        k = np.empty_like(rhs)
        k_s = np.einsum("lij,lj->li", w_ss, rhs[:, cols])
        k[:, cols] = k_s
        k[:, :2] = rhs[:, :2] + np.einsum("lij,lj->li", j_xs, k_s)
        return k

    k1 = solve(f0)
    k2 = solve(loop.rhs(t + h, y + h * k1, u) - 2.0 * k1)
    return y + 1.5 * h * k1 + 0.5 * h * k2


def _inverse(a: NDArray) -> NDArray:
    """Inverses of a stack of k × k matrices (L, k, k): closed form for k <= 3.

    LAPACK's batched inverse costs about a microsecond per tiny matrix in call overhead;
    the adjugate formula is a few vector operations over all lanes.
    """
    k = a.shape[-1]
    if k == 1:
        return 1.0 / a
    if k == 2:
        det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
        adj = np.stack(
            [np.stack([a[:, 1, 1], -a[:, 0, 1]], -1), np.stack([-a[:, 1, 0], a[:, 0, 0]], -1)], -2
        )
        return adj / det[:, None, None]
    if k == 3:
        c = np.cross(a[:, 1], a[:, 2]), np.cross(a[:, 2], a[:, 0]), np.cross(a[:, 0], a[:, 1])
        adj = np.stack(c, axis=-1)  # columns are the cofactor rows
        det = np.einsum("li,li->l", a[:, 0], c[0])
        return adj / det[:, None, None]
    return np.linalg.inv(a)


def step_size(case: Case, max_step: float) -> tuple[float, int, int | None]:
    """(h, steps per output, steps per sample or None): h divides both intervals."""
    base = case.output_dt if case.control_dt is None else min(case.output_dt, case.control_dt)
    h = base / max(1, math.ceil(base / max_step - 1e-9))
    per_out = round(case.output_dt / h)
    per_ctrl = None if case.control_dt is None else round(case.control_dt / h)
    for name, dt, k in (
        ("output_dt", case.output_dt, per_out),
        ("control_dt", case.control_dt, per_ctrl),
    ):
        if k is not None and dt is not None and abs(k * h - dt) > 1e-9 * dt:
            raise ValueError(
                f"the batched analytic engine needs output_dt ({case.output_dt:g} s) and "
                f"control_dt ({case.control_dt:g} s) to be whole multiples of one step; "
                f"{name} is not a multiple of {h:g} s"
            )
    return h, per_out, per_ctrl


def _simulate_group(
    cases: Sequence[Case],
    max_step: float,
    bound: float,
    metrics: StreamSpec | None = None,
    trajectories: bool = True,
    compiled: bool | None = None,
) -> dict:
    loop = ClosedLoop.of_cases(cases)
    t = cases[0].t
    h, per_out, per_ctrl = step_size(cases[0], max_step)
    n_lanes, n_t = len(cases), len(t)
    fast, why = _use_compiled(loop, compiled)
    if fast:
        fn, args = analytic_compiled.build(loop, n_lanes)
        bad = np.zeros(n_lanes, dtype=np.int8)  # stop codes (recording.stop_codes)
        held = np.zeros(n_lanes)
    rec = Recorder(cases, t, metrics, trajectories)
    runaway = np.full(n_lanes, np.nan)
    runaway_index = np.full(n_lanes, n_t)
    lanes = None  # the global lane of each present lane (None: all, in order)
    alive = np.ones(n_lanes, dtype=bool)  # present lanes still stepping
    y = loop.y0(n_lanes)
    q, w = loop.q0(n_lanes), loop.w0(np.zeros(n_lanes))
    u = vh = None
    one = None  # a sampled batch of one samples its law on floats (the per-case engine)
    if n_lanes == 1 and per_ctrl is not None:
        one = ClosedLoop.of_cases(cases, lanes=False)
        q, w, u1 = one.q0(), one.w0(), np.zeros(1)

    n_steps = (n_t - 1) * per_out
    s = 0
    while True:
        ts = s * h
        if per_ctrl is not None and s % per_ctrl == 0:
            if one is not None:  # about 10 µs a sample less than the lanes' sample
                yy = y[0]
                u1[0], q, w, vh = one.sample(ts, float(yy[0]), float(yy[1]), float(yy[2]), q, w)
                u = u1
            else:
                u, q, w, vh = loop.sample(ts, y[:, 0], y[:, 1], y[:, 2], q, w)
                u = np.broadcast_to(u, (len(y),))
            if fast:
                held[:] = u
            if loop.observer is None:
                vh = None
        if s % per_out == 0:
            j = s // per_out
            uu, vv = loop.drive(t[j], y) if u is None else (u, vh)
            f = loop.forces(y, uu)[0] if rec.traj is not None else None
            rec.record(j, alive, y[:, 0], y[:, 1], y[:, 2], uu, f, vv, lanes)
            done = rec.exits(j, alive, y[:, 0], y[:, 1], y[:, 2], lanes)
            if done.any():
                alive &= ~done
                if not alive.any():
                    break
                if not fast and alive.sum() <= COMPACT * len(alive):  # drop decided lanes
                    keep = np.flatnonzero(alive)
                    lanes = keep if lanes is None else lanes[keep]
                    loop = ClosedLoop.of_cases([cases[int(i)] for i in lanes])
                    y, alive = y[keep], alive[keep]
                    q, w, u, vh = (_take(a, keep, len(done)) for a in (q, w, u, vh))
        if s == n_steps:
            break
        if fast:  # up to the next sample or output, all within this output interval
            m = per_out - s % per_out
            if per_ctrl is not None:
                m = min(m, per_ctrl - s % per_ctrl)
            fn(*args, y, alive, bad, held, h, m, bound)
            if bad.any():
                hit = bad > 0
                runaway[hit] = t[min(n_t - 1, s // per_out + 1)]
                runaway_index[hit] = min(n_t - 1, s // per_out + 1)
                alive &= ~hit
                # a failed lane keeps its last finite state; the time is that of the step's
                # output interval (the compiled stepper does not say which of its m steps)
                _blame(rec, cases, np.flatnonzero(bad == FAILED), ts, y, u, h, None)
                bad[:] = 0
            s += m
            continue
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            y_new = ros2_step(loop, ts, y, h, u)
        code = np.where(alive, stop_codes(y_new, bound), 0)
        bad_ = code > 0
        if bad_.any():
            glob = np.flatnonzero(bad_) if lanes is None else lanes[bad_]
            runaway[glob] = t[min(n_t - 1, s // per_out + 1)]
            runaway_index[glob] = min(n_t - 1, s // per_out + 1)
            _blame(rec, cases, np.flatnonzero(code == FAILED), ts, y, u, h, lanes)
            alive &= ~bad_
        y = np.where(alive[:, None], y_new, y)
        s += 1
    out = rec.finish(runaway, runaway_index)
    out["t"] = t
    out["path"], out["path_reason"] = (COMPILED, "") if fast else (PYTHON, why)
    return out


def _blame(rec: Recorder, cases, failed: NDArray, ts: float, y, u, h: float, lanes) -> None:
    """Record why each present lane in ``failed`` went NaN or inf stepping from y at ts."""
    for i in failed:
        g = int(i) if lanes is None else int(lanes[i])
        ui = None if u is None else float(np.reshape(u, -1)[i] if np.ndim(u) else u)
        rec.fail([g], [failure_reason(cases[g], ts, y[i], ui, h)])


def _use_compiled(loop: ClosedLoop, compiled: bool | None) -> tuple[bool, str]:
    """The ``compiled`` option: None = where the structure allows, True = required.
    Returns (compiled or not, why not: the path_reason)."""
    if compiled is False:
        return False, python_reason(False, None)
    reason = analytic_compiled.why_not(loop)
    if reason is not None and compiled:
        raise ValueError(f"compiled=True: this loop cannot run compiled ({reason})")
    if reason is not None:
        warn_slow("the batched analytic engine", reason, loop)
        return False, reason
    return True, ""


# Compact the lane arrays (rebuild the loop on the lanes left) once early exit has left at
# most this fraction of them stepping: a rebuild costs about one step of all lanes.
COMPACT = 0.5


def _take(a, keep: NDArray, n: int):
    """a's rows ``keep`` if a is a per-lane array of n rows, else a itself."""
    if isinstance(a, np.ndarray) and a.ndim >= 1 and a.shape[0] == n:
        return a[keep]
    return a


def simulate_batch(
    cases: Sequence[Case],
    *,
    max_step: float = MAX_STEP,
    bound: float = RUNAWAY,
    metrics: StreamSpec | None = None,
    trajectories: bool = True,
    compiled: bool | None = None,
) -> BatchResult:
    """Simulate many cases of the analytic model together (ROS2, fixed step).

    cases: all must share duration [s], output_dt [s] and control_dt [s].
    max_step: largest integration step [s]; each output interval (or sample period, if
        shorter) is split into equal steps no longer than this.
    bound: a state past this magnitude is a runaway (the lane is frozen, NaN after).
    metrics: a :class:`~.recording.StreamSpec` to compute the outcome and step metrics as
        the run goes (``BatchResult.metrics``), optionally with early exit of decided lanes;
    trajectories: keep the full (N, n) signals (False: metrics only, O(N) memory).
    compiled: step the lanes with the numba-compiled ROS2 step (:mod:`.analytic_compiled`,
        bit-identical to the NumPy step): None (default) where the loop's structure allows
        (built-in friction models, laws and observer), True to require it, False: NumPy.
        ``BatchResult.path``/``path_reason`` say which ran and why (:mod:`.paths`).
    """
    check_outputs(metrics, trajectories)
    cases = check_batch(cases, "simulate_batch")
    if not (math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
    check_compiled(compiled)
    return run_grouped(
        cases,
        lambda group: _simulate_group(group, max_step, bound, metrics, trajectories, compiled),
        engine="analytic-batch",
    )
