"""The road under the cart: friction that changes along it, a grade, and what resists motion.

The paper's road is flat and uniform and nothing but the tyre acts on the cart. A
:class:`Road` adds, each off by default:

- a **friction profile** s(x) [-] that multiplies the friction model's level at the wheel's
  contact point x (the cart's position on the paper cart), an object (:class:`Profile`):
  ``uniform`` (s = 1), ``patch`` (s = ``scale`` on [start, start + length), an ice patch),
  ``step`` (s = ``scale`` from ``start`` on, a μ jump), ``table`` (s linear between (x, s)
  rows of a CSV file, held constant beyond its ends; found by bisection, O(log rows) per
  step: :func:`bisect_interp`), or anyone's, registered in :data:`PROFILES`
  (:mod:`mjtraction.registry`; docs/extending.md);
- a **grade** θ = atan(grade/100), positive uphill in +x: gravity's component g sin θ acts
  along the road and the normal force is m g cos θ, so the friction level is × cos θ;
- **rolling resistance** C_rr m g cos θ opposing the motion (its sign smoothed as
  tanh(v / v_roll): a rolling wheel's resistance has no stiction worth modelling) and
  **aerodynamic drag** ½ ρ C_d A v|v| = m·drag·v|v|.

Derivation of the reduced model with them (docs/roads.md has it with the brake). Per unit
mass, with e(v) = g sin θ + C_rr g cos θ tanh(v/v_roll) + drag·v|v| acting on the body and
a brake b [m/s², like u = rτ/J] on the wheel:

    v̇ = a − e,    r ω̇ = u − b − (c − 1) a     (J ω̇ = τ − τ_b − r m a, (c − 1) = m r²/J)
    v̇_s = r ω̇ − v̇ = u − b + e − c a = c (hold − a),    hold = (u − b + e) / c,

so the paper's hold = u/c (the traction that keeps v_s constant) becomes (u − b + e)/c, and a
stick-slip model resolves sticking on a grade or under a brake with no change of its own.
"""

from __future__ import annotations

import bisect
import functools
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from mjtraction.files.tablefile import read_two_columns
from mjtraction.params import check_finite, check_positive
from mjtraction.registry import Registry, subclass_of
from mjtraction.scalar.kernel import resistance_at

__all__ = [
    "KINDS",
    "MAX_GRADE",
    "MAX_TABLE_BYTES",
    "MAX_TABLE_ROWS",
    "PROFILES",
    "Patch",
    "Profile",
    "Road",
    "Step",
    "Table",
    "Uniform",
    "bisect_interp",
]

KINDS = ("uniform", "patch", "step", "table")  # the built-in profiles (PROFILES has them all)
MAX_GRADE = 100.0  # [%] 45°: steeper is a wall, not a road
MAX_SCALE = 100.0  # a friction profile's largest factor [-]
MAX_TABLE_ROWS = 1_000_000
_UNSET = (0.0, math.inf, 1.0, ((), ()))  # Road's start, length, scale, table by default
MAX_TABLE_BYTES = 64 * 2**20  # a road CSV's largest size: 10^6 rows of two 17-digit numbers


ScaleKernel = Callable[[float, NDArray], float]
"""fn(x [m], params) -> s [-]: a profile's scalar kernel (plain Python over floats that numba
compiles; params a 1-D float64 array, read by index)."""


