"""Batched MuJoCo engine: many carts in one ``mujoco.batch.Batch``, the closed loop in NumPy.

The single-cart engine (:mod:`mjtraction.engines.cart`) injects the traction in a Python
passive callback. A Batch steps its simulations on C threads with the GIL released and cannot
call Python, so here the same traction (:meth:`mjtraction.closedloop.ClosedLoop.traction`, on
lane models) is computed for every lane *before* each step, from the state the callback would
see (qvel at the start of the step), and written to ``qfrc_applied``: +m·a on the slide joint,
−r·m·a on the axle. MuJoCo adds qfrc_applied and qfrc_passive into the same smooth force, so
the step is the callback path's step (tests/test_batch_mujoco.py compares the two).

The law and the observer are the same :meth:`~mjtraction.closedloop.ClosedLoop.sample` the
single cart calls, at the control rate with zero-order hold; hold = u/c with the model's c
and u from the applied (ctrlrange-clamped) torque; a dynamic friction state advances once
per physics step after the step with the slip velocity the force saw.

Per-case plants: lanes with other (c, g·μmax, u_max) get their own compiled model, and the
model fields in which it differs from the batch's are written per lane through
``Batch.expand``. Each lane starts from its own settled pose (the ``home`` keyframe).
The batch runs inside :func:`mjtraction.engines.callback.exclusive` (no Python callback may be
installed while its C threads step), so single carts in other threads wait for it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np
from mujoco import batch as mjbatch
from numpy.typing import NDArray

from mjtraction.case import Case
from mjtraction.closedloop import RUNAWAY, ClosedLoop
from mjtraction.engines import callback, cart_batch_compiled
from mjtraction.engines.batching import BatchResult, check_batch, run_grouped
from mjtraction.engines.cart import Cart
from mjtraction.engines.failures import BAD_WARNINGS
from mjtraction.engines.paths import COMPILED, PYTHON, check_compiled, python_reason, warn_slow
from mjtraction.engines.recording import FAILED, Recorder, StreamSpec, check_outputs, stop_codes

__all__ = ["simulate_batch_mujoco"]


def _templates(
    cases: Sequence[Case], physics_dt: float, integrator: str, wheel_contacts: bool = False
) -> tuple[list[Cart], NDArray]:
    """One settled Cart per distinct plant and torque limit; the index of each lane's."""
    carts: dict[tuple, Cart] = {}
    which = []
    for k in cases:
        key = (k.plant.c, k.plant.g_mu_max, k.controller.u_max)
        if key not in carts:
            carts[key] = Cart(
                k,
                contact="injected",
                physics_dt=physics_dt,
                integrator=integrator,
                wheel_contacts=wheel_contacts,
                compiled=False,  # a template: never run (the batch reports its own path)
            )
        which.append(list(carts).index(key))
    return list(carts.values()), np.array(which)


def _numpy_obstacle(cases: Sequence[Case]) -> str | None:
    """What the NumPy loop does not run (the compiled loop runs them all)."""
    k = cases[0]
    if not k.road.trivial or k.controller.actuator != "drive" or any(c.v0 for c in cases):
        return (
            "the batched MuJoCo engine's NumPy loop runs the paper's road and a drive only "
            "(a road, grade, resistance, brake or v0 runs on its compiled loop)"
        )
    return None


