"""Which path ran, and why: the ``path`` and ``path_reason`` every result records.

Each engine runs a case on its compiled path (numba, from the models' scalar kernels) or on
its Python path (NumPy, SciPy, or the models' own methods), never silently: every
:class:`~mjtraction.case.Trajectory` and :class:`~.batching.BatchResult` carries
``path`` (:data:`COMPILED` or :data:`PYTHON`; :data:`MIXED` for a batch whose structure
groups took different paths) and ``path_reason`` (empty on the compiled
path; otherwise the missing piece, e.g. "friction LaggedTraction is not defined by scalar
kernels", or "compiled=False"). A model of yours (a class defined outside mjtraction) that
forces the Python path where ``compiled=None`` gets one :class:`~mjtraction.errors.SlowPathWarning`
per class per process, naming the method to write (:func:`warn_slow`).

Eligibility is decided by capability (a kernel present, no NumPy method overriding it:
``FrictionModel.defined_by_kernels``, ``Controller.kernel``, ``SlipObserver.kernel``), never
by exact type, so ``class MyCoulomb(Coulomb): pass`` keeps every compiled path.
"""

from __future__ import annotations

import os
import sys
import threading
import warnings
from types import FrameType
from typing import Any

from mjtraction.control.laws import Controller
from mjtraction.errors import NativeFrictionWarning, SlowPathWarning
from mjtraction.friction import Coulomb, FrictionModel

__all__ = [
    "COMPILED",
    "MIXED",
    "PYTHON",
    "check_compiled",
    "combine",
    "python_reason",
    "warn_native_friction",
    "warn_slow",
]

COMPILED, PYTHON, MIXED = "compiled", "python", "mixed"

_lock = threading.Lock()
_warned: set[tuple[str, type]] = set()


_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


def _user_level() -> int:
    """The ``stacklevel`` that points a warning issued by this module's caller at the first
    frame outside mjtraction (the user's call), however deep the engine's call chain."""
    frame: FrameType | None = sys._getframe(1)  # the function calling warnings.warn
    level = 1
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1
    return level


def check_compiled(compiled: Any) -> bool | None:
    """The ``compiled`` option, refused unless None, True or False."""
    if compiled not in (None, True, False) or not isinstance(compiled, bool | None):
        raise ValueError(f"compiled must be None, True or False, got {compiled!r}")
    return compiled


def python_reason(compiled: bool | None, reason: str | None) -> str:
    """The path_reason of a Python run: the missing piece, or that it was asked for."""
    if compiled is False:
        return "compiled=False"
    return reason or "no compiled form"


def _own(obj: Any) -> bool:
    """True for an instance of a class defined outside mjtraction (a user's model)."""
    mod = type(obj).__module__
    return obj is not None and not (mod == "mjtraction" or mod.startswith("mjtraction."))


def _hint(piece: Any, reason: str) -> str:
    """What to write so that ``piece`` runs compiled."""
    name = type(piece).__name__
    if isinstance(piece, FrictionModel) and "more than one state" in reason:
        return f"the compiled paths take friction models of at most one state ({name} has more)"
    if isinstance(piece, FrictionModel):
        return (
            f"define {name}.force_kernel and {name}.kernel_fields (and dz_kernel, "
            "advance_kernel with a state) instead of overriding force/dz/advance"
        )
    if isinstance(piece, Controller):
        if piece.sampled or type(piece).update is not Controller.update:
            return (
                f"{name} has a state (update): a stateful law has no compiled form on this "
                "engine yet"
            )
        return f"define {name}.law_kernel and {name}.kernel_fields instead of overriding law"
    return f"define {name}'s kernels as SlipObserver does (kernel())"


def warn_slow(engine: str, reason: str, loop: Any) -> None:
    """One SlowPathWarning per model class per process when a user's model (friction, law
    or observer of ``loop``, named in ``reason``) keeps ``engine`` off its compiled path.
    Built-in pieces without a compiled form (roads, devices, stateful built-in laws) only
    get the result's path_reason."""
    for piece in (loop.friction, loop.controller, loop.observer):
        if not _own(piece):
            continue
        cls = type(piece)
        if cls.__name__ not in reason and getattr(piece, "name", None) not in reason.split():
            continue
        if not _first(("slow", cls)):
            return
        warnings.warn(
            f"{engine}: {reason}, so it runs on the Python path (slower). {_hint(piece, reason)} "
            "(see docs/engines.md, 'Writing your own model') to run on the compiled path; "
            "compiled=False chooses the Python path without this warning",
            SlowPathWarning,
            stacklevel=_user_level(),
        )
        return


def _first(key: tuple) -> bool:
    """True the first time ``key`` is asked for in this process (thread-safe): warn once."""
    with _lock:
        if key in _warned:
            return False
        _warned.add(key)
        return True


def warn_native_friction(case: Any, contact: str) -> None:
    """Once per friction class per process: native contact ignores ``case``'s own friction
    (other than the default, Coulomb at the plant's g·μmax); nothing for other contacts."""
    friction = case.friction
    if contact != "native" or friction == Coulomb(level=case.plant.g_mu_max):
        return
    cls = type(friction)
    if not _first(("native", cls)):
        return
    warnings.warn(
        f"contact='native' uses MuJoCo's own contact friction (μ = g_mu_max / g); the case's "
        f"friction {cls.__name__} ({friction!r}) is ignored. Use contact='injected' to "
        "simulate it",
        NativeFrictionWarning,
        stacklevel=_user_level(),
    )


def combine(paths: list[tuple[str, str]]) -> tuple[str, str]:
    """One (path, path_reason) for a batch of structure groups: the groups' path if they
    share one, else :data:`MIXED`; the reasons of the groups not compiled, each once."""
    kinds = {p for p, _ in paths}
    reasons: list[str] = []
    for p, r in paths:
        if p != COMPILED and r not in reasons:
            reasons.append(r)
    return (kinds.pop() if len(kinds) == 1 else MIXED), "; ".join(reasons)
