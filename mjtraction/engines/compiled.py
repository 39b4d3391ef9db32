"""The MuJoCo cart's closed loop compiled by numba: the same step, without Python per step.

:meth:`Cart.run() <mjtraction.engines.cart.Cart.run>` steps the closed loop from Python:
about 4 µs of interpreter work around every 3 µs ``mj_step``. This module runs the loop
(sensors, law, observer, actuator, traction with the road and brake, friction state,
logging) as one numba function that calls MuJoCo's C ``mj_step`` directly, for the cases
whose pieces all have kernels (:func:`mjtraction.closedloop.compile.obstacle`: by
capability). The step is the scalar step :mod:`mjtraction.closedloop.step`, generated for
the case's structure, with this module's one-cart loop (``_CART_LOOP``) appended; the
kernels are the ones the Python path calls, and tests/test_compiled.py and
tests/test_step.py check that the two give bit-identical trajectories, divergence times
included.

One difference in *how* the traction reaches MuJoCo: the compiled loop writes it into
``qfrc_applied`` before each ``mj_step`` instead of adding it in the passive callback. With
the Euler and implicitfast integrators the force enters the step at the same state and
MuJoCo sums qfrc_smooth = (qfrc_passive − qfrc_bias) + qfrc_applied + ..., so f − b and
−b + f are the same floating-point number: bit-identical (tested). Under RK4 the callback
re-evaluates the force at every stage, so RK4 stays on the Python path. A compiled run
installs no callback at all; while it runs, the cart's entry in the callback registry is
silenced (another thread's cart may install the dispatcher meanwhile), and a run does not
start compiled while a foreign passive callback is installed (it would act on this cart).
``qfrc_applied`` is what it was before the run when the run ends, also on error.

Compiling takes seconds per structure (friction class, law, observer, devices, road,
contact); the generated source is cached on disk (:mod:`.codegen`), so a later process
loads it in a fraction of that. Kernels without an importable module file (``__main__``,
a notebook, a closure) compile in-process only. ``Cart`` compiles only where it pays
(``compiled`` option: None = once the structure has run :data:`AUTO_STEPS` physics steps
in this process, True = always, False = never).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from mjtraction.closedloop import step as _step
from mjtraction.closedloop.compile import kernels, lane_rows, obstacle, step_source, structure
from mjtraction.engines import callback, codegen
from mjtraction.engines.paths import COMPILED, PYTHON, check_compiled, python_reason, warn_slow
from mjtraction.scalar.jit import numba as register_model_helpers

register_model_helpers()  # mjtraction.scalar.jit: before anything here compiles

__all__ = [
    "AUTO_STEPS",
    "CHUNK",
    "build",
    "decide",
    "is_built",
    "key",
    "path_fields",
    "run",
    "tally",
    "wanted",
    "why_not",
]

AUTO_STEPS = 200_000
"""Physics steps of one structure after which ``compiled=None`` compiles its loop: at about
4 µs saved per step, about where a one-second compilation has paid for itself."""

CHUNK = 64
"""Physics steps per call of the compiled loop; between calls the cart checks MuJoCo's
warning counters (every 64 steps, as the Python path does)."""

# Status codes of one call.
RUNNING, DIVERGED, FAILED_LAW, FAILED_FRICTION = 0, 1, 2, 3

_lib = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
_loaded = False
_lock = threading.Lock()
_loops: dict[tuple, Callable[..., int]] = {}
_tallies: dict[tuple, int] = {}


def _load() -> None:
    """Make MuJoCo's C library's symbols visible to numba's linker (once)."""
    global _loaded
    if not _loaded:
        if not os.path.exists(_lib):
            raise RuntimeError(f"MuJoCo's library is not at {_lib}: the compiled loop needs it")
        llvm.load_library_permanently(_lib)
        _loaded = True


def void_md(name: str) -> Any:
    """A numba intrinsic calling MuJoCo's ``void name(const mjModel*, mjData*)`` on the
    addresses of an mjModel and an mjData (``._address``)."""

    @intrinsic
    def call(typingctx, m, d):
        sig = types.void(types.intp, types.intp)

        def codegen(context, builder, signature, args):
            ptr = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
            fn = builder.module.globals.get(name) or ir.Function(builder.module, fnty, name)
            builder.call(fn, [builder.inttoptr(a, ptr) for a in args])
            return context.get_dummy_value()

        return sig, codegen

    return call


_mj_step = void_md("mj_step")


def kernel_obstacle(loop: Any, friction: bool = True) -> str | None:
    """What keeps ``loop`` (a ClosedLoop) from being compiled from its kernels, the same for
    every compiled MuJoCo loop (None: nothing): :func:`mjtraction.closedloop.compile.obstacle`.
    friction: whether the friction model is ours to compile (False on native contact, where
    MuJoCo computes it; its road and brake then run in Python)."""
    if not friction and loop.extended:
        return "native contact's road, grade, resistance or brake run in Python"
    return obstacle(loop, friction=friction)


