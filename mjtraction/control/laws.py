"""Drive laws: the paper's state feedback, eqs. (18) and (22), an open-loop torque, and the
base class for laws of one's own, stateful and sampled ones included.

u is the normalized drive, u = r τ / J [m/s²]; saturation |u| <= u_max is a torque limit
|τ| <= J u_max / r (on the MuJoCo cart it is also the motor's ``ctrlrange``).

**Writing a law.** Subclass :class:`Controller` (a frozen dataclass of parameters), set
``name``, and implement either

- ``law(x_r, x, v, v_s) -> u`` for a memoryless law (it may run in continuous time), or
- ``update(t, x_r, x, v, v_s, q, dt) -> (u, q_next)`` for a law with a state ``q`` of
  ``n_states`` numbers per lane (an integrator, a phase, an estimate), with
  ``initial_state``. A law with a state is *sampled*: the case's ``control_dt`` is its period
  ``dt`` [s], and u is held between samples (zero-order hold).

Inputs broadcast: x, v, v_s are floats for one cart stepped from Python or (N,) arrays over
the lanes of a batch, so write the law with arithmetic and ``np.where``/``np.clip`` that work
on both. ``v_s`` is the slip velocity the law may use (the observer's estimate when the case
has one; 0 when ``uses_slip`` is False). Saturation is applied by the closed loop
(:mod:`mjtraction.closedloop`), not by the law. tests/test_extension.py runs such a law on
all four engines.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeAlias, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.params import check_finite, check_positive
from mjtraction.scalar.jit import StepKernel, register_jitable

__all__ = [
    "CONTROLLERS",
    "BrakeController",
    "Controller",
    "KernelLaw",
    "LinearLaw",
    "PDController",
    "SlipController",
    "TorqueController",
    "linear_law",
    "pd_law",
    "saturate",
    "slip_law",
]

_NO_STATE = np.zeros(0)  # a memoryless KernelLaw's q (never written)
MAX_GAIN = 1e6  # |G1| [1/s²], |G2|, |G3| [1/s], |u| [m/s²]


def saturate(u: Any, u_max: Any) -> Any:
    """u clipped to ±u_max (None: no limit); floats stay floats, arrays stay arrays."""
    if u_max is None:
        return u
    if isinstance(u, float):
        return -u_max if u < -u_max else (u_max if u > u_max else u)
    return np.clip(u, -u_max, u_max)


@register_jitable
def pd_law(G1, G2, x_r, x, v, v_s):
    """Eq. (18): u = G1 (x_r − x) − G2 v [m/s²]."""
    return G1 * (x_r - x) - G2 * v


@register_jitable
def slip_law(G1, G2, G3, x_r, x, v, v_s):
    """Eq. (22): u = G1 (x_r − x) − G2 v − G3 v_s [m/s²]."""
    return G1 * (x_r - x) - G2 * v - G3 * v_s


@dataclass(frozen=True)
class Controller:
    """Base class (see the module doc).

    Subclasses that can saturate declare a field ``u_max: float | None = None`` last:
    saturation |u| <= u_max [m/s²] (None: none), applied by the closed loop.
    """

    # A class default (not a field): subclasses declare the field. The cast only widens
    # the checker's view of None to what a subclass's field holds.
    u_max = cast("float | None", None)

    name: ClassVar[str] = ""
    uses_slip: ClassVar[bool] = False
    n_states: ClassVar[int] = 0
    # What the output commands: 'drive' (u = r τ/J on the motor) or 'brake' (the capacity
    # B >= 0 [m/s², same units] of a dry-friction brake on the wheel: mjtraction.road).
    actuator: ClassVar[str] = "drive"
    tracks: ClassVar[bool] = True  # it drives x to x_r (False: open loop, x_r unused)
    # True: ``update`` takes ``level=`` [m/s²], the case's friction estimator's Â each sample
    # (mjtraction.control.estimator), in place of its own nominal level
    uses_estimate: ClassVar[bool] = False
    # The measured inputs the law reads, of mjtraction.control.devices.SIGNALS ("x", "v",
    # "v_s"); behind sensors it gets only these (the others NaN), and a loop whose sensors
    # cannot form one is refused when built. None: "x", "v", and "v_s" where uses_slip.
    signals: ClassVar[frozenset[str] | None] = None
    # Built-in memoryless laws: the law as one scalar function of (*params, x_r, x, v, v_s)
    # that also broadcasts, and its parameters in order; ``law`` calls it, and the compiled
    # MuJoCo loop (mjtraction.engines.compiled) compiles the same function.
    law_kernel: ClassVar[Callable[..., Any] | None] = None
    kernel_fields: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        if self.u_max is not None:
            object.__setattr__(self, "u_max", check_positive("u_max", self.u_max))

    def _finite(self, *names: str, bound: float = MAX_GAIN) -> None:
        """Each field a finite number within ±bound (a gain beyond it is not a controller)."""
        for g in names:
            value = check_finite(f"{self.name}.{g}", getattr(self, g))
            if abs(value) > bound:
                raise ValueError(f"{self.name}.{g} must be within ±{bound:g}, got {value:g}")
            object.__setattr__(self, g, value)

    def _positive(self, *names: str) -> None:
        """Each field > 0 (after :meth:`_finite`), or a ValueError naming it."""
        for g in names:
            if getattr(self, g) <= 0:
                raise ValueError(f"{self.name}.{g} must be > 0, got {getattr(self, g):g}")

    def _period(self, dt: float | None) -> float:
        """A sampled law's period dt [s]; None (continuous time) is refused by name."""
        if dt is None:
            raise ValueError(f"controller {self.name} is sampled: update needs its period dt [s]")
        return dt

    @classmethod
    def reads(cls) -> frozenset[str]:
        """The inputs the law reads (see ``signals``)."""
        if cls.signals is not None:
            return cls.signals
        return frozenset({"x", "v", "v_s"} if cls.uses_slip else {"x", "v"})

    @property
    def sampled(self) -> bool:
        """True for a law that needs a sample period (it has a state)."""
        return self.n_states > 0

    def initial_state(self, shape: tuple[int, ...] = ()) -> NDArray:
        """The law's state at t = 0, shape (*shape, n_states)."""
        return np.zeros((*shape, self.n_states))

    def law(self, x_r: Any, x: Any, v: Any, v_s: Any) -> Any:
        """A memoryless law's drive u [m/s²] (before saturation)."""
        if self.law_kernel is None:
            raise NotImplementedError(f"{type(self).__name__} must implement law() or update()")
        return self.law_kernel(*self.params(), x_r, x, v, v_s)

    def params(self) -> tuple:
        """The law kernel's parameters (floats, or (N,) arrays in a lane model)."""
        return tuple(getattr(self, f) for f in self.kernel_fields)

    def kernel(self) -> tuple[Callable[..., Any], tuple] | None:
        """(law_kernel, params) when the kernel alone defines this law (memoryless, law and
        update not overridden), else None."""
        cls = type(self)
        if cls.law_kernel is None or cls.update is not Controller.update:
            return None
        if cls.law is not Controller.law:
            return None
        return cls.law_kernel, self.params()

    def step_kernel(self) -> StepKernel | None:
        """The law's compiled capability (:class:`~mjtraction.scalar.jit.StepKernel`): a
        scalar ``fn(p, t, x_r, x, v, v_s, q, dt) -> u`` that is this law's ``update`` (q
        updated in place), or None (a memoryless law's is :meth:`kernel`; a law of yours
        that overrides ``update`` has none). See :class:`KernelLaw`."""
        return None

    def update(
        self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: float | None
    ) -> tuple[Any, Any]:
        """One evaluation at time t [s]: (u [m/s²] before saturation, the next state).

        dt: the sample period [s], or None in continuous time (memoryless laws only).
        """
        return self.law(x_r, x, v, v_s), q

    def __call__(
        self, x_r: ArrayLike, x: ArrayLike, v: ArrayLike, v_s: ArrayLike | None = None
    ) -> NDArray:
        """A memoryless law's saturated drive u [m/s²] at x [m], v [m/s], v_s [m/s]."""
        if self.uses_slip and v_s is None:
            raise ValueError(f"the {self.name} controller needs the slip velocity v_s")
        return saturate(
            np.asarray(self.law(x_r, x, v, 0.0 if v_s is None else v_s), float), self.u_max
        )


