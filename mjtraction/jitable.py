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

import threading
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["numba", "register_jitable"]

F = TypeVar("F", bound=Callable[..., Any])

_pending: list[Callable[..., Any]] = []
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
            _registered = True
    return nb