class Profile:
    """A friction profile s(x) [-]: the factor on the friction level at contact point x [m].

    Write a ``@dataclass(frozen=True)`` subclass with a class attribute ``name``, its
    parameters as fields (validated in ``__post_init__``; they are its SPEC keys), and

    - :meth:`mu_scale_kernel`, returning ``(fn, params)`` with fn(x, params) -> s plain
      Python over floats (``math``, ``if``, indexing params) that numba can compile: the
      compiled loops call it by this capability, and :meth:`mu_scale` follows from it; or
    - :meth:`mu_scale` alone, for a float x and for arrays (NumPy), if no kernel fits: the
      runs that use the profile then take the Python paths.

    s must lie in (0, 100] wherever the cart goes (not checked per step). Registered
    (:mod:`mjtraction.registry`), it is ``--road name:key=value``; docs/extending.md.
    """

    name: ClassVar[str] = ""
    uniform: ClassVar[bool] = False  # s = 1 everywhere: the engines skip the lookup

    def mu_scale_kernel(self) -> tuple[ScaleKernel, NDArray] | None:
        """(fn, params), or None where the profile has no scalar kernel."""
        return None

    @functools.cached_property
    def _kernel(self) -> tuple[ScaleKernel, NDArray]:
        found = self.mu_scale_kernel()
        if found is None:
            raise NotImplementedError(
                f"road profile {self.name or type(self).__name__} defines neither "
                "mu_scale(x) nor mu_scale_kernel()"
            )
        fn, params = found
        return fn, np.ascontiguousarray(params, dtype=float)

    def mu_scale(self, x: Any) -> Any:
        """s(x) [-]: a float for a float x, an array of x's shape for an array."""
        fn, params = self._kernel
        if np.ndim(x) == 0:
            return float(fn(float(x), params))
        xs = np.asarray(x, dtype=float)
        flat = np.fromiter((fn(float(v), params) for v in xs.ravel()), float, xs.size)
        return flat.reshape(xs.shape)

    def describe(self) -> str:
        """One line for reports and logs."""
        return self.name or type(self).__name__


def _uniform_kernel(x: float, p: NDArray) -> float:
    return 1.0


def _patch_kernel(x: float, p: NDArray) -> float:
    """p = (start, length, scale): scale on [start, start + length), 1 elsewhere."""
    return p[2] if x >= p[0] and x < p[0] + p[1] else 1.0


def _table_kernel(x: float, p: NDArray) -> float:
    """p = (x_0..x_{n-1}, s_0..s_{n-1}): :func:`bisect_interp` over the array, for numba."""
    n = len(p) // 2
    if x != x:
        return math.nan
    lo, hi = 0, n
    while lo < hi:  # bisect_right over p[:n]
        mid = (lo + hi) // 2
        if x < p[mid]:
            hi = mid
        else:
            lo = mid + 1
    j = lo - 1
    if j < 0:
        return p[n]
    if j >= n - 1:
        return p[2 * n - 1]
    x0, s0, x1, s1 = p[j], p[n + j], p[j + 1], p[n + j + 1]
    if x == x0:
        return s0
    slope = (s1 - s0) / (x1 - x0)
    s = slope * (x - x0) + s0
    if s != s:  # an infinite span: NumPy's fallbacks
        s = slope * (x - x1) + s1
        if s != s and s0 == s1:
            s = s0
    return s


@dataclass(frozen=True)
class Uniform(Profile):
    """s = 1 everywhere: the paper's road."""

    name: ClassVar[str] = "uniform"
    uniform: ClassVar[bool] = True

    def mu_scale_kernel(self) -> tuple[ScaleKernel, NDArray]:
        return _uniform_kernel, np.zeros(0)

    def mu_scale(self, x: Any) -> Any:
        return 1.0 if np.ndim(x) == 0 else np.ones(np.shape(x))


def _band(x: Any, start: float, length: float, scale: float) -> Any:
    inside = (x >= start) & (x < start + length)
    if np.ndim(inside) == 0:
        return scale if inside else 1.0
    return np.where(inside, scale, 1.0)


@dataclass(frozen=True)
class Patch(Profile):
    """s = scale on [start, start + length), 1 elsewhere: an ice patch.

    start [m]; length [m] > 0; scale [-] in (0, 100]
    """

    start: float = 0.0
    length: float = math.inf
    scale: float = 1.0

    name: ClassVar[str] = "patch"

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", check_finite("road.start", self.start))
        length = float(self.length)
        if not length > 0:
            raise ValueError(f"road.length must be > 0, got {self.length!r}")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "scale", _scale("road.scale", self.scale))

    def mu_scale_kernel(self) -> tuple[ScaleKernel, NDArray]:
        return _patch_kernel, np.array([self.start, self.length, self.scale])

    def mu_scale(self, x: Any) -> Any:
        return _band(x, self.start, self.length, self.scale)

    def describe(self) -> str:
        return f"patch ×{self.scale:g} on [{self.start:g}, {self.start + self.length:g}) m"


