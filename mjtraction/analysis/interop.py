"""python-control interop: the slip loop as an LTI system, friction as a describing-function
nonlinearity.

python-control (the ``analysis`` extra: ``pip install "mjtraction[analysis]"``) is imported
only when one of these functions is called. Its describing-function analysis closes a
negative-feedback loop y = H u, u = −F(y) and looks for H(jω) N(A) = −1. The slip loop fits
that shape with y = −v_s and u = a (traction): y = G(s) a with G of
:func:`mjtraction.analysis.harmonic.slip_loop_response`, and a = N v_s = −N y for an odd friction.

    >>> import control, numpy as np
    >>> from mjtraction import Coulomb, PDController, PlantParams
    >>> from mjtraction.analysis.interop import friction_nonlinearity, slip_loop_tf
    >>> H = slip_loop_tf(PlantParams(), PDController())
    >>> r = control.describing_function_response(
    ...     H, friction_nonlinearity(Coulomb()), np.linspace(1, 3, 40), np.linspace(0.5, 2, 300))
    >>> [round(a, 3) for a, w in r.intersections]  # doctest: +SKIP
    [1.8]
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from mjtraction.analysis.describing import describing_function
from mjtraction.analysis.sliploop import SlipLoop, slip_loop
from mjtraction.control.laws import LinearLaw
from mjtraction.friction import FrictionModel, Hysteresis
from mjtraction.params import PlantParams

__all__ = [
    "closed_loop_ss",
    "friction_nonlinearity",
    "require_control",
    "slip_loop_ss",
    "slip_loop_tf",
]

_EXTRA_HINT = (
    'mjtraction.analysis.interop needs python-control >= 0.10: pip install "mjtraction[analysis]" '
    "(or pip install control)"
)


def require_control():
    """The imported python-control module, or an ImportError naming the ``analysis`` extra."""
    try:
        import control as ct
    except ImportError as e:
        raise ImportError(_EXTRA_HINT) from e
    major, minor = (int(p) for p in ct.__version__.split(".")[:2])
    if (major, minor) < (0, 10):
        raise ImportError(f"{_EXTRA_HINT}; found control {ct.__version__}")
    return ct


def _check(plant, controller) -> SlipLoop:
    loop = slip_loop(plant, controller)  # a clear error for laws without the gains G1, G2 (G3)
    if controller.u_max is not None:
        raise ValueError(
            "the linearised slip loop has no torque limit: pass the controller with u_max=None"
        )
    return loop


def slip_loop_ss(plant: PlantParams, controller: LinearLaw):
    """control.StateSpace of the slip loop: states (x, v, v_s), input a [m/s²], output −v_s.

    Deviations from the step (x_r = 0): ẋ = v, v̇ = a, v̇_s = −G1 x − G2 v − G3 v_s − c a
    (eqs. 15-17 with law (18), G3 = 0, or (22)); its transfer function is
    (c s² + G2 s + G1)/(s²(s + G3)), the G(s) of
    :func:`mjtraction.analysis.harmonic.slip_loop_response`.
    """
    loop = _check(plant, controller)
    ct = require_control()
    return ct.ss(
        loop.A,
        loop.B_a[:, None],
        -loop.C_a[None, :],
        [[0.0]],
        inputs="a",
        outputs="-v_s",
        states=["x", "v", "v_s"],
    )


def slip_loop_tf(plant: PlantParams, controller: LinearLaw):
    """control.TransferFunction G(s) = (c s² + G2 s + G1)/(s²(s + G3)) from a to −v_s [s]."""
    loop = _check(plant, controller)
    ct = require_control()
    return ct.tf(list(loop.num), list(loop.den), inputs="a", outputs="-v_s")


def closed_loop_ss(N: float, plant: PlantParams, controller: LinearLaw):
    """The loop closed through the gain a = N v_s [1/s]: ``control.feedback(G, N)``.

    Its poles are the roots of :func:`mjtraction.analysis.describing.characteristic_polynomial`.
    """
    n = float(N)
    if not math.isfinite(n):
        raise ValueError(f"N must be finite, got {N!r}")
    ct = require_control()
    return ct.feedback(slip_loop_ss(plant, controller), n)


@functools.cache
def _nonlinearity_class():
    ct: Any = require_control()  # python-control is untyped

    class FrictionNonlinearity(ct.DescribingFunctionNonlinearity):
        """A static friction model as python-control's describing-function nonlinearity.

        ``__call__`` is the sliding characteristic a(v_s) [m/s²] (for the hysteresis model,
        the branch picked by whether |v_s| grows, remembered between calls, as along a
        sinusoid); ``describing_function`` is mjtraction's N(A) [1/s] by quadrature.
        """

        def __init__(self, model: FrictionModel):
            super().__init__()
            self.model = model
            self._prev = 0.0

        def __call__(self, x):
            x = float(np.squeeze(x))
            if isinstance(self.model, Hysteresis):
                lo, hi = self.model.branches(x)
                y = math.copysign(float(hi if abs(x) >= abs(self._prev) else lo), x)
                self._prev = x
                return y
            return float(self.model.sliding(np.array(x)))

        def _isstatic(self):
            return not isinstance(self.model, Hysteresis)

        def describing_function(self, A):
            if A < 0:
                raise ValueError("cannot evaluate describing function for A < 0")
            if A == 0:
                return np.nan
            return complex(describing_function(self.model, A))

        def __repr__(self):
            return f"FrictionNonlinearity({self.model!r})"

    return FrictionNonlinearity


def friction_nonlinearity(model: FrictionModel):
    """A static friction model as a ``control.DescribingFunctionNonlinearity``.

    Static models only (Coulomb, soft Coulomb, hysteresis): python-control's N depends on A
    alone. A dynamic model's N depends on ω too: use
    :func:`mjtraction.analysis.describing.describing_function` with ``omega=`` and
    :func:`mjtraction.analysis.limitcycle.predict_limit_cycle`.
    """
    if not isinstance(model, FrictionModel):
        raise ValueError(f"model must be a FrictionModel, got {model!r}")
    if model.n_states > 0:
        raise ValueError(
            f"{model.name} friction is dynamic: its N(A, ω) depends on ω, which python-control's "
            "describing functions do not take; use "
            "mjtraction.analysis.describing.describing_function"
            "(model, A, omega) and mjtraction.analysis.limitcycle.predict_limit_cycle"
        )
    if model.needs_velocity:
        raise ValueError(f"{model.name} friction depends on the cart velocity: no N(A)")
    return _nonlinearity_class()(model)
