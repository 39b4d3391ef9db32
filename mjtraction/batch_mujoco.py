"""Batched MuJoCo engine: many carts in one ``mujoco.batch.Batch``, control in NumPy.

The single-cart engine (:mod:`mjtraction.mjsim`) injects the traction in a Python passive
callback. A Batch steps its simulations on C threads with the GIL released and cannot call
Python, so here the same traction is computed for every lane in NumPy *before* each step,
from the state the callback would see (qvel at the start of the step), and written to
``qfrc_applied``: +m·a on the slide joint, −r·m·a on the axle. MuJoCo adds qfrc_applied and
qfrc_passive into the same smooth force, so the step is the callback path's step
(tests/test_batch_mujoco.py compares the two on the same cases).

Everything else follows :meth:`mjtraction.mjsim.CartSim.run` line by line: the controller
and the observer at the control rate with zero-order hold, hold = u/c with the model's c,
the stick term limited to k_eff = min(k, 1/(c·dt)), a dynamic friction state advanced once
per physics step after the step with the slip velocity the force saw. Friction, controller
and observer are the lane models of :mod:`mjtraction.batch` (arrays of parameters).

Per-case plant parameters: lanes with other (c, g·μmax) get their own compiled model
(:func:`mjtraction.mjsim.build_model`), and the model fields in which it differs from the
batch's (armature and the constants derived from it) are written per lane through
``Batch.expand``. Each lane starts from its own settled pose (``CartSim``'s settling).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from mujoco import batch as mjbatch
from numpy.typing import NDArray

from .batch import BatchResult, LaneModels, check_batch, run_grouped
from .friction import FrictionModel
from .mjsim import _BAD_WARNINGS, RUNAWAY, CartSim
from .params import check_positive
from .sim import Case

__all__ = ["simulate_batch_mujoco"]


def _stick_correction(fr: FrictionModel, c: NDArray, dt: float) -> NDArray:
    """Vectorized :func:`mjtraction.mjsim.stick_correction`: k_eff − k per lane [1/s]."""
    k = getattr(fr, "stick_rate", None) if fr.needs_hold else None
    if k is None:
        return np.zeros_like(c)
    k = np.broadcast_to(np.asarray(k, dtype=float), c.shape)
    return np.where(k > 0, np.minimum(k, 1.0 / (c * dt)) - k, 0.0)


def _templates(cases: Sequence[Case], integrator: str) -> tuple[list[CartSim], NDArray]:
    """One settled CartSim per distinct plant; the index of each lane's template."""
    sims: dict[tuple, CartSim] = {}
    which = []
    for k in cases:
        key = (k.plant.c, k.plant.g_mu_max)
        if key not in sims:
            sims[key] = CartSim(k, contact="injected", integrator=integrator)
        which.append(list(sims).index(key))
    return list(sims.values()), np.array(which)