@dataclass(frozen=True)
class Step(Profile):
    """s = scale from start on, 1 before: a μ jump. start [m]; scale [-] in (0, 100]"""

    start: float = 0.0
    scale: float = 1.0

    name: ClassVar[str] = "step"

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", check_finite("road.start", self.start))
        object.__setattr__(self, "scale", _scale("road.scale", self.scale))

    def mu_scale_kernel(self) -> tuple[ScaleKernel, NDArray]:
        return _patch_kernel, np.array([self.start, math.inf, self.scale])

    def mu_scale(self, x: Any) -> Any:
        return _band(x, self.start, math.inf, self.scale)

    def describe(self) -> str:
        return f"×{self.scale:g} from {self.start:g} m on"


@dataclass(frozen=True)
class Table(Profile):
    """s linear between rows (x [m], s [-]), held beyond the ends; 2 to 10^6 rows, x
    strictly increasing, s in (0, 100] (see :meth:`Road.from_csv`)."""

    xs: tuple[float, ...] = ()
    ss: tuple[float, ...] = ()

    name: ClassVar[str] = "table"

    def __post_init__(self) -> None:
        xs, ss = tuple(float(v) for v in self.xs), tuple(float(v) for v in self.ss)
        _check_table(xs, ss)
        object.__setattr__(self, "xs", xs)
        object.__setattr__(self, "ss", ss)

    @functools.cached_property
    def _arrays(self) -> tuple[NDArray, NDArray]:  # made once: np.interp on tuples converts
        return np.array(self.xs), np.array(self.ss)

    def mu_scale_kernel(self) -> tuple[ScaleKernel, NDArray]:
        return _table_kernel, np.concatenate(self._arrays)

    def mu_scale(self, x: Any) -> Any:
        if isinstance(x, float) or np.ndim(x) == 0:  # one cart, each step: a bisection
            return bisect_interp(self.xs, self.ss, float(x))
        return np.interp(x, *self._arrays)  # a binary search per element, in C

    def describe(self) -> str:
        return f"table of {len(self.xs)} points"


PROFILES: Registry[type[Profile]] = Registry(
    "roads",
    "road",
    {cls.name: cls for cls in (Uniform, Patch, Step, Table)},
    subclass_of(Profile, "a road profile"),
)
"""The road profiles a SPEC names: the built-ins and plug-ins (:mod:`mjtraction.registry`)."""


