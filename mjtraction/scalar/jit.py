"""numba's ``register_jitable`` without importing numba until something is compiled.

The models' scalar helpers (friction laws, the control laws' saturation, the observer's
estimate) are plain Python functions that compiled code must also be able to call:
numba.extending.register_jitable marks them so. Importing numba costs a process about
65 MB and 0.3 s (it loads llvmlite's LLVM), which a process that never compiles need not
pay: a video renderer replaying a Trajectory (scripts/bench_video.py --memory), or a user
of the plain-Python paths.

So the model modules decorate with :func:`register_jitable` from here, which records the
function, and every module that compiles gets numba from :func:`numba`, which imports it
and registers what was recorded (and, from then on, registers at once). Registration is
all register_jitable does at decoration time (an ``overload`` of the function for numba's
typing), so doing it later, before the first compilation, is the same. Code outside this
package that compiles its own functions calling these helpers calls :func:`numba` first
(or imports any compiling module of this package, which does).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any, NamedTuple, TypeVar

import numpy as np

__all__ = [
    "StepKernel",
    "clip",
    "cos",
    "exp",
    "log",
    "numba",
    "register_jitable",
    "select",
    "sin",
    "sqrt",
    "tanh",
]

F = TypeVar("F", bound=Callable[..., Any])

_pending: list[Callable[..., Any]] = []
_twins: list[tuple[Callable[..., Any], Callable[..., Any], int]] = []
_registered = False
_lock = threading.Lock()


def register_jitable(fn: F) -> F:
    """Decorator: ``fn`` unchanged, callable from numba-compiled code once :func:`numba` ran."""
    with _lock:
        if not _registered:
            _pending.append(fn)
            return fn
    from numba.extending import register_jitable as now

    return now(fn)


def numba() -> Any:
    """The numba module, with every function decorated by :func:`register_jitable` registered."""
    global _registered
    import numba as nb
    from numba.extending import register_jitable as now

    with _lock:
        if not _registered:
            for fn in _pending:
                now(fn)
            _pending.clear()
            from numba.extending import overload

            for fn, scalar, nargs in _twins:
                overload(fn, jit_options={"nogil": True})(_scalar_impl(scalar, nargs))
            _twins.clear()
            _registered = True
    return nb


def _scalar_impl(scalar: Callable[..., Any], nargs: int) -> Callable[..., Any]:
    if nargs == 1:

        def impl1(x):  # unannotated: numba compares it with the typer's signature
            return scalar(x)

        return lambda x: impl1

    def impl3(c, a, b):
        return scalar(c, a, b)

    return lambda c, a, b: impl3


def _twin(
    scalar: Callable[..., Any], lanes: Callable[..., Any], nargs: int = 1
) -> Callable[..., Any]:
    """One elementary function for the step kernels: ``scalar`` (``math``'s, libm) on
    floats, ``lanes`` (NumPy's ufunc) where an argument is an array, and ``scalar`` again in
    compiled code, so the per-case Python path and the compiled loops compute the same
    double (NumPy's float64 ``tanh``, and on AVX-512 machines its ``sin``/``cos``/``log``,
    are not libm's to the last bit)."""

    if nargs == 1:

        def fn(x: Any) -> Any:
            return scalar(x) if isinstance(x, float | int) else lanes(x)

    else:

        def fn(c: Any, a: Any, b: Any) -> Any:  # type: ignore[misc]
            if isinstance(c, bool | np.bool_) and isinstance(a, float | int):
                if isinstance(b, float | int):
                    return scalar(c, a, b)
            return lanes(c, a, b)

    fn.__name__ = fn.__qualname__ = scalar.__name__.strip("_")
    fn.__doc__ = scalar.__doc__
    with _lock:
        registered = _registered
        if not registered:
            _twins.append((fn, scalar, nargs))
    if registered:
        from numba.extending import overload

        overload(fn, jit_options={"nogil": True})(_scalar_impl(scalar, nargs))
    return fn


@register_jitable
def _select(c: Any, a: Any, b: Any) -> Any:
    """np.where(c, a, b) of floats."""
    return a if c else b


sin = _twin(math.sin, np.sin)
cos = _twin(math.cos, np.cos)
log = _twin(math.log, np.log)
sqrt = _twin(math.sqrt, np.sqrt)
exp = _twin(math.exp, np.exp)
tanh = _twin(math.tanh, np.tanh)
select = _twin(_select, np.where, 3)


@register_jitable
def clip(a, lo, hi):
    """np.clip(a, lo, hi) on floats, arrays and in compiled code (NaN stays NaN)."""
    return np.minimum(np.maximum(a, lo), hi)


class StepKernel(NamedTuple):
    """A stateful piece's compiled capability: ``fn(p, ..., q, ...)`` a plain scalar
    function (numba-compilable, and the piece's Python method calls it: one definition),
    ``params`` its parameters (floats, or (N,) arrays on lane models; the compiled loops
    pass them as one float64 row ``p``), ``n_state`` the length of its float64 state ``q``
    (updated in place). Each piece documents its fn's signature."""

    fn: Callable[..., Any]
    params: tuple
    n_state: int