def _simulate_group(
    cases: Sequence[Case], *, nthread: int, control_every: int, integrator: str, bound: float
) -> dict[str, NDArray]:
    sims, which = _templates(cases, integrator)
    ref = sims[0]
    model = ref.model
    n = len(cases)
    b = mjbatch.Batch(model, n, nthread)
    # Per-lane plants: copy the model fields in which a lane's model differs (expand).
    if len(sims) > 1:
        for name in mjbatch.MODEL_FIELDS:
            if name.startswith("opt."):
                continue
            base = getattr(model, name, None)
            if not isinstance(base, np.ndarray):
                continue
            others = [getattr(s.model, name) for s in sims]
            if all(np.array_equal(o, base) for o in others):
                continue
            field = b.expand(name)
            for i, o in enumerate(others):
                field[which == i] = o
    b.reset()
    qpos, qvel, ctrl, qfrc = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl"), b.bind("qfrc_applied")
    for i, s in enumerate(sims):
        qpos[which == i] = s._qpos0
    qvel[:] = 0.0
    b.forward()

    ix, iv, iw, iact = ref._ix, ref._iv, ref._iw, ref._act
    mass = np.array([s.mass for s in sims])[which]
    inertia = np.array([s.inertia for s in sims])[which]
    r = ref.r
    c = 1.0 + mass * r * r / inertia  # the model's c, as CartSim uses it
    tq = inertia / r
    dt = model.opt.timestep
    lanes = LaneModels.from_cases(cases)
    fr, law, obs = lanes.friction, lanes.controller, lanes.observer
    dk = _stick_correction(fr, c, dt)
    z = fr.z0((n,)) if fr.n_states else None
    if obs is not None:
        dtc = control_every * dt
        obs_dk = _stick_correction(obs.friction, np.broadcast_to(obs.c + obs.K2, (n,)) * 1.0, dtc)
        w = np.broadcast_to(obs.w0(0.0, 0.0), (n,)).astype(float)
        cK2 = obs.c + obs.K2
    t = cases[0].t
    n_t = len(t)
    out = {k: np.full((n, n_t), np.nan) for k in ("x", "v", "v_s", "u", "f", "v_s_hat")}
    runaway = np.full(n, np.nan)
    alive = np.ones(n, dtype=bool)
    u = np.zeros(n)
    hold = np.zeros(n)
    vs_hat = np.full(n, np.nan)
    warn_ids = [int(w) for w in _BAD_WARNINGS]
    for i in range(n_t):
        x, v = qpos[:, ix].copy(), qvel[:, iv].copy()
        vs = r * qvel[:, iw] - v
        bad = alive & ~((np.abs(x) < bound) & (np.abs(v) < bound) & (np.abs(vs) < bound))
        bad |= alive & (b.warning[:, warn_ids, 1] > 0).any(axis=1)  # mjWarningStat.number
        if bad.any():
            runaway[bad] = t[i]
            alive &= ~bad
            if not alive.any():
                break
        if i % control_every == 0:
            if obs is not None:
                vs_hat = obs.K1 * x + obs.K2 * v + w
                u = law(lanes.x_r, x, v, vs_hat)
                hold_o = u / obs.c + obs_dk * vs_hat
                a_o = obs.friction.force(vs_hat, v=v, hold=hold_o)
                w = w + dtc * (-cK2 * a_o - obs.K1 * v + u)
            else:
                u = law(lanes.x_r, x, v, vs)
            u = np.broadcast_to(u, (n,))
            hold = u / c
            ctrl[:, iact] = np.where(alive, tq * u, 0.0)
        hold_eff = hold + dk * vs if fr.needs_hold else hold
        a = np.broadcast_to(fr.force(vs, z, v=v, hold=hold_eff), (n,))
        f = np.where(alive, mass * a, 0.0)
        qfrc[:, iv] = f
        qfrc[:, iw] = -r * f
        ids = np.flatnonzero(alive)
        try:
            b.step(ids if len(ids) < n else None)
        except mjbatch.SimulationError as e:  # those lanes kept their state: a divergence
            runaway[e.ids] = t[i]
            alive[e.ids] = False
        if z is not None:
            z = np.where(alive[:, None], fr.advance(vs, z, dt), z)
        for k, val in (("x", x), ("v", v), ("v_s", vs), ("u", u), ("f", a), ("v_s_hat", vs_hat)):
            out[k][alive, i] = np.broadcast_to(val, (n,))[alive]
    out["runaway_time"] = runaway
    out["t"] = t
    return out


def simulate_batch_mujoco(
    cases: Sequence[Case],
    *,
    nthread: int = 0,
    control_dt: float | None = None,
    integrator: str = "Euler",
    bound: float = RUNAWAY,
) -> BatchResult:
    """Simulate many cases on the MuJoCo cart together; case.dt is the physics step [s].

    cases: all share duration [s] and dt [s]; friction is injected (contact 'injected').
    nthread: Batch threads (0: all CPUs); control_dt: controller/observer period [s], a
        whole multiple of dt; integrator: as :func:`mjtraction.mjsim.simulate_mujoco`.
    bound: |x|, |v| or |v_s| past this, a bad MuJoCo warning or a MuJoCo error makes the
        lane a runaway: frozen, NaN from ``runaway_time`` on (the single-cart engine raises).
    """
    cases = check_batch(cases, "simulate_batch_mujoco")
    dt = cases[0].dt
    if control_dt is None:
        every = 1
    else:
        ratio = check_positive("control_dt", control_dt) / dt
        every = round(ratio)
        if every < 1 or abs(ratio - every) > 1e-9 * ratio:
            raise ValueError(
                f"control_dt ({control_dt:g} s) must be a whole multiple of dt ({dt:g} s)"
            )
    if int(nthread) != nthread or nthread < 0:
        raise ValueError(f"nthread must be an integer >= 0, got {nthread!r}")
    if not (math.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be finite and > 0, got {bound!r}")
    return run_grouped(
        cases,
        lambda group: _simulate_group(
            group, nthread=nthread, control_every=every, integrator=integrator, bound=bound
        ),
        engine="mujoco-batch",
    )