def _simulate_group(
    cases: Sequence[Case],
    *,
    nthread: int,
    physics_dt: float,
    integrator: str,
    bound: float,
    wheel_contacts: bool = False,
    metrics: StreamSpec | None = None,
    trajectories: bool = True,
    compiled: bool | None = None,
    rolling_tail: bool = True,
) -> dict:
    carts, which = _templates(cases, physics_dt, integrator, wheel_contacts)
    ref = carts[0]
    model = ref.model
    n = len(cases)
    case0 = cases[0]
    out_every = ref.output_every
    ctrl_every = ref.control_every
    c_lane = np.array([c.c for c in carts])[which]
    loop = ClosedLoop.of_cases(cases, c=c_lane, physics_dt=physics_dt)
    t = case0.t
    rec = Recorder(cases, t, metrics, trajectories, certify=False)
    warn_ids = [int(wid) for wid in BAD_WARNINGS]
    reason = python_reason(False, None)
    numpy_why = _numpy_obstacle(cases)
    if compiled is not False:
        why = cart_batch_compiled.why_not(loop)
        if why is None:
            with callback.exclusive():
                runaway, runaway_index, rolling_from = cart_batch_compiled.run_lanes(
                    carts, which, loop, rec, t, bound=bound, nthread=nthread,
                    warn_ids=warn_ids, rolling_tail=rolling_tail,
                )  # fmt: skip
            out = rec.finish(runaway, runaway_index)
            out["t"] = t
            out["rolling_from"] = rolling_from
            out["path"], out["path_reason"] = COMPILED, ""
            return out
        if compiled:
            raise ValueError(f"compiled=True, but these cases cannot run compiled: {why}")
        if numpy_why is not None:
            raise ValueError(f"{numpy_why}; and these cases cannot run compiled: {why}")
        warn_slow("the batched MuJoCo engine", why, loop)
        reason = why
    elif numpy_why is not None:
        raise ValueError(f"{numpy_why} (compiled=False)")
    with callback.exclusive():
        b = mjbatch.Batch(model, n, nthread)
        if len(carts) > 1:  # per-lane plants: copy the model fields in which a lane differs
            for name in mjbatch.MODEL_FIELDS:
                if name.startswith("opt."):
                    continue
                base = getattr(model, name, None)
                if not isinstance(base, np.ndarray):
                    continue
                others = [getattr(c.model, name) for c in carts]
                if all(np.array_equal(o, base) for o in others):
                    continue
                field = b.expand(name)
                for i, o in enumerate(others):
                    field[which == i] = o
        b.reset()
        qpos, qvel = b.bind("qpos"), b.bind("qvel")
        ctrl, qfrc = b.bind("ctrl"), b.bind("qfrc_applied")
        for i, c in enumerate(carts):
            qpos[which == i] = c.home
        qvel[:] = 0.0
        b.forward()

        ix, iv, iw, iact = ref._ix, ref._iv, ref._iw, ref._act
        mass = np.array([c.mass for c in carts])[which]
        tq = np.array([c.torque_per_u for c in carts])[which]
        lo = np.array([c._ctrl_lo for c in carts])[which]
        hi = np.array([c._ctrl_hi for c in carts])[which]
        r = ref.r
        inv_tc = 1.0 / (tq * c_lane)
        z = loop.z0(n) if loop.n_z else None
        q = loop.q0(n)
        w = loop.w0(np.zeros(n))
        n_t = len(t)
        runaway = np.full(n, np.nan)
        runaway_index = np.full(n, n_t)
        alive = np.ones(n, dtype=bool)
        u = np.zeros(n)
        hold = np.zeros(n)
        vh = np.full(n, np.nan)
        ids = None  # the lanes that step (None: all)
        ctrl_name = f"control law {loop.controller.name or type(loop.controller).__name__}"
        fr_name = f"friction model {loop.friction.name or type(loop.friction).__name__}"

        def _stop_nonfinite(a, alive, what, ts, rec, runaway, runaway_index, t, i) -> bool:
            """Stop the live lanes where a (a command or a traction) is NaN or inf: they
            failed (before MuJoCo sees the value, which it would reset to a finite state)."""
            bad = alive & ~np.isfinite(a)
            if not bad.any():
                return False
            k = min(n_t - 1, -(-i // out_every))
            runaway[bad], runaway_index[bad] = t[k], k
            lanes = np.flatnonzero(bad)
            rec.fail(lanes, [f"{what} returned {a[j]:g} at t = {ts:.6g} s" for j in lanes])
            alive &= ~bad
            return True

        for i in range((n_t - 1) * out_every + 1):
            ts = i * physics_dt
            x, v = qpos[:, ix].copy(), qvel[:, iv].copy()
            vs = r * qvel[:, iw] - v
            code = stop_codes(np.stack([x, v, vs], axis=1), bound)
            # a bad MuJoCo warning (mjWarningStat.number): the step itself diverged
            code[(code == 0) & (b.warning[:, warn_ids, 1] > 0).any(axis=1)] = 1
            code[~alive] = 0
            if code.any():
                bad = code > 0
                k = min(n_t - 1, -(-i // out_every))
                runaway[bad], runaway_index[bad] = t[k], k
                failed = np.flatnonzero(code == FAILED)
                rec.fail(failed, [f"the state is not finite at t = {ts:.6g} s"] * len(failed))
                alive &= ~bad
                if not alive.any():
                    break
                ids = np.flatnonzero(alive)
            if i % ctrl_every == 0:
                with np.errstate(invalid="ignore", over="ignore"):
                    u, q, w, vh = loop.sample(ts, x, v, vs, q, w)
                if np.ndim(u) == 0:
                    u = np.full(n, u)
                if _stop_nonfinite(u, alive, ctrl_name, ts, rec, runaway, runaway_index, t, i):
                    if not alive.any():
                        break
                    ids = np.flatnonzero(alive)
                    u = np.where(alive, u, 0.0)
                tau = np.clip(tq * u, lo, hi)
                hold = tau * inv_tc  # u/c of the applied drive, as the single cart
                ctrl[:, iact] = tau if ids is None else np.where(alive, tau, 0.0)
            with np.errstate(invalid="ignore", over="ignore"):
                a = loop.traction(vs, z, v, hold)
            if np.ndim(a) == 0:
                a = np.full(n, a)
            if _stop_nonfinite(a, alive, fr_name, ts, rec, runaway, runaway_index, t, i):
                if not alive.any():
                    break
                ids = np.flatnonzero(alive)
            f = mass * a if ids is None else np.where(alive, mass * a, 0.0)
            qfrc[:, iv] = f
            qfrc[:, iw] = -r * f
            try:
                b.step(ids)
            except mjbatch.SimulationError as e:  # those lanes kept their state: a divergence
                k = min(n_t - 1, -(-i // out_every))
                runaway[e.ids], runaway_index[e.ids] = t[k], k
                alive[e.ids] = False
                ids = np.flatnonzero(alive)
            if z is not None and loop.advance is not None:
                z_new = loop.advance(vs, z, physics_dt)
                z = z_new if ids is None else np.where(alive[:, None], z_new, z)
            if i % out_every == 0:
                j = i // out_every
                rec.record(j, alive, x, v, vs, u, a, vh)
                done = rec.exits(j, alive, x, v, vs)
                if done.any():
                    alive &= ~done
                    if not alive.any():
                        break
                    ids = np.flatnonzero(alive)
    out = rec.finish(runaway, runaway_index)
    out["t"] = t
    out["rolling_from"] = np.full(n, np.nan)  # the NumPy loop steps MuJoCo throughout
    out["path"], out["path_reason"] = PYTHON, reason
    return out


def simulate_batch_mujoco(
    cases: Sequence[Case],
    *,
    nthread: int = 0,
    physics_dt: float = 1e-3,
    control_dt: float | None = None,
    integrator: str = "Euler",
    bound: float = RUNAWAY,
    wheel_contacts: bool = False,
    metrics: StreamSpec | None = None,
    trajectories: bool = True,
    compiled: bool | None = None,
    rolling_tail: bool = True,
) -> BatchResult:
    """Simulate many cases on the MuJoCo cart together (friction injected).

    cases: all share duration, output_dt and control_dt [s] (whole multiples of physics_dt).
    nthread: Batch threads (0: the CPUs this process may use); physics_dt: MuJoCo's step [s];
    control_dt: deprecated, set it on the cases; integrator: as :class:`~.cart.Cart`.
    bound: |x|, |v| or |v_s| past this, a bad MuJoCo warning or a MuJoCo error makes the
        lane a runaway: frozen, NaN from ``runaway_time`` on (the single-cart engine raises).
    wheel_contacts: keep MuJoCo's frictionless wheel contacts (as :class:`~.cart.Cart`);
        default False: contact-free, the weight carried analytically, nefc = 0.
    metrics, trajectories: what to keep, as :func:`~.analytic_batch.simulate_batch`'s
        (early exit here decides diverged lanes only: the convergence certificate is the
        analytic model's).
    compiled: None (default): the compiled loop (:mod:`.cart_batch_compiled`) where the
        cases' pieces are built-in kernels, else the NumPy loop; False: always NumPy;
        True: compiled or a ValueError saying why not. ``BatchResult.path``/``path_reason``
        say which ran and why (:mod:`.paths`).
    rolling_tail: on the compiled loop, run a lane's last stick phase with MuJoCo's step
        recurrence instead of ``mj_step`` where :func:`~.rolling.eligible` (Coulomb, the
        contact-free cart, Euler); equal to the full run to rounding (tests/test_rolling.py).
        ``BatchResult.rolling_from`` says from when, per lane. False: mj_step throughout.
    """
    check_outputs(metrics, trajectories)
    if control_dt is not None:
        cases = [k.replace(control_dt=control_dt) for k in cases]
    cases = check_batch(cases, "simulate_batch_mujoco")
    # physics_dt and its fit with output_dt / control_dt: checked by the template Carts,
    # which are built before any lane steps.
    if int(nthread) != nthread or nthread < 0:
        raise ValueError(f"nthread must be an integer >= 0, got {nthread!r}")
    if nthread == 0:
        nthread = len(os.sched_getaffinity(0))
    if not (math.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be finite and > 0, got {bound!r}")
    check_compiled(compiled)
    if wheel_contacts not in (True, False):
        raise ValueError(f"wheel_contacts must be True or False, got {wheel_contacts!r}")
    if rolling_tail not in (True, False):
        raise ValueError(f"rolling_tail must be True or False, got {rolling_tail!r}")
    return run_grouped(
        cases,
        lambda group: _simulate_group(
            group,
            nthread=int(nthread),
            physics_dt=physics_dt,
            integrator=integrator,
            bound=bound,
            wheel_contacts=bool(wheel_contacts),
            metrics=metrics,
            trajectories=trajectories,
            compiled=compiled,
            rolling_tail=bool(rolling_tail),
        ),
        engine="mujoco-batch",
    )
