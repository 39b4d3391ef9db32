"""The MuJoCo cart's closed loop compiled by numba: the same step, without Python per step.

:meth:`Cart.run() <mjtraction.engines.cart.Cart.run>` steps the closed loop from Python:
about 4 µs of interpreter work around every 3 µs ``mj_step``. This module compiles that loop
(law, observer, traction, friction state, logging) into one numba function that calls
MuJoCo's C ``mj_step`` directly, for the cases whose pieces are all scalar kernels: the
built-in friction models (their ``force_kernel``/``advance_kernel``), the paper's memoryless
laws (``Controller.kernel``) and the slip observer (``SlipObserver.kernel``). The kernels are
the ones the Python path calls, so the models are still defined once; the loop itself
mirrors ``Cart._steps`` statement for statement, and tests/test_compiled.py checks that the
two give bit-identical trajectories, divergence times included.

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

Compiling takes about a second per structure (friction class, law, observer, contact);
the loop is generated per structure from the template :mod:`.cart_loop` and cached on
disk (:mod:`.codegen`), so a later process loads it in a fraction of that. Kernels without
an importable module file (``__main__``, a notebook, a closure) compile in-process only.
``Cart`` compiles only where it pays (``compiled`` option: None = once the structure has
run :data:`AUTO_STEPS` physics steps in this process, True = always, False = never).
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import llvmlite.binding as llvm
import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from mjtraction.engines import callback, codegen
from mjtraction.engines.paths import COMPILED, PYTHON, check_compiled, python_reason, warn_slow
from mjtraction.jitable import numba as register_model_helpers

register_model_helpers()  # mjtraction.jitable: before anything here compiles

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

# Integer slots of the loop's state array (floats; k < 2**53).
K, Z, U, W, VH, PHASE, HOLD, A, J = range(9)
# Status codes of one call.
RUNNING, DIVERGED = 0, 1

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
    """What keeps ``loop`` (a ClosedLoop) from being compiled from its scalar kernels, the
    same for every compiled MuJoCo loop (None: nothing). friction: whether the friction
    model is ours to compile (False on native contact, where MuJoCo computes it)."""
    if loop.extended or loop.devices:
        return "the road, grade, resistance, brake, sensors, actuator or estimator are not compiled"
    if friction:
        fr = loop.friction
        if not fr._kernel_path():
            return f"friction {type(fr).__name__} is not defined by scalar kernels"
        if fr.n_states > 1:
            return f"friction {fr.name} has more than one state"
    if loop.controller.kernel() is None:
        return f"controller {type(loop.controller).__name__} has no law kernel (or a state)"
    if loop.observer is not None and loop.observer.kernel() is None:
        return f"observer {type(loop.observer).__name__} has no kernels"
    return None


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
    loop = cart.loop
    injected = cart.contact == "injected"
    fr, obs = loop.friction, loop.observer
    return (
        fr.force_kernel.py if injected else None,
        fr.advance_kernel.py if injected and fr.n_states else None,
        loop.controller.kernel()[0],
        None if obs is None else obs.kernel()[3],
        injected,
        loop.controller.uses_slip,
        bool(np.any(loop.dk != 0)),
    )


def is_built(k: tuple) -> bool:
    """True when the loop of structure ``k`` (:func:`key`) is compiled in this process."""
    return k in _loops


def tally(k: tuple, steps: int) -> int:
    """Add ``steps`` Python-path physics steps of structure ``k``; the total so far."""
    with _lock:
        _tallies[k] = _tallies.get(k, 0) + steps
        return _tallies[k]


def build(cart: Any) -> tuple[Callable[..., int], tuple]:
    """The compiled loop for ``cart``'s structure and the arguments that do not change.

    Returns (fn, args): ``fn(*args, st, log, n)`` steps at most n physics steps (to the
    next multiple of :data:`CHUNK`), updating the state array ``st`` and the log in place,
    and returns RUNNING or DIVERGED (st then holds the state that ran away).
    """
    loop = cart.loop
    fr, obs = loop.friction, loop.observer
    f_params = fr.params() if cart.contact == "injected" else ()
    law_params = loop.controller.kernel()[1]
    if obs is not None:
        K1, K2, oc, _, o_params = obs.kernel()
        o_dt = loop.sample_dt
        o_dk = float(obs._dk(o_dt))
    else:
        K1 = K2 = oc = o_dt = o_dk = 0.0
        o_params = ()
    k = key(cart)
    with _lock:
        run = _loops.get(k)
        if run is None:
            _load()
            run = _loops[k] = _make(*k)
    d, m = cart.data, cart.model
    u_max = loop.controller.u_max
    ints = np.array(
        [cart._ix, cart._iv, cart._iw, cart._act, cart.control_every, cart.output_every],
        dtype=np.int64,
    )
    consts = np.array(
        [
            cart.r,
            cart.mass,
            1.0 / cart.mass,
            1.0 / (cart.torque_per_u * cart.c),
            cart.torque_per_u,
            m.opt.timestep,
            cart._ctrl_lo,
            cart._ctrl_hi,
            float(loop.dk),
            loop.x_r,
            math.inf if u_max is None else u_max,
            K1,
            K2,
            oc,
            o_dt,
            o_dk,
        ]
    )
    args = (
        m._address,
        d._address,
        d.qpos,
        d.qvel,
        d.ctrl,
        d.qfrc_applied,
        d.qfrc_constraint,
        ints,
        consts,
        tuple(float(p) for p in f_params),
        tuple(float(p) for p in law_params),
        tuple(float(p) for p in o_params),
    )
    return run, args


def wanted(cart: Any, steps: int) -> bool:
    """Whether ``cart.run()`` of ``steps`` physics steps goes compiled (its ``compiled``
    option; never while a foreign passive callback is installed: it would act on the cart,
    which only the Python path's dispatcher prevents)."""
    if cart._compiled is False or callback.foreign():
        return False
    k = cart._compiled_key
    return bool(cart._compiled or is_built(k) or tally(k, steps) >= AUTO_STEPS)


def run(cart: Any, steps: int, n: int) -> np.ndarray:
    """``steps`` closed-loop physics steps of ``cart`` compiled; its log (6, n) of x, v, v_s,
    u, f, v̂_s. The cart's loop state is updated as the Python path would; MuJoCo's warnings
    are checked every :data:`CHUNK` steps and divergence raised by the cart's own methods."""
    s = cart._s
    fn, args = build(cart)
    st = np.array([s.k, s.z, s.u, s.w, s.v_s_hat, s.phase, s.hold, s.a, 0.0])
    log = np.empty((6, n))
    with callback.silenced(cart.data):
        left = steps
        while left > 0:
            k = int(st[K])
            status = fn(*args, st, log, left)
            left -= int(st[K]) - k
            s.k, s.phase = int(st[K]), int(st[PHASE])
            s.z, s.u, s.w, s.v_s_hat = float(st[Z]), float(st[U]), float(st[W]), float(st[VH])
            s.hold, s.a = float(st[HOLD]), float(st[A])
            if status == DIVERGED:
                cart._runaway(s.k)  # raises Diverged (or SimulationError: NaN or inf)
                raise RuntimeError("the compiled loop saw a runaway that the cart does not")
            if s.k % CHUNK == 0:
                cart._check_warnings(cart._warn, s.k)
        cart._check_warnings(cart._warn, s.k)
    return log


_TEMPLATE = Path(__file__).with_name("cart_loop.py")


def _make(force, advance, law, o_force, injected, uses_slip, stick) -> Callable[..., int]:
    """The loop of one structure (the key of :func:`build`): :mod:`.cart_loop`
    specialised, compiled or loaded from the disk cache (:mod:`.codegen`)."""
    src = codegen.specialise(
        _TEMPLATE,
        dict(
            HAS_OBS=o_force is not None,
            HAS_ADV=advance is not None,
            INJECTED=bool(injected),
            USES_SLIP=bool(uses_slip),
            STICK=bool(stick),
        ),
    )
    kernels = dict(
        _force_py=force if injected else _no_force,
        _adv_py=_no_advance if advance is None else advance,
        _law_py=law,
        _obs_py=_no_force if o_force is None else o_force,
    )
    return codegen.load("cartloop", src, kernels).run


def _no_force(v_s, z, v, hold):
    """Stands in for a missing force kernel (native contact, no observer): never used."""
    return 0.0


def _no_advance(v_s, z, dt):
    """Stands in for a static model's state step: the state stays."""
    return z
