"""Generating a compiled loop from :mod:`.step`: the structure, the lane rows, the source.

:func:`obstacle` says what keeps a loop off the compiled path, by capability (each piece's
kernel present: ``FrictionModel.defined_by_kernels``, ``Controller.kernel`` or
``Controller.step_kernel``, ``SlipObserver.kernel``; sensors, actuator and road always have
theirs), never by type. :func:`structure` is what the generated code depends on (kernels
and branches, not parameter values); :func:`step_source` the source of the scalar step for
one structure, to which an engine appends its lane loop and hands to
:func:`mjtraction.engines.codegen.load`; :func:`lane_rows` the per-lane rows ``S0``
(initial state), ``P`` (constants) and ``K`` (kernel parameters) the step reads.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mjtraction.closedloop import step as _step

__all__ = ["Structure", "kernels", "lane_rows", "obstacle", "step_source", "structure"]

_TEMPLATE = Path(_step.__file__)

Structure = tuple
"""(kernel functions..., constants...): hashable; equal structures share compiled code."""


def obstacle(loop: Any, friction: bool = True) -> str | None:
    """What keeps ``loop`` (a :class:`~mjtraction.closedloop.ClosedLoop`, lanes or one case)
    off the compiled path, or None. friction: whether the traction is ours to compile
    (False: MuJoCo's contacts compute it)."""
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    if friction and not fr.defined_by_kernels():
        return f"friction {type(fr).__name__} is not defined by scalar kernels"
    if friction and fr.n_states > 1:
        return f"friction {fr.name} has more than one state"
    if ctrl.kernel() is None and ctrl.step_kernel() is None:
        return (
            f"controller {type(ctrl).__name__} has no law kernel or step kernel "
            "(write step_kernel(): mjtraction.laws.KernelLaw)"
        )
    if obs is not None and obs.kernel() is None:
        return f"observer {type(obs).__name__} has no kernels"
    if loop.estimator is not None:
        return "the friction estimator has no step kernel (it runs in Python)"
    if loop.extended and loop.road.mu_scale_kernel() is None:
        return f"road profile {loop.road.friction_profile().describe()} has no mu_scale_kernel"
    if friction and loop.extended and fr.kernel_fields[:1] != ("level",):
        return f"friction {fr.name}'s level is not its first kernel parameter (a road scales it)"
    return None


def _law(ctrl: Any) -> tuple[Any, tuple, int, bool]:
    """(kernel fn, params, state size, stateful) of the law."""
    sk = ctrl.step_kernel()
    if sk is not None:
        return sk.fn, sk.params, sk.n_state, True
    fn, params = ctrl.kernel()
    return fn, params, 0, False


def structure(loop: Any, injected: bool = True) -> Structure:
    """The key of ``loop``'s generated code (see module doc); injected: the traction ours
    (False: no friction kernels, MuJoCo's contacts)."""
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    law, lp, nql, stateful = _law(ctrl)
    dt = loop.sample_dt
    sense = loop.sensors.step_kernel(dt, loop.braking) if loop.devices else None
    return (
        fr.force_kernel.py if injected else _no_force,
        fr.advance_kernel.py if injected and fr.n_states else None,
        law,
        None if obs is None else obs.kernel()[3],
        len(fr.params()) if injected else 0,
        len(lp),
        0 if obs is None else len(obs.kernel()[4]),
        stateful,
        nql,
        0 if sense is None else sense.n_state,
        loop.devices,
        loop.devices and not loop.actuator.ideal,
        bool(loop.braking),
        bool(loop.extended),
        loop.road.rolling > 0 or loop.road.drag > 0,
        injected and bool(np.any(np.asarray(loop.dk) != 0)),
        bool(ctrl.uses_slip),
        loop.road.mu_scale_kernel()[0] if loop.extended else None,
    )


def _offsets(s: Structure) -> dict[str, int]:
    n_f, n_l, n_o = s[4], s[5], s[6]
    nql, nqs, devices = s[8], s[9], s[10]
    fp0, lp0 = 0, n_f
    op0 = lp0 + n_l
    sp0 = op0 + n_o
    from mjtraction.control.devices import N_SENSE_PARAMS

    nsp = N_SENSE_PARAMS if devices else 0
    ap0 = sp0 + nsp
    rs0 = ap0 + (2 if devices else 0)
    rr0 = rs0 + 6
    q0 = _step.N_S
    return dict(
        FP0=fp0, LP0=lp0, OP0=op0, SP0=sp0, NSP=nsp, AP0=ap0, RS0=rs0, RR0=rr0, NK=rr0 + 6,
        Q0=q0, NQL=nql, QS=q0 + nql, NQS=nqs, QA=q0 + nql + nqs, NS=q0 + nql + nqs + 1,
    )  # fmt: skip


def _call(name: str, start: int, n: int, rest: str) -> str:
    args = ", ".join([f"K[{start + i}]" for i in range(n)] + [rest])
    return f"{name}({args})"


def step_source(s: Structure) -> str:
    """The source of :mod:`.step` for structure ``s`` (see module doc)."""
    from mjtraction.engines import codegen

    o = _offsets(s)
    consts = dict(
        HAS_OBS=s[3] is not None,
        HAS_ADV=s[1] is not None,
        STICK=s[15],
        USES_SLIP=s[16],
        STATEFUL=s[7],
        DEVICES=s[10],
        ACT=s[11],
        BRAKING=s[12],
        EXTENDED=s[13],
        RESISTS=s[14],
        Q0=o["Q0"],
        NQL=o["NQL"],
        QS=o["QS"],
        NQS=o["NQS"],
        QA=o["QA"],
        SP0=o["SP0"],
        NSP=o["NSP"],
        AP0=o["AP0"],
        RS0=o["RS0"],
        RR0=o["RR0"],
    )
    src = codegen.specialise(_TEMPLATE, consts)
    n_f, n_l, n_o = s[4], s[5], s[6]
    scaled = ", ".join(["K[0] * s", *[f"K[{i}]" for i in range(1, n_f)], "v_s, z, v, hold"])
    law = (
        f"_law(K[{o['LP0']}:{o['LP0'] + n_l}], t, x_r, x, v, v_s, q, dt)"
        if s[7]
        else _call("_law", o["LP0"], n_l, "x_r, x, v, v_s")
    )
    adapters = f"""
@numba.njit(nogil=True)
def _F(K, v_s, z, v, hold):
    return {_call("_force", 0, n_f, "v_s, z, v, hold")}


@numba.njit(nogil=True)
def _FS(K, s, v_s, z, v, hold):
    return _force({scaled})


@numba.njit(nogil=True)
def _ADV(K, v_s, z, dt):
    return {_call("_adv", 0, n_f, "v_s, z, dt")}


@numba.njit(nogil=True)
def _LAW(K, t, x_r, x, v, v_s, q, dt):
    return {law}


@numba.njit(nogil=True)
def _OBS(K, v_s, z, v, hold):
    return {_call("_obs", o["OP0"], n_o, "v_s, z, v, hold")}


"""
    head, rest = src.split("# <adapters>\n", 1)
    _, tail = rest.split("# </adapters>\n", 1)
    return f"{head}# <adapters> (generated)\n{adapters}# </adapters>\n{tail}"


def kernels(s: Structure) -> dict[str, Any]:
    """The kernels bound in the generated module (their ``*_py`` names)."""
    from mjtraction.control.devices import actuate_step, sense_step
    from mjtraction.scalar.kernel import resistance_at

    # stubs where the structure lacks a piece: numba then compiles nothing for it
    return dict(
        _force_py=s[0],
        _adv_py=s[1] if s[1] is not None else _no_advance,
        _law_py=s[2],
        _obs_py=s[3] if s[3] is not None else _no_force,
        _sense_py=sense_step if s[10] else _no_sense,
        _act_py=actuate_step if s[11] else _no_act,
        _scale_py=s[17] if s[17] is not None else _no_scale,
        _resist_py=resistance_at if s[14] else _no_resist,
    )


def _no_sense(p, bases, k, x, v, wr, q):
    """Ideal sensors (no devices): never called."""
    return x, v, wr


def _no_act(p, u, q):
    """An ideal actuator: never called."""
    return u


def _no_scale(x, p):
    """The paper's road: never called."""
    return 1.0


def _no_resist(p, v):
    """Nothing resists: never called."""
    return 0.0


def _no_advance(v_s, z, dt):
    """Stands in for a static model's state step: the state stays."""
    return z


def _no_force(v_s, z, v, hold):
    """Stands in for a missing force kernel: never called."""
    return 0.0


def _rows(p: tuple, n: int) -> list[np.ndarray]:
    return [np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in p]


def lane_rows(
    loop: Any, plant: dict[str, np.ndarray], n: int, injected: bool = True
) -> dict[str, Any]:
    """The rows of ``n`` lanes: ``S0`` (n, NS) initial states, ``P`` (n, N_P) constants,
    ``K`` (n, NK) kernel parameters, ``bases`` (n, 4) the sensors' noise keys, and the
    road's table ``xs``, ``ss``. plant: per-lane arrays mass, tq, c, lo, hi, inertia, r
    (the engine's plant as it integrates it); injected as :func:`structure`'s."""
    s = structure(loop, injected)
    o = _offsets(s)
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    _, lp, _, _ = _law(ctrl)
    dt = loop.sample_dt
    cols = (_rows(fr.params(), n) if injected else []) + _rows(lp, n)
    if obs is not None:
        cols += _rows(obs.kernel()[4], n)
    if loop.devices:
        cols += _rows(loop.sensors.step_kernel(dt, loop.braking).params, n)
        cols += _rows(loop.actuator.step_kernel(dt).params, n)
    road = loop.road
    # the profile's parameters are shared by every lane (one road per structure): ``xs``
    found = road.mu_scale_kernel() if loop.extended else None
    xs = np.zeros(1) if found is None else np.asarray(found[1], dtype=float)
    ss = np.zeros(1)
    rs = (0.0, 0.0, 0.0, 0.0, 1.0 if road.grade == 0.0 else 0.0, math.cos(road.theta))
    cols += _rows(rs, n) + _rows(road.resistance_params(False), n)
    K = np.ascontiguousarray(np.stack(cols, axis=1))
    assert K.shape[1] == o["NK"]
    P = np.zeros((n, _step.N_P))
    mass, tq, c, inertia, r = (plant[k] for k in ("mass", "tq", "c", "inertia", "r"))
    P[:, _step.MASS], P[:, _step.TQ], P[:, _step.C] = mass, tq, c
    P[:, _step.LO], P[:, _step.HI] = plant["lo"], plant["hi"]
    P[:, _step.DK] = loop.dk
    P[:, _step.XR] = loop.x_r
    P[:, _step.UMAX] = math.inf if ctrl.u_max is None else ctrl.u_max
    if obs is not None:
        K1, K2, oc, _, _ = obs.kernel()
        P[:, _step.K1], P[:, _step.K2], P[:, _step.OC] = K1, K2, oc
        P[:, _step.ODK] = obs._dk(dt)
        P[:, _step.ODT] = dt
    P[:, _step.INV_TC] = 1.0 / (tq * c)
    P[:, _step.INV_M] = 1.0 / mass
    P[:, _step.R_OVER_J] = r / inertia
    P[:, _step.J_OVER_R] = inertia / r
    P[:, _step.INV_C] = 1.0 / c
    P[:, _step.BRAKE_RATE] = loop.brake_rate
    P[:, _step.SAMPLE_DT] = dt
    P[:, _step.V0] = loop.v0
    P[:, _step.ROLL_INV_M] = P[:, _step.ROLL_INV_J] = -1.0
    S0 = np.zeros((n, o["NS"]))
    if injected and fr.n_states:
        S0[:, _step.Z] = loop.z0(n)[:, 0]
    S0[:, _step.VH] = math.nan
    S0[:, _step.W] = np.broadcast_to(np.asarray(loop.w0(np.zeros(n)), dtype=float), (n,))
    q = loop.q0(n)
    nq = o["NQL"] + o["NQS"] + (1 if s[11] else 0)
    if q.shape[-1] != nq:
        raise RuntimeError(f"the loop's state has {q.shape[-1]} numbers, the step {nq}")
    S0[:, _step.N_S : _step.N_S + nq] = q
    from mjtraction.control.devices import N_CHANNELS

    bases = np.zeros((n, N_CHANNELS), dtype=np.uint64)
    if loop.devices:
        bases[:] = loop.sensors.noise_bases()
    return dict(S0=S0, P=P, K=K, bases=bases, xs=np.asarray(xs, float), ss=np.asarray(ss, float))
