"""MuJoCo's passive-force callback, shared safely by every cart in the process.

``mujoco.set_mjcb_passive`` is process-global: one function for every model and data. So
mjtraction installs one *dispatcher* that looks the MjData it is called with up in a
registry of live carts and calls that cart's own traction function; data it does not know
(another library's) go to the callback that was installed before, if any. Two carts stepped
in two threads therefore each get their own friction, and a cart's friction never lands on
another model.

The dispatcher is installed only while some cart is stepping (inside :func:`shared`), and
the previous callback is put back when the last one stops: two things must not run while a
Python callback is installed, compiling a model (the compiler calls mj_forward on a model
that has no Python wrapper yet, and the bindings raise) and ``mujoco.batch`` (its C threads
cannot call Python). mjtraction runs both inside :func:`exclusive`, which waits until no cart
is inside a step, so the two never overlap: concurrent use is correct (or waits), never
silently wrong. A thread that calls MuJoCo's C step itself with the GIL released (the
compiled loops) steps inside :func:`steady`: MuJoCo reads the callback pointer on that
thread while Python runs on others, and a callback set or unset in the middle of its step
would reach the bindings' trampoline with no Python function behind it (the bindings then
call ``mju_error``, which ends the process). So the callback is changed only when no steady
block is in flight, and steady blocks wait while a change is pending. (Code of one's own
that compiles a model in one thread while a cart steps in another gets MuJoCo's error, not
a wrong result.) An ``mj_step`` of a cart's data outside :meth:`Cart.step` gets no
traction: step carts through their own methods.
"""

from __future__ import annotations

import contextlib
import threading
import weakref
from collections.abc import Callable, Iterator
from typing import Any

import mujoco

__all__ = ["exclusive", "foreign", "register", "shared", "silenced", "steady", "unregister"]

_cond = threading.Condition(threading.Lock())
_readers = 0  # threads inside shared()
_writer = False  # a thread inside exclusive()
_steady = 0  # threads inside steady(): stepping in C, the callback must not change
_changing = 0  # threads waiting to change the callback (steady blocks wait for them)
_registry: dict[int, Callable[[], None]] = {}  # id(MjData) -> that cart's traction function
_foreign: Any = None  # a callback someone else installed before ours


def _dispatch(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    passive = _registry.get(id(d))
    if passive is not None:
        passive()
    elif _foreign is not None:
        _foreign(m, d)


def _settle() -> None:
    """Wait until no steady block is in flight (caller holds _cond; it is released while
    waiting, so the caller re-checks what it decided on). New steady blocks wait meanwhile."""
    global _changing
    _changing += 1
    try:
        while _steady:
            _cond.wait()
    finally:
        _changing -= 1
        if not _changing:
            _cond.notify_all()


def _install() -> None:
    """Make the dispatcher MuJoCo's callback, keeping the one before (caller holds _cond,
    no steady block in flight)."""
    global _foreign
    current = mujoco.get_mjcb_passive()
    if current is not _dispatch:
        _foreign = current
        mujoco.set_mjcb_passive(_dispatch)


def _uninstall() -> None:
    """Put back the callback from before (caller holds _cond, no reader left, no steady
    block in flight)."""
    global _foreign
    if mujoco.get_mjcb_passive() is _dispatch:
        mujoco.set_mjcb_passive(_foreign)
    _foreign = None


def register(cart: Any) -> None:
    """Route the callback for ``cart.data`` to ``cart.passive()`` while the cart lives.

    ``cart.passive`` must not refer to the cart itself (only to its data's buffers and
    state), so that the registry does not keep the cart alive.
    """
    key = id(cart.data)
    with _cond:
        _registry[key] = cart.passive
    weakref.finalize(cart, unregister, key)


def unregister(key: int) -> None:
    """Forget the cart whose MjData had id ``key``."""
    with _cond:
        _registry.pop(key, None)


def _nothing() -> None:
    pass


@contextlib.contextmanager
def silenced(data: Any) -> Iterator[None]:
    """The dispatcher does nothing for ``data`` in the block (its forces come another way:
    the compiled loop's qfrc_applied), even if another thread's cart installs it meanwhile."""
    key = id(data)
    with _cond:
        passive = _registry.get(key)
        if passive is not None:
            _registry[key] = _nothing
    try:
        yield
    finally:
        with _cond:
            if passive is not None and key in _registry:
                _registry[key] = passive


def foreign() -> bool:
    """True when a passive callback other than mjtraction's is installed (it would act on
    every data, a cart's too, unless the dispatcher stands in front of it)."""
    current = mujoco.get_mjcb_passive()
    return current is not None and current is not _dispatch


@contextlib.contextmanager
def shared() -> Iterator[None]:
    """Steps of registered carts: the dispatcher is installed for the block."""
    global _readers
    with _cond:
        while True:
            while _writer:
                _cond.wait()
            if _readers or mujoco.get_mjcb_passive() is _dispatch:
                break  # installed, and it stays so while a reader is inside
            if not _steady:
                _install()
                break
            _settle()  # then decide again: a writer may have come meanwhile
        _readers += 1
    try:
        yield
    finally:
        with _cond:
            _readers -= 1
            if _readers == 0:
                _settle()
                if _readers == 0 and not _writer:  # no reader came while settling
                    _uninstall()
                _cond.notify_all()


@contextlib.contextmanager
def steady() -> Iterator[None]:
    """MuJoCo steps on this thread with the GIL released (a compiled loop's ``mj_step``):
    the callback pointer does not change for the block. Keep the block short (one chunk of
    steps): a thread waiting to change the callback waits for it."""
    global _steady
    with _cond:
        while _writer or _changing:
            _cond.wait()
        _steady += 1
    try:
        yield
    finally:
        with _cond:
            _steady -= 1
            if not _steady:
                _cond.notify_all()


@contextlib.contextmanager
def exclusive() -> Iterator[None]:
    """No Python callback for the block (compiling, mujoco.batch); waits for running steps."""
    global _writer
    with _cond:
        while _writer or _readers:
            _cond.wait()
        _writer = True  # new steady blocks wait from here
        _settle()  # and those in flight end (no reader can enter meanwhile)
        if not _readers:
            _uninstall()  # a reader that left while we settled left it to us
        previous = mujoco.get_mjcb_passive()
        mujoco.set_mjcb_passive(None)
    try:
        yield
    finally:
        with _cond:
            mujoco.set_mjcb_passive(previous)
            _writer = False
            _cond.notify_all()
