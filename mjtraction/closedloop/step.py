"""THE per-step closed loop, scalar: the one definition the compiled loops are generated from.

Plain Python over floats that numba compiles. Not imported as it is:
:func:`mjtraction.closedloop.compile.step_source` writes a copy per *structure* (the block
between ``# <structure>`` and ``# </structure>`` replaced by that structure's constants,
the ``# <adapters>`` block by the calls of its kernels with their arities), and an
engine's lane loop (:mod:`mjtraction.engines.cart_batch_compiled`) is appended to it and
calls these functions once per physics step. numba reads the constants as compile-time
values, so the branches of pieces a structure lacks are compiled away.

The order of one physics step (what every engine does; docs/engines.md):

1. at a control step, :func:`sample`: sensors (quantisation, noise, delay:
   :func:`mjtraction.devices.sense_step`) → the law (its step kernel, or a memoryless law
   kernel) → saturation to ±u_max → the observer's w (eqs. 24-25) → the actuator (lag,
   rate limit: :func:`mjtraction.devices.actuate_step`);
2. then :func:`actuate`: the torque request τ_u·u clamped to the motor's ctrlrange (a
   brake's capacity max(u, 0) instead), hold = τ/(τ_u c);
3. :func:`traction`: the friction force at the state the step starts from, with the road
   (its level profile s(x)·cos θ, rolling resistance and drag), the brake
   (clip(k_b rω, ±B)) and, off the paper's road, hold from MuJoCo's own forces; the
   generalised forces it puts on the slide and the axle;
4. the physics step (the engine's), then :func:`advance`: the friction state z;
5. the runaway test (:func:`stop_code`) before the next step.

Everything that evolves besides the physics is one float64 row ``S`` (slots below, then
the law's, sensors' and actuator's states); every parameter of a lane one float64 row
``P`` (slots below) and one row ``K`` of the kernels' parameters (offsets in the
structure block). The per-case Python path (:class:`mjtraction.engines.cart.Cart`) is the
reference these are tested bit-identical against (tests/test_step.py).
"""

import math

import numba
import numpy as np

from mjtraction.control.observer import slip_estimate, slip_rate
from mjtraction.scalar.jit import numba as _register_helpers

_register_helpers()

# S: the lane's evolving state
Z, U, HOLD, A, VH, W, TAU, CAP, N_S = 0, 1, 2, 3, 4, 5, 6, 7, 8
# P: the lane's constants
(MASS, TQ, C, LO, HI, DK, XR, UMAX, K1, K2, OC, ODK, ODT, INV_TC, INV_M, R_OVER_J, J_OVER_R,
 INV_C, BRAKE_RATE, SAMPLE_DT, V0, BAND, SIGN, SCALE, ROLL_INV_M, ROLL_INV_J, STICK_LEVEL,
 STICK_EPS, STICK_RATE, N_P) = range(30)  # fmt: skip


def _zero(*args):
    """A default kernel (the template imported on its own)."""
    return 0.0


# HAS_OBS: a slip observer; HAS_ADV: a friction state; STICK: a stick correction (dk);
# USES_SLIP: the law reads v_s; STATEFUL: the law is a step kernel (else memoryless);
# DEVICES: sensors/actuator (the law reads rω − v as measured); ACT: a non-ideal actuator;
# BRAKING: the law commands a brake; EXTENDED: a road or a brake (hold from MuJoCo's
# forces); RESISTS: rolling resistance or drag. Q0, QS, QA: where the law's, the sensors'
# and the actuator's states start in S; NQL, NQS: their sizes; *P0: offsets in K.
# <structure>
HAS_OBS, HAS_ADV, STICK, USES_SLIP, STATEFUL = False, False, False, False, False
DEVICES, ACT, BRAKING, EXTENDED, RESISTS = False, False, False, False, False
Q0, NQL, QS, NQS, QA = 8, 0, 8, 0, 8
SP0, NSP, AP0, RS0, RR0 = 0, 0, 0, 0, 0
CACHE = False
_force_py = _adv_py = _law_py = _obs_py = _zero
_sense_py = _act_py = _scale_py = _resist_py = _zero
# </structure>

_force = numba.njit(nogil=True)(_force_py)
_adv = numba.njit(nogil=True)(_adv_py)
_law = numba.njit(nogil=True)(_law_py)
_obs = numba.njit(nogil=True)(_obs_py)
_sense = numba.njit(nogil=True)(_sense_py)
_act = numba.njit(nogil=True)(_act_py)
_scale = numba.njit(nogil=True)(_scale_py)
_resist = numba.njit(nogil=True)(_resist_py)


# The kernels called with their parameters from K (generated: their arities).
# <adapters>
@numba.njit(nogil=True)
def _F(K, v_s, z, v, hold):
    return 0.0


@numba.njit(nogil=True)
def _FS(K, s, v_s, z, v, hold):
    return 0.0