@dataclass(frozen=True)
class KernelLaw(Controller):
    """A law (stateful or not) defined by one scalar step kernel, ``update_kernel``:

        fn(p, t, x_r, x, v, v_s, q, dt) -> u      (u before saturation [m/s²])

    p: :meth:`params` (indexed p[0], p[1], ...), q: the law's state (q[0], q[1], ...,
    updated in place; empty for a memoryless law), dt: the sample period [s] (None in
    continuous time, memoryless laws only). Written with arithmetic and the helpers of
    :mod:`mjtraction.scalar.jit` (``clip``, ``select``, ``sin``, ...), the one function runs on
    floats (one cart from Python), on lanes (p's fields (N,) arrays, q[j] an (N,) column:
    every read of q before the first write) and compiled by numba (the compiled MuJoCo
    loops, from :meth:`step_kernel`). :meth:`update` and :meth:`law` call it.

    ``level=`` (a law with ``uses_estimate``): the estimator's Â replaces the field
    ``level`` among the parameters for that sample.
    """

    update_kernel: ClassVar[Callable[..., Any] | None] = None

    def params(self) -> tuple:
        return tuple(getattr(self, f) for f in self.kernel_fields)

    def step_kernel(self) -> StepKernel | None:
        cls = type(self)
        if cls.update_kernel is None or cls.update is not KernelLaw.update:
            return None
        if cls.law is not KernelLaw.law:
            return None
        return StepKernel(cls.update_kernel, self.params(), self.n_states)

    def _step(self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: Any, level: Any):
        fn = type(self).update_kernel
        if fn is None:
            raise NotImplementedError(f"{type(self).__name__} must set update_kernel")
        p = self.params()
        if level is not None:
            i = self.kernel_fields.index("level")
            p = (*p[:i], level, *p[i + 1 :])
        if self.n_states:
            q = np.array(q, dtype=float, copy=True)
            qt = q.T  # q[j] the j-th state (an (N,) column on lanes): writes reach q
        else:
            qt = _NO_STATE
        u = fn(p, t, x_r, x, v, v_s, qt, dt)
        return (float(u) if np.ndim(u) == 0 else u), q

    def law(self, x_r: Any, x: Any, v: Any, v_s: Any) -> Any:
        if self.n_states:
            raise NotImplementedError(f"{type(self).__name__} has a state: call update()")
        return self._step(0.0, x_r, x, v, v_s, None, None, None)[0]

    def update(
        self,
        t: Any,
        x_r: Any,
        x: Any,
        v: Any,
        v_s: Any,
        q: Any,
        dt: float | None,
        level: Any = None,
    ) -> tuple[Any, Any]:
        if self.n_states:
            dt = self._period(dt)
        return self._step(t, x_r, x, v, v_s, q, dt, level)