@dataclass(frozen=True)
class Road:
    """The road and what resists motion on it (see the module doc); default: the paper's.

    kind: the friction profile's name: 'uniform', 'patch', 'step' or 'table' with the four
        fields below as its parameters, or (set from it) ``mu_profile``'s
    start: where the patch or step begins [m]
    length: the patch's length [m] (patch only)
    scale: the friction level's factor on the patch / after the step [-], in (0, 100]
    table: ((x [m], ...), (s [-], ...)) for 'table', 2 to 10^6 rows (see :meth:`from_csv`)
    grade: slope [%], positive uphill in +x, within ±100
    rolling: rolling-resistance coefficient C_rr [-], >= 0
    drag: aerodynamic drag per unit mass ρ C_d A / (2 m) [1/m], >= 0
    g: gravitational acceleration [m/s²] (grade and rolling resistance)
    v_roll: the speed over which rolling resistance changes sign, tanh(v / v_roll) [m/s]
    mu_profile: a :class:`Profile` object (a built-in or anyone's) in place of kind and
        its four fields, which then stay at their defaults; :attr:`friction_profile` is the
        profile either way
    The grade is one number, not a function of x: the MuJoCo cart tilts gravity once.
    """

    kind: str = "uniform"
    start: float = 0.0
    length: float = math.inf
    scale: float = 1.0
    table: tuple[tuple[float, ...], tuple[float, ...]] = field(default=((), ()))
    grade: float = 0.0
    rolling: float = 0.0
    drag: float = 0.0
    g: float = 9.81
    v_roll: float = 0.01
    mu_profile: Profile | None = None

    # the profile object, from mu_profile or from kind and its fields
    _profile: Profile = field(default_factory=Uniform, init=False, repr=False, compare=False)

    name: ClassVar[str] = "road"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "_profile", self._make_profile())
        set_(self, "kind", self._profile.name or type(self._profile).__name__)
        grade = check_finite("grade", self.grade)
        if abs(grade) > MAX_GRADE:
            raise ValueError(f"grade must be within ±{MAX_GRADE:g} %, got {grade:g}")
        set_(self, "grade", grade)
        set_(self, "rolling", check_positive("road.rolling", self.rolling, allow_zero=True))
        if self.rolling > 1:
            raise ValueError(f"road.rolling (C_rr) must be <= 1, got {self.rolling:g}")
        set_(self, "drag", check_positive("road.drag", self.drag, allow_zero=True))
        set_(self, "g", check_positive("road.g", self.g))
        set_(self, "v_roll", check_positive("road.v_roll", self.v_roll))

    def _make_profile(self) -> Profile:
        prof = self.mu_profile
        if prof is not None:
            if not isinstance(prof, Profile):
                raise ValueError(
                    f"road.mu_profile must be a mjtraction.road.Profile, got {type(prof).__name__}"
                )
            legacy = (self.start, self.length, self.scale, self.table)
            if self.kind not in ("uniform", prof.name) or legacy != _UNSET:
                raise ValueError(
                    "road: with mu_profile, give the profile's parameters on the profile, "
                    "not as road.kind, start, length, scale or table"
                )
            return prof
        if self.kind not in KINDS:
            raise ValueError(
                f"road kind must be one of {', '.join(KINDS)}, got {self.kind!r} (a "
                f"registered profile ({', '.join(PROFILES)}) is Road(mu_profile=...))"
            )
        set_ = object.__setattr__
        set_(self, "start", check_finite("road.start", self.start))
        length = float(self.length)
        if not length > 0:
            raise ValueError(f"road.length must be > 0, got {self.length!r}")
        set_(self, "length", length)
        set_(self, "scale", _scale("road.scale", self.scale))
        xs, ss = self.table
        if self.kind == "table":
            table = Table(tuple(xs), tuple(ss))
            set_(self, "table", (table.xs, table.ss))
            return table
        if xs or ss:
            raise ValueError(f"road.table is for kind 'table', not {self.kind!r}")
        if self.kind == "step" and not math.isinf(float(self.length)):
            raise ValueError("a road step has no length (it holds from start on): use a patch")
        if self.kind == "patch":
            return Patch(self.start, self.length, self.scale)
        return Step(self.start, self.scale) if self.kind == "step" else Uniform()

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_csv(cls, path: str | os.PathLike, **kw: Any) -> Road:
        """A 'table' road from a CSV with a header row and columns x [m], scale [-].

        The file must be a regular file of at most MAX_TABLE_BYTES (a FIFO, a device or a
        folder is refused before anything is read), UTF-8 text (a leading byte-order mark
        is allowed) and hold at most MAX_TABLE_ROWS rows."""
        table = read_two_columns(
            path, ("x", "scale"), limit=MAX_TABLE_BYTES, max_rows=MAX_TABLE_ROWS, what="road file"
        )
        return cls(kind="table", table=table, **kw)

    # -- what the engines ask -------------------------------------------------------------
    @property
    def friction_profile(self) -> Profile:
        """The friction profile s(x), an object (:class:`Profile`)."""
        return self._profile

    def mu_scale_kernel(self) -> tuple[ScaleKernel, NDArray] | None:
        """The profile's scalar kernel (fn, params), s = fn(x, params), or None where it has
        none (then only the Python paths can run it); the level's factor is s·cos θ."""
        return self._profile.mu_scale_kernel()

    @property
    def uniform(self) -> bool:
        """True when the friction level is the same everywhere (s = 1)."""
        return self._profile.uniform

    @property
    def flat(self) -> bool:  # no grade
        return self.grade == 0.0

    @property
    def resists(self) -> bool:
        """True when something besides the tyre acts along the road (grade, rolling, drag)."""
        return self.grade != 0.0 or self.rolling > 0.0 or self.drag > 0.0

    @property
    def trivial(self) -> bool:
        """The paper's road: uniform, flat, nothing resists."""
        return self.uniform and not self.resists

    @property
    def theta(self) -> float:
        """The grade's angle θ = atan(grade / 100) [rad]."""
        return math.atan(self.grade / 100.0)

    def profile(self, x: Any) -> Any:
        """s(x) [-], the friction profile alone (floats stay floats, arrays broadcast)."""
        return self._profile.mu_scale(x)

    def level_scale(self, x: Any) -> Any:
        """The friction level's factor at contact point x [m]: s(x)·cos θ [-]."""
        s = self.profile(x)
        return s if self.grade == 0.0 else s * math.cos(self.theta)

    def resistance(self, v: Any, *, gravity: bool = True) -> Any:
        """e(v) [m/s²]: what decelerates the body besides the tyre (gravity along the
        grade, rolling resistance, drag), positive against +x motion. ``gravity=False``:
        without the grade's g sin θ (MuJoCo applies gravity itself). :func:`resistance_at`."""
        e = resistance_at(self.resistance_params(gravity), v)
        return float(e) if np.ndim(e) == 0 else e

    def resistance_params(self, gravity: bool = True) -> tuple[float, ...]:
        g_sin = self.g * math.sin(self.theta) if self.grade and gravity else 0.0
        return (g_sin, self.rolling, self.g, math.cos(self.theta), self.v_roll, self.drag)

    def describe(self) -> str:
        """One line for reports and logs."""
        out = [self._profile.describe()]
        if self.grade:
            out.append(f"grade {self.grade:g} %")
        if self.rolling:
            out.append(f"C_rr {self.rolling:g}")
        if self.drag:
            out.append(f"drag {self.drag:g} 1/m")
        return ", ".join(out)