@numba.njit(nogil=True)
def _ADV(K, v_s, z, dt):
    return z


@numba.njit(nogil=True)
def _LAW(K, t, x_r, x, v, v_s, q, dt):
    return 0.0


@numba.njit(nogil=True)
def _OBS(K, v_s, z, v, hold):
    return 0.0


# </adapters>


@numba.njit(nogil=True)
def sample(t, x, v, vs, S, K, P, bases):
    """One control sample at time t [s] from the true state (x, v, v_s): S[U] the command
    (after saturation and the actuator), S[VH] the observer's estimate, the law's, the
    sensors' and the actuator's states and S[W] advanced. Returns the law's raw output
    (for the caller's NaN test)."""
    if DEVICES:
        k = np.uint64(round(t / P[SAMPLE_DT]))
        xm, vm, wm = _sense(K[SP0 : SP0 + NSP], bases, k, x, v, vs + v, S[QS : QS + NQS])
        vsm = wm - vm
    else:
        xm, vm, vsm = x, v, vs
    if HAS_OBS:
        vh = slip_estimate(P[K1], P[K2], xm, vm, S[W])
        seen = vh
    else:
        vh = math.nan
        seen = vsm if USES_SLIP else 0.0
    raw = _LAW(K, t, P[XR], xm, vm, seen, S[Q0 : Q0 + NQL], P[SAMPLE_DT])
    um = P[UMAX]
    u = -um if raw < -um else (um if raw > um else raw)
    if HAS_OBS:
        a_hat = _OBS(K, vh, 0.0, vm, u / P[OC] + P[ODK] * vh)
        S[W] = S[W] + P[ODT] * slip_rate(P[OC], P[K1], P[K2], vm, u, a_hat)
    if ACT:
        u = _act(K[AP0 : AP0 + 2], u, S[QA : QA + 1])
    S[U] = u
    S[VH] = vh
    return raw


@numba.njit(nogil=True)
def actuate(S, P):
    """The command S[U] onto the plant after a sample: the drive torque τ [N m] clamped to
    the ctrlrange (a brake: its capacity max(u, 0) in S[CAP], no drive), hold = τ/(τ_u c).
    Returns (τ, the request τ_u·u before the clamp)."""
    u = S[U]
    if BRAKING:
        S[CAP] = u if u > 0.0 else 0.0
        req = 0.0
    else:
        req = P[TQ] * u
    lo, hi = P[LO], P[HI]
    tau = lo if req < lo else (hi if req > hi else req)
    S[TAU] = tau
    S[HOLD] = tau * P[INV_TC]
    return tau, req


@numba.njit(nogil=True)
def traction(x, v, om, r, S, K, P, xs, ss, passive_v, passive_w, bias_v, bias_w):
    """The traction per unit mass a [m/s²] at the state the step starts from (x, v, ω) and
    the generalised forces (slide [N], axle [N m]) the step adds: +m a − m e and
    −(r m a + (J/r) b) (e: resistance, b: the brake). Off the paper's road hold is the
    traction that keeps v_s constant under MuJoCo's own forces (``passive_*``, ``bias_*``:
    qfrc_passive and qfrc_bias as the step's passive callback would read them)."""
    mass = P[MASS]
    if EXTENDED:
        w_r = r * om
        e = _resist(K[RR0 : RR0 + 6], v) if RESISTS else 0.0
        b = 0.0
        if BRAKING:
            cap = S[CAP]
            b = P[BRAKE_RATE] * w_r
            b = -cap if b < -cap else (cap if b > cap else b)
        acc_v0 = (passive_v - bias_v) * P[INV_M] - e
        acc_w0 = (S[TAU] + passive_w - bias_w) * P[R_OVER_J] - b
        hold = (acc_w0 - acc_v0) * P[INV_C]
        sc = _scale(x, xs)  # the profile's s(x) (its kernel, params xs), × cos θ on a grade
        if K[RS0 + 4] == 0.0:
            sc = sc * K[RS0 + 5]
        vs = w_r - v
        a = _FS(K, sc, vs, S[Z], v, hold + P[DK] * vs if STICK else hold)
        f = mass * a
        return a, f - mass * e, -(r * f + P[J_OVER_R] * b)
    vs = r * om - v
    hold = S[HOLD]
    a = _F(K, vs, S[Z], v, hold + P[DK] * vs if STICK else hold)
    f = mass * a
    return a, f, -r * f


@numba.njit(nogil=True)
def advance(vs, S, K, dt):
    """The friction state one physics step dt [s] later, with the slip the force saw."""
    if HAS_ADV:
        S[Z] = _ADV(K, vs, S[Z], dt)


@numba.njit(nogil=True)
def stop_code(x, v, vs, bound):
    """0: running; 1: past the bound (diverged); 3: NaN or inf (failed)."""
    if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(vs)):
        return 3
    if not (abs(x) < bound and abs(v) < bound and abs(vs) < bound):
        return 1
    return 0
