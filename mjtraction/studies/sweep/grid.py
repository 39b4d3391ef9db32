"""The grid language: parameter names, values, and how a parameter set changes a case.

Grid parameters are named ``x_r`` or ``<part>.<field>`` with part one of plant, friction,
controller, observer and field a dataclass field of that part (``controller.G2``,
``friction.sharpness``, ``observer.K2``, ``controller.u_max``...), plus ``friction.scale``
and ``observer.scale``: the model's level as a multiple of the plant's g·μmax. Plant fields
are applied first: ``plant.c`` also sets the observer's c (the observer knows the plant)
unless the grid sets ``observer.c``, and ``plant.g_mu_max`` rescales both friction levels.

A grid holds at most :data:`MAX_CASES` cases; its cases are built on demand
(:meth:`Grid.values`, :func:`apply_params`), never all at once by the sweep.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mjtraction.case import Case
from mjtraction.friction import FrictionModel

__all__ = ["MAX_CASES", "PARTS", "Grid", "apply_params", "check_parameter"]

PARTS = ("plant", "friction", "controller", "observer")
MAX_CASES = 1_000_000  # a 1000 × 1000 map: hours of simulation on a workstation


def _fields(obj: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(obj)]


def _observer_friction(obs: Any) -> FrictionModel | None:
    """The observer's own friction model (a SlipObserver's, or one's own observer with a
    ``friction`` field), None for an observer without one."""
    fr = getattr(obs, "friction", None)
    return fr if isinstance(fr, FrictionModel) else None


def check_parameter(name: str, base: Case) -> None:
    """Raise ValueError unless ``name`` is a sweepable parameter of ``base``."""
    if name == "x_r":
        return
    if name in ("duration", "dt", "output_dt", "control_dt"):
        raise ValueError(
            f"grid parameter {name!r}: duration, output_dt and control_dt are fixed for a "
            "whole sweep (set them on the base case)"
        )
    part, dot, field = name.partition(".")
    if not dot or part not in PARTS:
        raise ValueError(
            f"grid parameter {name!r}: expected x_r or <part>.<field> with part one of "
            f"{', '.join(PARTS)}"
        )
    if part == "observer" and base.observer is None:
        raise ValueError(f"grid parameter {name!r}: the base case has no observer")
    target = {
        "plant": base.plant,
        "friction": base.friction,
        "controller": base.controller,
        "observer": base.observer,
    }[part]
    allowed = _fields(target)
    obs_fr = _observer_friction(base.observer) if part == "observer" else None
    if part == "friction" or obs_fr is not None:
        allowed.append("scale")
    if obs_fr is not None:
        allowed += [f for f in _fields(obs_fr) if f != "level"]
    if field not in allowed:
        raise ValueError(
            f"grid parameter {name!r}: {part} ({type(target).__name__}) has no field "
            f"{field!r}; allowed: {', '.join(allowed)}"
        )


def _order(name: str) -> int:
    return 0 if name.startswith("plant.") else 2 if name == "x_r" else 1


def apply_params(base: Case, params: Mapping[str, float]) -> Case:
    """``base`` with the grid parameters ``params`` set (see module doc), validated."""
    plant, fr, ctrl, obs, x_r = base.plant, base.friction, base.controller, base.observer, None
    for name in sorted(params, key=_order):
        check_parameter(name, base)
        value = float(params[name])
        part, _, field = name.partition(".")
        try:
            if name == "x_r":
                x_r = value
            elif part == "plant":
                old = plant
                plant = dataclasses.replace(plant, **{field: value})
                if field == "g_mu_max":
                    ratio = plant.g_mu_max / old.g_mu_max
                    fr = fr.with_level(fr.level * ratio)
                    obs_fr = _observer_friction(obs)
                    if obs is not None and obs_fr is not None:
                        scaled = obs_fr.with_level(obs_fr.level * ratio)
                        obs = dataclasses.replace(obs, **{"friction": scaled})
                elif (
                    field == "c"
                    and obs is not None
                    and "c" in _fields(obs)
                    and "observer.c" not in params
                ):
                    obs = dataclasses.replace(obs, **{"c": plant.c})
            elif part == "friction":
                fr = _set_friction(fr, field, value, plant.g_mu_max)
            elif part == "controller":
                ctrl = dataclasses.replace(ctrl, **{field: value})
            else:  # the observer's: check_parameter made sure there is one, with that field
                assert obs is not None
                obs_fr = _observer_friction(obs)
                if field in _fields(obs):
                    obs = dataclasses.replace(obs, **{field: value})
                else:  # scale, or a field of the observer's friction model
                    assert obs_fr is not None
                    friction = _set_friction(obs_fr, field, value, plant.g_mu_max)
                    obs = dataclasses.replace(obs, **{"friction": friction})
        except ValueError as e:
            raise ValueError(f"grid parameter {name!r} = {value:g}: {e}") from None
    changes: dict[str, Any] = {"plant": plant, "friction": fr, "controller": ctrl, "observer": obs}
    if x_r is not None:
        changes["x_r"] = x_r
    try:
        return base.replace(**changes)
    except ValueError as e:
        raise ValueError(f"grid parameters {dict(params)}: {e}") from None


def _set_friction(fr: FrictionModel, field: str, value: float, g_mu_max: float) -> FrictionModel:
    if field == "scale":
        if not value > 0:
            raise ValueError(f"scale must be > 0, got {value:g}")
        return fr.with_level(value * g_mu_max)
    return dataclasses.replace(fr, **{field: value})


@dataclass(frozen=True)
class Grid:
    """A Cartesian grid of parameter values; the first axis varies slowest.

    axes: ((name, (value, ...)), ...), names as in the module doc, values finite, at most
    :data:`MAX_CASES` cases in all.
    """

    axes: tuple[tuple[str, tuple[float, ...]], ...]

    def __post_init__(self) -> None:
        axes = []
        names = set()
        total = 1
        for name, values in self.axes:
            if not isinstance(name, str) or not name:
                raise ValueError(f"grid parameter names must be strings, got {name!r}")
            if name in names:
                raise ValueError(f"grid parameter {name!r} given twice")
            names.add(name)
            vals = np.asarray(values, dtype=float).ravel()
            if vals.size == 0:
                raise ValueError(f"grid parameter {name!r} has no values")
            if not np.all(np.isfinite(vals)):
                raise ValueError(f"grid parameter {name!r} has non-finite values")
            if len(np.unique(vals)) != vals.size:
                raise ValueError(f"grid parameter {name!r} repeats a value")
            total *= vals.size
            if total > MAX_CASES:
                raise ValueError(_too_many(total))
            axes.append((name, tuple(float(v) for v in vals)))
        if not axes:
            raise ValueError("a grid needs at least one parameter")
        object.__setattr__(self, "axes", tuple(axes))

    @classmethod
    def of(cls, spec: Mapping[str, ArrayLike] | Iterable[tuple[str, ArrayLike]]) -> Grid:
        """A grid from {name: values} (insertion order is axis order)."""
        items = spec.items() if isinstance(spec, Mapping) else spec
        return cls(tuple((n, tuple(np.asarray(v, dtype=float).ravel())) for n, v in items))

    @classmethod
    def parse(cls, texts: Sequence[str]) -> Grid:
        """A grid from CLI strings ``NAME=VALUES``, VALUES one of

        ``a:b:n`` (n points from a to b), ``log:a:b:n`` (n points log-spaced), ``v1,v2,...``.
        """
        axes = []
        for text in texts:
            name, eq, values = text.partition("=")
            name = name.strip()
            if not eq or not name:
                raise ValueError(f"grid axis {text!r}: expected NAME=VALUES")
            axes.append((name, _parse_values(name, values.strip())))
        return cls(tuple(axes))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def params(self, index: int) -> dict[str, float]:
        """The parameter values of flat case ``index`` (C order)."""
        idx = np.unravel_index(index, self.shape)
        return {n: v[i] for (n, v), i in zip(self.axes, idx, strict=True)}

    def values(self, start: int, stop: int) -> NDArray:
        """Parameter values of flat cases start .. stop − 1, one row per case (C order)."""
        if not 0 <= start <= stop <= self.size:
            raise ValueError(f"case range {start}..{stop} is outside 0..{self.size}")
        idx = np.unravel_index(np.arange(start, stop), self.shape)
        return np.column_stack(
            [np.asarray(v)[i] for (_, v), i in zip(self.axes, idx, strict=True)]
        ).reshape(stop - start, len(self.axes))

    def probe_params(self, per_axis: int = 16) -> list[dict[str, float]]:
        """Parameter sets that try each axis's values, the other axes at their first value.

        Per axis its smallest and largest value and up to ``per_axis`` evenly spaced ones
        (all of them on a short axis): enough to find a value the case or an engine refuses
        (a range), in at most about ``per_axis`` cases per axis.
        """
        first = {n: v[0] for n, v in self.axes}
        out = [first]
        for name, vals in self.axes:
            picks = set(np.linspace(0, len(vals) - 1, min(len(vals), per_axis)).round().astype(int))
            picks |= {int(np.argmin(vals)), int(np.argmax(vals))}
            out += [{**first, name: vals[i]} for i in sorted(picks) if i != 0]
        return out

    def cases(self, base: Case) -> list[Case]:
        """Every case of the grid, in flat order; bad values raise naming the parameter."""
        for name in self.names:
            check_parameter(name, base)
        return [
            apply_params(base, dict(zip(self.names, vals, strict=True)))
            for vals in itertools.product(*(v for _, v in self.axes))
        ]


def _too_many(n: int) -> str:
    return (
        f"a grid of {n:,} cases is more than the {MAX_CASES:,} allowed; use fewer points "
        "per axis or split the sweep"
    )


def _parse_values(name: str, text: str) -> tuple[float, ...]:
    def num(s: str) -> float:
        try:
            x = float(s)
        except ValueError:
            raise ValueError(f"grid parameter {name!r}: {s!r} is not a number") from None
        if not math.isfinite(x):
            raise ValueError(f"grid parameter {name!r}: {s!r} is not finite")
        return x

    parts = text.split(":")
    if len(parts) in (3, 4) and (len(parts) == 3 or parts[0] == "log"):
        log_spaced = len(parts) == 4
        a, b = num(parts[-3]), num(parts[-2])
        try:
            n = int(parts[-1])
        except ValueError:
            raise ValueError(
                f"grid parameter {name!r}: point count {parts[-1]!r} is not an integer"
            ) from None
        if n < 1:
            raise ValueError(f"grid parameter {name!r}: point count must be >= 1, got {n}")
        if n > MAX_CASES:
            raise ValueError(f"grid parameter {name!r}: {_too_many(n)}")
        if log_spaced:
            if a <= 0 or b <= 0:
                raise ValueError(f"grid parameter {name!r}: log spacing needs a, b > 0")
            return tuple(np.geomspace(a, b, n))
        return tuple(np.linspace(a, b, n))
    if ":" in text:
        raise ValueError(f"grid parameter {name!r}: {text!r} is not a:b:n, log:a:b:n or v1,v2,...")
    return tuple(num(s) for s in text.split(",") if s.strip())