@dataclass(frozen=True)
class PDController(Controller):
    """u = G1 (x_r − x) − G2 v, eq. (18): designed for rolling without slipping.

    G1: position gain [1/s²]; G2: velocity gain [1/s]
    """

    G1: float = 1.0
    G2: float = 1.414
    u_max: float | None = None

    name: ClassVar[str] = "pd"
    law_kernel: ClassVar = staticmethod(pd_law)
    kernel_fields: ClassVar[tuple[str, ...]] = ("G1", "G2")

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("G1", "G2")


@dataclass(frozen=True)
class SlipController(Controller):
    """u = G1 (x_r − x) − G2 v − G3 v_s, eq. (22): slip-velocity feedback.

    Defaults are the paper's Figure 7 gains, G1 = 1, G2 = 4, G3 = 25.
    G1: [1/s²]; G2, G3: [1/s]
    """

    G1: float = 1.0
    G2: float = 4.0
    G3: float = 25.0
    u_max: float | None = None

    name: ClassVar[str] = "slip"
    uses_slip: ClassVar[bool] = True
    law_kernel: ClassVar = staticmethod(slip_law)
    kernel_fields: ClassVar[tuple[str, ...]] = ("G1", "G2", "G3")

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("G1", "G2", "G3")


def held_step(p, t, x_r, x, v, v_s, q, dt):
    """The open-loop laws' step kernel: the constant command p[0] [m/s²]."""
    return p[0]