def why_not(cart: Any) -> str | None:
    """Why ``cart``'s closed loop cannot run compiled (None: it can)."""
    if cart.model.opt.integrator not in (
        mujoco.mjtIntegrator.mjINT_EULER,
        mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    ):
        return "the integrator is not Euler or implicitfast (RK4 evaluates the callback per stage)"
    if cart.contact == "native" and cart.native.friction_ceiling > 0.0:
        return "native contact's per-step friction reference (friction_ceiling > 0) runs in Python"
    return kernel_obstacle(cart.loop, friction=cart.contact == "injected")


def decide(loop: Any, why: str | None, compiled: bool | None) -> str | None:
    """A cart's ``compiled`` option against its obstacle ``why`` (:func:`why_not`): True is
    refused where it cannot compile, None warns (once per user model class) where it falls
    back; returns the Python path's reason (None: eligible, :func:`path_fields`)."""
    check_compiled(compiled)
    if compiled and why is not None:
        raise ValueError(f"compiled=True, but this cart's loop cannot be compiled: {why}")
    if compiled is None and why is not None:
        warn_slow("the MuJoCo engine", why, loop)
    return why if compiled is not False else python_reason(False, None)


def path_fields(went: bool, why: str | None) -> tuple[str, str]:
    """(path, path_reason) of a cart's run's Trajectory: ``went`` compiled or not;
    ``why``: the Python path's reason from :func:`decide` (None: eligible, not yet paid)."""
    if went:
        return COMPILED, ""
    if why is None:
        why = (
            "a foreign passive callback is installed"
            if callback.foreign()
            else f"compiled=None compiles a structure once it has run {AUTO_STEPS} physics "
            "steps in this process (where a ~1 s compile pays); compiled=True compiles now"
        )
    return PYTHON, why


def key(cart: Any) -> tuple:
    """What the compiled code depends on: the kernels and the branches (not parameters)."""
    injected = cart.contact == "injected"
    return (structure(cart.loop, injected=injected), injected)


def is_built(k: tuple) -> bool:
    """True when the loop of structure ``k`` (:func:`key`) is compiled in this process."""
    return k in _loops


def tally(k: tuple, steps: int) -> int:
    """Add ``steps`` Python-path physics steps of structure ``k``; the total so far."""
    with _lock:
        _tallies[k] = _tallies.get(k, 0) + steps
        return _tallies[k]


def build(cart: Any) -> tuple[Callable[..., int], tuple, int]:
    """The compiled loop for ``cart``'s structure and the arguments that do not change.

    Returns (fn, args, nq): ``fn(*args, S, st, log, n)`` steps at most n physics steps (to
    the next multiple of :data:`CHUNK`), updating the step's state row ``S``
    (:mod:`mjtraction.closedloop.step`), the counters ``st`` (k, phase, samples logged) and
    the log in place, and returns RUNNING, DIVERGED, FAILED_LAW or FAILED_FRICTION; nq: the
    size of the law's and devices' state in S.
    """
    built = cart.__dict__.get("_compiled_built")
    if built is not None:  # the arguments are views of the cart's buffers: built once
        return built
    k = key(cart)
    with _lock:
        run = _loops.get(k)
        if run is None:
            _load()
            src = step_source(k[0]) + _CART_LOOP.replace("{injected}", repr(k[1]))
            run = _loops[k] = codegen.load("cartstep", src, kernels(k[0])).run
    d, m = cart.data, cart.model
    plant = dict(
        mass=np.array([cart.mass]),
        tq=np.array([cart.torque_per_u]),
        c=np.array([cart.c]),
        lo=np.array([cart._ctrl_lo]),
        hi=np.array([cart._ctrl_hi]),
        inertia=np.array([cart.inertia]),
        r=np.array([cart.r]),
    )
    rows = lane_rows(cart.loop, plant, 1, injected=k[1])
    ints = np.array(  # the last: 1 holds the drive torque set before the call (Cart.step)
        [cart._ix, cart._iv, cart._iw, cart._act, cart.control_every, cart.output_every, 0],
        dtype=np.int64,
    )
    flt = np.array([cart.r, m.opt.timestep])
    args = (
        m._address, d._address, d.qpos, d.qvel, d.ctrl, d.qfrc_applied, d.qfrc_constraint,
        d.qfrc_bias, ints, flt, rows["P"][0], rows["K"][0], rows["bases"][0], rows["xs"],
        rows["ss"],
    )  # fmt: skip
    built = cart.__dict__["_compiled_built"] = (run, args, rows["S0"].shape[1] - _step.N_S)
    return built


def wanted(cart: Any, steps: int) -> bool:
    """Whether ``cart.run()`` of ``steps`` physics steps goes compiled (its ``compiled``
    option; never while a foreign passive callback is installed: it would act on the cart,
    which only the Python path's dispatcher prevents)."""
    if cart._compiled is False or callback.foreign():
        return False
    k = cart._compiled_key
    return bool(cart._compiled or is_built(k) or tally(k, steps) >= AUTO_STEPS)


