"""The friction model base class and the scalar helpers every kernel shares."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.params import check_positive
from mjtraction.scalar.jit import register_jitable
from mjtraction.scalar.kernel import Kernel

__all__ = ["FrictionModel", "exp_step", "stick_correction"]

Array = NDArray[np.float64]
MAX_LEVEL = 1e4  # [m/s²] a traction level (about 1000 g: beyond any tyre)
ScalarForce = Callable[[float, Any, float, float], float]  # (v_s, z, v, hold) -> a [m/s²]
ScalarAdvance = Callable[[float, Any, float], Any]  # (v_s, z, dt) -> z


@register_jitable
def exp_step(z: float, a: float, b: float, dt: float) -> float:
    """Exact step of ż = a − b z over ``dt`` with a, b frozen (b >= 0).

    z + (a − b z)·(1 − e^{−b dt})/b, with the factor's limit dt (1 − b dt/2) for b dt → 0.
    Stable for any b·dt, which is what a stiff bristle state needs in a fixed-step engine.
    """
    bdt = b * dt
    phi = dt * (1.0 - 0.5 * bdt) if bdt < 1e-9 else -math.expm1(-bdt) / b
    return z + (a - b * z) * phi


@dataclass(frozen=True)
class FrictionModel:
    """Base class. ``level``: traction level [m/s²] (g·μmax for the plant)."""

    level: float = 1.0

    name: ClassVar[str] = ""
    n_states: ClassVar[int] = 0
    needs_hold: ClassVar[bool] = False
    needs_velocity: ClassVar[bool] = False
    # Built-in models: scalar kernels and the fields they take, in order (see module doc).
    kernel_fields: ClassVar[tuple[str, ...]] = ()
    force_kernel: ClassVar[Kernel | None] = None  # (*params, v_s, z, v, hold) -> a
    dz_kernel: ClassVar[Kernel | None] = None  # (*params, v_s, z) -> dz/dt
    advance_kernel: ClassVar[Kernel | None] = None  # (*params, v_s, z, dt) -> z
    steady_kernel: ClassVar[Kernel | None] = None  # (*params, v_s) -> steady-state z

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", check_positive("level", self.level))
        if self.level > MAX_LEVEL:
            raise ValueError(f"level must be <= {MAX_LEVEL:g} m/s², got {self.level:g}")

    def _positive(self, *names: str, allow_zero: bool = False) -> None:
        for n in names:
            object.__setattr__(
                self, n, check_positive(f"{self.name}.{n}", getattr(self, n), allow_zero=allow_zero)
            )

    def with_level(self, level: float) -> FrictionModel:
        """The same model at another level (e.g. an observer's under- or over-estimate)."""
        return dataclasses.replace(self, level=level)

    def scaled(self, scale: Any) -> FrictionModel:
        """The same model with its level × ``scale`` (a float or an (N,) array: a road's
        friction profile), built without validation (the factor is checked by the road)."""
        out = object.__new__(type(self))
        for f in dataclasses.fields(self):
            object.__setattr__(out, f.name, getattr(self, f.name))
        object.__setattr__(out, "level", self.level * scale)
        return out

    def params(self) -> tuple:
        """The kernel parameters (floats, or (N,) arrays in a lane model)."""
        return tuple(getattr(self, f) for f in self.kernel_fields)

    @property
    def peak(self) -> float:
        """The largest traction the model can give [m/s²] (stiction included)."""
        return self.level

    def max_stable_dt(self, c: float) -> float:
        """The largest fixed time step [s] a fixed-step engine may take on this model with a
        plant of inertia ratio c (math.inf where no limit is known)."""
        return math.inf

    def time_constants(self, c: float) -> dict[str, tuple[float, float]]:
        """The model's fastest time constants τ [s] on a plant of inertia ratio c, each as
        {parameter: (τ, p)} with τ ∝ parameter^−p ({}: none known). The case refuses a τ no
        time step can resolve (:func:`check_time_constants`)."""
        return {}

    def _inputs(self, v_s, z, v, hold) -> tuple:
        if self.needs_velocity and v is None:
            raise ValueError(f"{self.name} friction needs v= (the cart velocity)")
        if self.needs_hold and hold is None:
            raise ValueError(
                f"{self.name} friction needs hold= (the traction that keeps v_s constant)"
            )
        if self.n_states:
            if z is None:
                raise ValueError(f"{self.name} friction needs z= (the model's state)")
            z = np.asarray(z, dtype=float)[..., 0]
        else:
            z = 0.0
        return (
            np.asarray(v_s, dtype=float),
            z,
            0.0 if v is None else np.asarray(v, dtype=float),
            0.0 if hold is None else np.asarray(hold, dtype=float),
        )

    def force(
        self,
        v_s: ArrayLike,
        z: ArrayLike | None = None,
        *,
        v: ArrayLike | None = None,
        hold: ArrayLike | None = None,
    ) -> Array:
        """Traction [m/s²] at slip velocity ``v_s`` [m/s] (state z: shape (..., n_states))."""
        if self.force_kernel is None:
            raise NotImplementedError(f"{type(self).__name__} must implement force()")
        return np.asarray(self.force_kernel.lanes(*self.params(), *self._inputs(v_s, z, v, hold)))

    def sliding(self, v_s: ArrayLike) -> Array:
        """The static sliding characteristic a(v_s) [m/s²]: what a describing function sees.

        For stick-slip models this is the curve outside the stick band; dynamic models
        give their steady state.
        """
        if self.n_states and self.steady_kernel is not None:
            v_s = np.asarray(v_s, dtype=float)
            z = self.steady_kernel.lanes(*self.params(), v_s)
            return self.force(v_s, np.asarray(z)[..., None])
        return self.force(v_s)

    def z0(self, shape: tuple[int, ...] = ()) -> Array:
        """Initial state (at rest, unloaded)."""
        return np.zeros((*shape, self.n_states))

    def dz(self, v_s: ArrayLike, z: ArrayLike) -> Array:
        """dz/dt of the internal state [state unit/s], shape (..., n_states)."""
        if self.dz_kernel is None:
            raise TypeError(f"{self.name} friction is static: it has no state")
        v_s, zz, _, _ = self._inputs(v_s, z, None, None)
        return np.asarray(self.dz_kernel.lanes(*self.params(), v_s, zz))[..., None]

    def advance(self, v_s: ArrayLike, z: ArrayLike, dt: float) -> Array:
        """The state one fixed step ``dt`` [s] later, slip velocity held."""
        if self.advance_kernel is None:
            raise TypeError(f"{self.name} friction is static: it has no state")
        v_s, zz, _, _ = self._inputs(v_s, z, None, None)
        return np.asarray(self.advance_kernel.lanes(*self.params(), v_s, zz, dt))[..., None]

    # -- the per-step scalar path (one cart stepped from Python) -------------------------
    def defined_by_kernels(self) -> bool:
        """True when the scalar kernels alone define this model (``force_kernel`` set, and
        ``force``/``dz``/``advance`` not overridden): what the compiled paths need."""
        return self._kernel_path()

    def _kernel_path(self) -> bool:
        """True when the kernels define this model (its NumPy methods are the base's)."""
        cls = type(self)
        return cls.force_kernel is not None and all(
            getattr(cls, m) is getattr(FrictionModel, m) for m in ("force", "dz", "advance")
        )

    def scalar_z0(self) -> Any:
        """The initial state in the form :meth:`scalar_force` takes: a float for one state."""
        if not self.n_states:
            return 0.0
        if self._kernel_path() and self.n_states == 1:
            return float(self.z0()[0])
        return self.z0()

    def scalar_force(self) -> ScalarForce:
        """force(v_s, z, v, hold) -> a on floats: the kernel itself, or a wrapper of force()."""
        fk = self.force_kernel
        if fk is not None and self._kernel_path():
            return functools.partial(fk.py, *self.params())
        model = self

        def force(v_s: float, z: Any, v: float, hold: float) -> float:
            zz = np.reshape(z, (model.n_states,)) if model.n_states else None
            return float(model.force(v_s, zz, v=v, hold=hold))

        return force

    def scalar_scaled_force(self) -> Callable[..., float]:
        """force(scale, v_s, z, v, hold) -> a on floats, the level × scale (a road)."""
        fk = self.force_kernel
        if fk is not None and self._kernel_path() and self.kernel_fields[0] == "level":
            py, level, rest = fk.py, self.level, self.params()[1:]

            def force(s: float, v_s: float, z: Any, v: float, hold: float) -> float:
                return py(level * s, *rest, v_s, z, v, hold)

            return force
        model = self

        def force_any(s: float, v_s: float, z: Any, v: float, hold: float) -> float:
            zz = np.reshape(z, (model.n_states,)) if model.n_states else None
            return float(model.scaled(s).force(v_s, zz, v=v, hold=hold))

        return force_any

    def scalar_advance(self) -> ScalarAdvance | None:
        """advance(v_s, z, dt) -> z on floats (None for a static model)."""
        if not self.n_states:
            return None
        ak = self.advance_kernel
        if ak is not None and self._kernel_path():
            return functools.partial(ak.py, *self.params())
        model = self

        def advance(v_s: float, z: Any, dt: float) -> Any:
            return np.asarray(model.advance(v_s, z, dt), dtype=float)

        return advance


def stick_correction(model: FrictionModel, c: Any, dt: float | None) -> Any:
    """Δk [1/s] that turns a stick term k·v_s into k_eff·v_s, k_eff = min(k, 1/(c·dt)).

    The discrete slip update v_s ← v_s (1 − c dt k) of a fixed-step engine is stable and
    monotone only for c dt k <= 1; k_eff = 1/(c dt) zeroes the slip in one step (deadbeat
    sticking). The engine adds Δk·v_s to ``hold``. 0 for continuous time
    (dt None) and for models without a stick term; broadcasts over lanes of c and k.
    """
    k = getattr(model, "stick_rate", None) if model.needs_hold else None
    if dt is None or k is None:
        return 0.0
    if np.ndim(k) == 0 and np.ndim(c) == 0:
        k = float(k)
        return min(k, 1.0 / (c * dt)) - k if k > 0 else 0.0
    k, c = np.broadcast_arrays(np.asarray(k, dtype=float), np.asarray(c, dtype=float))
    return np.where(k > 0, np.minimum(k, 1.0 / (c * dt)) - k, 0.0)


def check_time_constants(model: FrictionModel, c: float, duration: float) -> None:
    """Refuse a model whose time constant is below ``duration``·2^-40 [s] (about 4,000 float
    spacings of the clock at t = duration): no integrator's step, adaptive or fixed, can
    resolve it; a run would stall (LSODA) or lose the term to round-off (fixed steps). A
    ValueError names the parameter, its time constant and its largest allowed value."""
    floor = duration * 2.0**-40
    for name, (taus, p) in model.time_constants(c).items():
        tau = float(np.min(taus))  # lanes: the fastest
        if not tau >= floor:
            value = float(np.max(getattr(model, name)))
            bound = value * (tau / floor) ** (1.0 / p)
            raise ValueError(
                f"{model.name}.{name} = {value:g} makes a time constant of {tau:.3g} s, below "
                f"what a time step resolves over duration {duration:g} s ({floor:.3g} s): "
                f"{name} must be <= {bound:.3g}"
            )