def _scale(name: str, value: float) -> float:
    s = check_positive(name, value)
    if s > MAX_SCALE:
        raise ValueError(f"{name} must be in (0, {MAX_SCALE:g}], got {s:g}")
    return s


def bisect_interp(xs: Sequence[float], ss: Sequence[float], x: float) -> float:
    """np.interp(x, xs, ss) for one x in O(log len(xs)): s linear between the rows (xs[j],
    ss[j]) around x, ss[0] / ss[-1] beyond the ends, NaN for NaN; xs strictly increasing.

    The same bracket and the same arithmetic as NumPy's interp (slope·(x − xs[j]) + ss[j],
    ss[j] at a row), so the value is the same double; bisect.bisect_right does the search.
    """
    if x != x:
        return math.nan
    j = bisect.bisect_right(xs, x) - 1  # xs[j] <= x < xs[j + 1]
    if j < 0:
        return ss[0]
    if j >= len(xs) - 1:
        return ss[-1]
    x0, s0 = xs[j], ss[j]
    if x == x0:
        return s0
    slope = (ss[j + 1] - s0) / (xs[j + 1] - x0)
    s = slope * (x - x0) + s0
    if s != s:  # an infinite span: NumPy's fallbacks
        s = slope * (x - xs[j + 1]) + ss[j + 1]
        if s != s and s0 == ss[j + 1]:
            s = s0
    return s


def _check_table(xs: tuple[float, ...], ss: tuple[float, ...]) -> None:
    if len(xs) != len(ss):
        raise ValueError(f"road table columns differ in length: {len(xs)} x vs {len(ss)} scale")
    if len(xs) < 2:
        raise ValueError("a road table needs at least 2 rows (x [m], scale [-])")
    if len(xs) > MAX_TABLE_ROWS:
        raise ValueError(f"a road table has at most {MAX_TABLE_ROWS} rows, got {len(xs)}")
    x, s = np.array(xs), np.array(ss)  # vectorised: a 10^6-row Road builds in 0.6 s, not 1.7
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        check_finite("road table x", xs[bad[0]])  # raises, naming the value
    bad = np.flatnonzero(~((s > 0) & (s <= MAX_SCALE)))  # NaN fails both
    if bad.size:
        _scale("road table scale", ss[bad[0]])  # raises, naming the value
    if not (np.diff(x) > 0).all():
        raise ValueError("road table x must be strictly increasing")
