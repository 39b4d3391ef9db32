"""Named tyre-road surfaces from published coefficient tables, each with its source.

A :class:`Surface` is a curve μ(λ) [-] of the slip ratio λ, Burckhardt's or Pacejka's, with
the numbers as published; its peak μ, the slip at the peak and the locked-wheel fraction
μ(1)/μ_peak are computed from them when it is made (:attr:`Surface.mu_peak`,
:attr:`~Surface.slip_peak`, :attr:`~Surface.locked_over_peak`), never typed in.
:meth:`Surface.friction` gives the friction model at a gravity, level = g·μ_peak:

    surface("wet-asphalt").friction(g=9.81)   # a Burckhardt model, peak 7.86 m/s²

and a friction SPEC names one as ``surface:name=snow[,scale=S,g=G,v_min=V]``
(:func:`mjtraction.specstrings.make_friction`). A user's surface is
``Surface.burckhardt("my-road", c1, c2, c3, source=...)`` (or ``Surface.magic_formula``), or
the SPEC ``burckhardt:c1=..,c2=..,c3=..`` at the plant's level. The table with the computed
columns is in docs/surfaces.md (:func:`markdown_table` writes it; a test keeps the two equal).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from mjtraction.friction.base import Array
from mjtraction.friction.tyres import Adhesion, Burckhardt
from mjtraction.params import check_positive

__all__ = ["BURCKHARDT_SOURCE", "MAGIC_FORMULA_SOURCE", "SURFACES", "Surface", "surface"]

BURCKHARDT_SOURCE = (
    "M. Burckhardt, Fahrwerktechnik: Radschlupf-Regelsysteme, Vogel, Würzburg 1993; "
    "tabulated in U. Kiencke & L. Nielsen, Automotive Control Systems, Springer, 2nd ed. 2005"
)
MAGIC_FORMULA_SOURCE = (
    "MathWorks, Simscape Driveline, Tire-Road Interaction (Magic Formula), table of typical "
    "coefficients (https://www.mathworks.com/help/sdl/ref/tireroadinteractionmagicformula.html)"
)

_COEFFICIENTS = {"burckhardt": ("c1", "c2", "c3"), "magic-formula": ("B", "C", "D", "E")}


@dataclass(frozen=True)
class Surface:
    """A road surface: a published μ(λ) curve and what follows from it.

    name: the surface's name (a SPEC's ``name=``)
    model: ``burckhardt`` (μ = c1(1 − e^(−c2 λ)) − c3 λ) or ``magic-formula``
        (μ = D sin(C atan(Bλ − E(Bλ − atan Bλ))))
    coefficients: the published numbers, (name, value) pairs: c1, c2, c3 or B, C, D, E [-]
    source: where they are published
    note: what the source says about them, or where sources disagree

    Computed from the coefficients (not arguments):
    mu_peak: the peak friction coefficient [-]
    slip_peak: the slip ratio of the peak [-] (1 where μ rises over all of [0, 1])
    locked_over_peak: μ(1)/μ_peak [-], what a locked wheel keeps of the peak
    """

    name: str
    model: str
    coefficients: tuple[tuple[str, float], ...]
    source: str
    note: str = ""

    MODELS: ClassVar[tuple[str, ...]] = tuple(_COEFFICIENTS)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"surface name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.source, str) or not self.source.strip():
            raise ValueError(f"surface {self.name}: source must say where the numbers come from")
        if self.model not in _COEFFICIENTS:
            raise ValueError(
                f"surface {self.name}: model must be one of {', '.join(_COEFFICIENTS)}, "
                f"got {self.model!r}"
            )
        want = _COEFFICIENTS[self.model]
        got = tuple(k for k, _ in self.coefficients)
        if got != want:
            raise ValueError(
                f"surface {self.name}: a {self.model} surface takes coefficients "
                f"{', '.join(want)} in that order, got {', '.join(got) or '(none)'}"
            )
        coef = tuple((k, float(v)) for k, v in self.coefficients)
        object.__setattr__(self, "coefficients", coef)
        if self.model == "magic-formula":
            check_positive(f"surface {self.name}: D", self.params["D"])
        self._shape()  # validates the curve's own coefficients (ValueError by name)

    # Computed on first use, not at construction: the library's surfaces are built when
    # mjtraction.friction is imported, and evaluating a curve compiles its kernel (numba),
    # which `import mjtraction` must not pay (tests/test_video_lean.py).
    @cached_property
    def slip_peak(self) -> float:
        """The slip ratio of the peak [-] (1 where μ rises over all of [0, 1])."""
        return float(self._shape().peak_ratio)

    @cached_property
    def mu_peak(self) -> float:
        """The peak friction coefficient [-]."""
        return self._scale() * float(self._shape().of_ratio(self.slip_peak))

    @cached_property
    def locked_over_peak(self) -> float:
        """μ(1)/μ_peak [-]: what a locked wheel keeps of the peak."""
        return float(self._shape().of_ratio(1.0))

    @classmethod
    def burckhardt(
        cls, name: str, c1: float, c2: float, c3: float, *, source: str, note: str = ""
    ) -> Surface:
        """A Burckhardt surface (:class:`~mjtraction.friction.Burckhardt`'s c1, c2, c3)."""
        return cls(name, "burckhardt", (("c1", c1), ("c2", c2), ("c3", c3)), source, note)

    @classmethod
    def magic_formula(
        cls, name: str, B: float, C: float, D: float, E: float, *, source: str, note: str = ""
    ) -> Surface:
        """A Pacejka magic-formula surface (peak D; :class:`~mjtraction.friction.Adhesion`)."""
        coef = (("B", B), ("C", C), ("D", D), ("E", E))
        return cls(name, "magic-formula", coef, source, note)

    @property
    def params(self) -> dict[str, float]:
        """The coefficients by name."""
        return dict(self.coefficients)

    def _scale(self) -> float:
        """μ_peak over the unit-peak shape's peak: c's own for Burckhardt, D for Pacejka."""
        p = self.params
        if self.model == "burckhardt":
            return Burckhardt(c1=p["c1"], c2=p["c2"], c3=p["c3"]).mu_peak
        return p["D"]

    def _shape(self, level: float = 1.0, v_min: float = 0.1) -> Adhesion | Burckhardt:
        p = self.params
        if self.model == "burckhardt":
            return Burckhardt(level=level, c1=p["c1"], c2=p["c2"], c3=p["c3"], v_min=v_min)
        return Adhesion(level=level, B=p["B"], C=p["C"], E=p["E"], v_min=v_min)

    def friction(
        self, g: float = 9.81, scale: float = 1.0, v_min: float = 0.1
    ) -> Adhesion | Burckhardt:
        """The friction model of this surface at gravity ``g`` [m/s²]: its traction is
        scale·g·μ(λ) [m/s²] (level = scale·g·μ_peak); ``v_min``: the slip ratio's speed
        floor [m/s] (see :class:`~mjtraction.friction.Adhesion`)."""
        g = check_positive("g", g)
        scale = check_positive("scale", scale)
        return self._shape(level=scale * g * self.mu_peak, v_min=v_min)

    def mu(self, slip: ArrayLike) -> Array:
        """μ [-] at slip ratio ``slip`` [-] (odd in the slip; held at μ(1) beyond |λ| = 1 for
        Burckhardt, the magic formula's own value there for Pacejka)."""
        return self.friction(g=1.0).of_ratio(np.asarray(slip, dtype=float))


# --------------------------------------------------------------------------- the tables
# Burckhardt's six surfaces as Kiencke & Nielsen tabulate them. Checked: the dry-asphalt set
# (1.2801, 23.99, 0.52) is the same in two independent simulation codes
# (rdanielsn/abs-simulation, src/abs_simulation/braking_model.py, and
# Kurma-Eshwar-Sai-Srinivas/ABS-Simulink, trash/input.m); for the other five no second
# source could be reached from this project's reference index, so they rest on the book's
# table as it is widely quoted. An internal check each set passes: the curves were fitted to
# round peaks, and the computed peaks land on them (1.17 at 0.17, 0.80 at 0.13, 1.00 at
# 0.40, 0.38 at 0.14, 0.19 at 0.06), which a digit lost in c2 or c3 would move.
_BURCKHARDT = {
    "dry-asphalt": (1.2801, 23.99, 0.52),
    "wet-asphalt": (0.857, 33.822, 0.347),
    "dry-cobblestones": (1.3713, 6.4565, 0.6691),
    "wet-cobblestones": (0.4004, 33.708, 0.1204),
    "snow": (0.1946, 94.129, 0.0646),
    "ice": (0.05, 306.39, 0.0),
}
_ICE_NOTE = "c3 = 0: μ rises over all of [0, 1], so its peak is the locked wheel's"

# MathWorks' magic-formula table (pavement conditions dry, wet, snow, ice), as used across
# Simscape examples. The dry set's B, C, E are the paper-era dry road of Adhesion's defaults
# (Bakker, Nyborg & Pacejka 1987 form); one independent code (MATLABCoder/SDIntro_EV,
# CH2_Tire/TireParam.m) uses B = 10, C = 1.9, E = 0.97 with D = 0.9 instead of 1: the same
# shape at a lower peak. The wet, snow and ice rows could not be checked against a second
# source here.
_MAGIC = {
    "mf-dry": (10.0, 1.9, 1.0, 0.97),
    "mf-wet": (12.0, 2.3, 0.82, 1.0),
    "mf-snow": (5.0, 2.0, 0.3, 1.0),
    "mf-ice": (4.0, 2.0, 0.1, 1.0),
}

SURFACES: dict[str, Surface] = {
    **{
        n: Surface.burckhardt(n, *c, source=BURCKHARDT_SOURCE, note=_ICE_NOTE if n == "ice" else "")
        for n, c in _BURCKHARDT.items()
    },
    **{n: Surface.magic_formula(n, *c, source=MAGIC_FORMULA_SOURCE) for n, c in _MAGIC.items()},
}
"""The built-in surfaces by name: Burckhardt's six, then the four magic-formula rows."""


def surface(name: str) -> Surface:
    """The built-in surface ``name`` (see :data:`SURFACES`)."""
    try:
        return SURFACES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown surface {name!r}; allowed: {', '.join(SURFACES)}") from None


def markdown_table(surfaces: dict[str, Surface] | None = None) -> str:
    """The surfaces as a Markdown table: coefficients and the computed columns."""
    rows = [
        "| surface | model | coefficients | peak μ | slip at peak | μ(1)/peak |",
        "|---|---|---|---:|---:|---:|",
    ]
    for s in (surfaces or SURFACES).values():
        coef = ", ".join(f"{k} = {v:g}" for k, v in s.coefficients)
        rows.append(
            f"| `{s.name}` | {s.model} | {coef} | {s.mu_peak:.3f} | {s.slip_peak:.3f} | "
            f"{s.locked_over_peak:.3f} |"
        )
    return "\n".join(rows) + "\n"