def run(cart: Any, steps: int, n: int, held: bool = False) -> np.ndarray:
    """``steps`` closed-loop physics steps of ``cart`` compiled; its log (6, n) of x, v, v_s,
    u, f, v̂_s. The cart's loop state is updated as the Python path would; MuJoCo's warnings
    are checked every :data:`CHUNK` steps and divergence or failure raised by the cart's own
    methods. held: the drive torque the cart holds (``Cart.step``: ctrl and the hold set
    before) instead of the law's samples; no runaway test, as on the Python path."""
    s = cart._s
    fn, args, nq = build(cart)
    args[8][6] = int(held)
    # the loop's state row (closedloop.step: Z, U, HOLD, A, VH, W, TAU, CAP, then q)
    S = np.zeros(_step.N_S + nq)
    S[: _step.N_S] = (float(s.z), s.u, s.hold, s.a, s.v_s_hat, s.w, s.tau, s.brake)
    q = np.asarray(s.q, dtype=float).ravel() if nq else ()
    nq = len(q)
    if nq:
        S[_step.N_S : _step.N_S + nq] = q
    st = np.array([s.k, s.phase, 0], dtype=np.int64)
    log = np.empty((6, n))
    has_z = cart.loop.n_z
    with callback.silenced(cart.data):
        left = steps
        while left > 0:
            k = int(st[0])
            with callback.steady():  # MuJoCo's C step on this thread, the GIL released
                status = fn(*args, S, st, log, left)
            s.k, s.phase = st[:2].tolist()
            left -= s.k - k
            z, s.u, s.hold, s.a, s.v_s_hat, s.w, s.tau, s.brake = S[: _step.N_S].tolist()
            if has_z:
                s.z = z
            if nq:
                s.q = S[_step.N_S : _step.N_S + nq].reshape(np.shape(s.q)).copy()
            if status == DIVERGED:
                cart._runaway(s.k)  # raises Diverged (or SimulationError: NaN or inf)
                raise RuntimeError("the compiled loop saw a runaway that the cart does not")
            if status == FAILED_LAW:
                cart._failed(s.k, f"{_name(cart.loop.controller, 'control law')} returned {s.u:g}")
            if status == FAILED_FRICTION:
                cart._failed(s.k, f"{_name(cart.loop.friction, 'friction model')} returned {s.a:g}")
            if s.k % CHUNK == 0:
                cart._check_warnings(cart._warn, s.k)
        cart._check_warnings(cart._warn, s.k)
    return log


def _name(piece: Any, what: str) -> str:
    return f"{what} {piece.name or type(piece).__name__}"


# The one-cart loop, appended to the generated step (mjtraction.closedloop.step): the
# step's order on the cart's own MjData, from its present state, at most CHUNK steps a call.
_CART_LOOP = """

from mjtraction.closedloop.loop import RUNAWAY
from mjtraction.engines.compiled import CHUNK, _mj_step

INJECTED = {injected}  # the traction ours (else MuJoCo's contacts)


@numba.njit(cache=CACHE, nogil=True)  # its cache holds the step's and the kernels' code
def run(m, d, qpos, qvel, ctrl, qfrc, qfrc_c, qfrc_bias, ints, flt, P, K, bases, xs, ss,
        S, st, log, n):
    ix, iv, iw, iact, every, out_every = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    held = ints[6] != 0  # the caller's torque, held (no samples, no runaway test)
    r, dt = flt[0], flt[1]
    base_v, base_w = qfrc[iv], qfrc[iw]
    k, phase, j = st[0], st[1], st[2]
    status = 0
    for _i in range(n):
        x, v, om = qpos[ix], qvel[iv], qvel[iw]
        vs = r * om - v
        if not held:
            if stop_code(x, v, vs, RUNAWAY) != 0:
                status = 1
                break
            if phase == 0:
                sample(k * dt, x, v, vs, S, K, P, bases)
                if S[U] - S[U] != 0.0:  # NaN or inf
                    status = 2
                    break
                tau, _req = actuate(S, P)
                ctrl[iact] = tau
            phase = phase + 1 if phase + 1 < every else 0
        if INJECTED:
            # MuJoCo's own passive forces on the cart's joints are zero (cartmodel: no
            # springs, damping or friction loss); qfrc_bias as the passive callback reads it
            a, f_v, f_w = traction(x, v, om, r, S, K, P, xs, ss, 0.0, 0.0, qfrc_bias[iv],
                                   qfrc_bias[iw])
            S[A] = a
            if a - a != 0.0:
                status = 3
                break
            qfrc[iv] = base_v + f_v
            qfrc[iw] = base_w + f_w
        _mj_step(m, d)
        advance(vs, S, K, dt)
        if k % out_every == 0:
            log[0, j] = x
            log[1, j] = v
            log[2, j] = vs
            log[3, j] = S[U]
            log[4, j] = S[A] if INJECTED else qfrc_c[iv] * P[INV_M]
            log[5, j] = S[VH]
            j += 1
        k += 1
        if k % CHUNK == 0:
            break
    if INJECTED:
        qfrc[iv], qfrc[iw] = base_v, base_w
    st[0], st[1], st[2] = k, phase, j
    return status
"""
