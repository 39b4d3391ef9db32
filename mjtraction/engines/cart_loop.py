"""The per-case MuJoCo closed loop for numba: the template :mod:`.compiled` compiles.

Not used as it is: :func:`.compiled.build` writes a copy of this file per structure
(:func:`.codegen.specialise`: the structure block below replaced by that structure's
constants) and runs it with its kernels bound (``_force_py``, ``_adv_py``, ``_law_py``,
``_obs_py``: plain Python scalar functions, compiled here by ``numba.njit``) and ``CACHE``
(:func:`.codegen.load`). numba reads the constants as compile-time values, so a branch of
a structure that lacks the piece is compiled away.

:func:`run` mirrors ``Cart._steps`` statement for statement (see :mod:`.compiled`).
Imports are absolute: the copy lives outside the package.
"""

from __future__ import annotations

import numba

from mjtraction.closedloop import RUNAWAY
from mjtraction.control.observer import slip_estimate, slip_rate
from mjtraction.engines.compiled import (
    CHUNK,
    DIVERGED,
    HOLD,
    PHASE,
    RUNNING,
    VH,
    A,
    J,
    K,
    U,
    W,
    Z,
    _mj_step,
)


def _zero(*args):
    """A default kernel (the template imported on its own)."""
    return 0.0


# HAS_OBS: an observer; HAS_ADV: a friction state (its advance kernel); INJECTED: the
# traction ours (else MuJoCo's contacts); USES_SLIP: the law reads v_s; STICK: a stick
# correction (dk != 0)
# <structure>
HAS_OBS, HAS_ADV, INJECTED, USES_SLIP, STICK = True, True, True, False, False
CACHE = False
_force_py = _adv_py = _law_py = _obs_py = _zero
# </structure>

_force = numba.njit(_force_py)
_adv = numba.njit(_adv_py)
_law = numba.njit(_law_py)
_obs = numba.njit(_obs_py)


@numba.njit(cache=CACHE)
def run(m, d, qpos, qvel, ctrl, qfrc, qfrc_c, ints, consts, fp, lp, op, st, log, n):
    ix, iv, iw, iact, every, out_every = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    r, mass, inv_m, inv_tc, tq, dt = (
        consts[0],
        consts[1],
        consts[2],
        consts[3],
        consts[4],
        consts[5],
    )
    lo, hi, dk, x_r, u_max = consts[6], consts[7], consts[8], consts[9], consts[10]
    K1, K2, oc, o_dt, o_dk = consts[11], consts[12], consts[13], consts[14], consts[15]
    base_v, base_w = qfrc[iv], qfrc[iw]
    k, z, u, w, vh = int(st[K]), st[Z], st[U], st[W], st[VH]
    phase, hold, a, j = int(st[PHASE]), st[HOLD], st[A], int(st[J])
    req = 0.0
    status = RUNNING
    for _i in range(n):
        x, v = qpos[ix], qvel[iv]
        v_s = r * qvel[iw] - v
        if not (abs(x) < RUNAWAY and abs(v) < RUNAWAY and abs(v_s) < RUNAWAY):
            status = DIVERGED
            break
        if phase == 0:
            if HAS_OBS:
                vh = slip_estimate(K1, K2, x, v, w)
                u = _law(*lp, x_r, x, v, vh)
            else:
                seen = v_s if USES_SLIP else 0.0
                u = _law(*lp, x_r, x, v, seen)
            u = -u_max if u < -u_max else (u_max if u > u_max else u)
            if HAS_OBS:
                o_hold = u / oc + o_dk * vh
                a_hat = _obs(*op, vh, 0.0, v, o_hold)
                w = w + o_dt * slip_rate(oc, K1, K2, v, u, a_hat)
            req = tq * u
        phase = phase + 1 if phase + 1 < every else 0
        if phase == 1 or every == 1:
            tau = lo if req < lo else (hi if req > hi else req)
            ctrl[iact] = tau
            hold = tau * inv_tc
        if INJECTED:
            held = hold + dk * v_s if STICK else hold
            a = _force(*fp, v_s, z, v, held)
            f = mass * a
            qfrc[iv] = base_v + f
            qfrc[iw] = base_w - r * f
        _mj_step(m, d)  # numba intrinsic on the two addresses
        if HAS_ADV:
            z = _adv(*fp, v_s, z, dt)
        if k % out_every == 0:
            log[0, j] = x
            log[1, j] = v
            log[2, j] = v_s
            log[3, j] = u
            log[4, j] = a if INJECTED else qfrc_c[iv] * inv_m
            log[5, j] = vh
            j += 1
        k += 1
        if k % CHUNK == 0:
            break
    if INJECTED:
        qfrc[iv], qfrc[iw] = base_v, base_w
    st[K], st[Z], st[U], st[W], st[VH] = k, z, u, w, vh
    st[PHASE], st[HOLD], st[A], st[J] = phase, hold, a, j
    return status
