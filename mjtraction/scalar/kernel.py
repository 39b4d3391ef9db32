"""One scalar definition per formula, used two ways: as it is, and compiled over lanes.

A model's equation (a friction force, a state update) is written once as a plain Python
function of scalars (``math``, ``abs``, ``if``), its parameters first. The engines use it

- as it is, for one cart stepped from Python (the MuJoCo callback, one call per physics
  step: a plain Python call on floats is the cheapest thing Python can do), and
- compiled by numba into a NumPy ufunc (:func:`numba.vectorize`), for arrays: many lanes
  of a batch, a whole trajectory, an analysis grid. Parameters broadcast like any
  argument, so lanes may differ in every parameter.

Both are the same source, so they cannot drift apart: tests/test_kernels.py checks that
they agree on every model. numba compiles a ufunc on first use (about 0.1 s each) and caches
it on disk (``cache=True``) for later processes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from mjtraction.scalar.jit import numba, tanh

__all__ = ["Kernel", "kernel", "resistance_at"]


class Kernel:
    """A scalar function ``py`` and its lazily compiled ufunc ``lanes`` (see module doc).

    nargs: the number of arguments, all float64; the result is one float64.
    """

    def __init__(self, py: Callable[..., float], nargs: int) -> None:
        self.py = py
        self.nargs = nargs
        # py's name and doc on the Kernel (not itself callable: typeshed wants a callable)
        functools.update_wrapper(self, py)  # type: ignore[arg-type]

    @functools.cached_property
    def lanes(self) -> np.ufunc:
        """The ufunc: same arguments as ``py``, each a float or an array (broadcast)."""
        sig = f"f8({','.join(['f8'] * self.nargs)})"
        return numba().vectorize([sig], cache=True)(self.py)


def kernel(nargs: int) -> Callable[[Callable[..., float]], Kernel]:
    """Decorator: ``@kernel(n)`` on a scalar function of ``n`` float arguments."""

    def wrap(py: Callable[..., float]) -> Kernel:
        return Kernel(py, nargs)

    return wrap


def resistance_at(p, v):
    """The road's resistance e(v) [m/s²] (:meth:`mjtraction.road.Road.resistance`) on
    floats, lanes and compiled; p: :meth:`~mjtraction.road.Road.resistance_params`."""
    e = p[0] + (p[1] * p[2] * p[3] * tanh(v / p[4]) if p[1] != 0.0 else 0.0)
    return e + p[5] * v * np.abs(v) if p[5] != 0.0 else e