@dataclass(frozen=True)
class TorqueController(KernelLaw):
    """Open-loop drive for rig tests: u(t) [m/s²], constant or a time table (the constant
    one is its step kernel :func:`held_step`, so it runs compiled; a table runs in Python).

    u: the constant drive [m/s²] (used when ``times`` is empty)
    times, values: a table u(t) [s], [m/s²], linearly interpolated, held constant outside
    """

    u: float = 1.0
    times: tuple[float, ...] = field(default=())
    values: tuple[float, ...] = field(default=())
    u_max: float | None = None

    name: ClassVar[str] = "torque"
    tracks: ClassVar[bool] = False
    signals: ClassVar[frozenset[str] | None] = frozenset()
    update_kernel: ClassVar = staticmethod(held_step)
    kernel_fields: ClassVar[tuple[str, ...]] = ("u",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("u")
        for name in ("times", "values"):  # one number (a SPEC's times=1) is a one-row table
            value = getattr(self, name)
            if isinstance(value, int | float):
                object.__setattr__(self, name, (value,))
            elif not isinstance(value, tuple | list | np.ndarray):
                raise ValueError(f"torque.{name} must be a sequence of numbers, got {value!r}")
        t = tuple(check_finite("torque.times", x) for x in self.times)
        u = tuple(check_finite("torque.values", x) for x in self.values)
        if len(t) != len(u):
            raise ValueError(f"torque.times and values differ in length: {len(t)} vs {len(u)}")
        if any(b <= a for a, b in itertools.pairwise(t)):
            raise ValueError("torque.times must be strictly increasing")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", u)

    def step_kernel(self) -> StepKernel | None:
        return None if self.times else super().step_kernel()

    def _step(self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: Any, level: Any):
        if not self.times:
            u, q = super()._step(t, x_r, x, v, v_s, q, dt, level)
            return u + np.zeros_like(x), q
        u = np.interp(t, self.times, self.values)
        return (float(u) if np.ndim(u) == 0 else u) + np.zeros_like(x), q


@dataclass(frozen=True)
class BrakeController(KernelLaw):
    """An open-loop brake: capacity B = ``u`` [m/s², as u = r τ_b / J] of a dry-friction
    brake on the wheel, applied from t = 0 (the drive is off); its step kernel is
    :func:`held_step`.

    The brake opposes the wheel's rotation with up to B and holds it locked at ω = 0 while
    holding needs less (a dry-friction brake: MuJoCo's joint ``frictionloss`` on native
    contact, a stiff regularised one elsewhere, see :mod:`mjtraction.closedloop`). Closed-
    loop brakes (ABS) are controllers with ``actuator = "brake"`` too.
    """

    u: float = 1.0
    u_max: float | None = None

    name: ClassVar[str] = "brake"
    actuator: ClassVar[str] = "brake"
    tracks: ClassVar[bool] = False
    signals: ClassVar[frozenset[str] | None] = frozenset()
    update_kernel: ClassVar = staticmethod(held_step)
    kernel_fields: ClassVar[tuple[str, ...]] = ("u",)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._finite("u")
        if self.u < 0:
            raise ValueError(f"brake.u (the brake's capacity) must be >= 0, got {self.u:g}")

    def _step(self, t: Any, x_r: Any, x: Any, v: Any, v_s: Any, q: Any, dt: Any, level: Any):
        u, q = super()._step(t, x_r, x, v, v_s, q, dt, level)
        return u + np.zeros_like(x), q  # one command per lane


LinearLaw: TypeAlias = PDController | SlipController
"""The linear state-feedback laws (18) and (22): what the frequency-domain analysis takes
(mjtraction.analysis.describing, harmonic, interop read their gains G1, G2 and G3)."""


def linear_law(controller: object) -> LinearLaw:
    """``controller`` when it is law (18) or (22), else a ValueError naming it (the analysis
    reads the gains G1, G2, G3 that only these laws have)."""
    if not isinstance(controller, PDController | SlipController):
        raise ValueError(
            "controller must be law (18) PDController or law (22) SlipController, "
            f"got {controller!r}"
        )
    return controller


CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (PDController, SlipController, TorqueController, BrakeController)
}
