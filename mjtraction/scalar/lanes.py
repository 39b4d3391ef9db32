"""Lanes: cases of one structure run as one set of models whose differing numeric fields
are (N,) arrays (the batched engines' :class:`~mjtraction.closedloop.ClosedLoop`).

:func:`structure_key` says which cases can share lanes; :func:`stack` builds the lane model.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.friction import FrictionModel

__all__ = ["scalar_or_array", "stack", "structure_key"]


def _structural(obj: Any) -> tuple:
    """Fields that are not numbers: they select code, so every lane must share them."""
    out: list[tuple[Any, ...]] = []
    for f in dataclasses.fields(obj):
        val = getattr(obj, f.name)
        if isinstance(val, FrictionModel):
            out.append((f.name, type(val), _structural(val)))
        elif val is not None and not isinstance(val, int | float):
            out.append((f.name, val))
    return tuple(out)


def structure_key(case: Any) -> tuple:
    """Cases with equal keys can share one set of lane models."""
    obs = case.observer
    return (
        type(case.friction),
        _structural(case.friction),
        type(case.controller),
        _structural(case.controller),
        None if obs is None else (type(obs), _structural(obs)),
        case.duration,
        case.output_dt,
        case.control_dt,
        case.road,
        case.sensors,
        case.actuator,
        case.estimator,
    )


def stack(objs: Sequence[Any]) -> Any:
    """One instance of the objects' common dataclass whose differing fields are (N,) arrays.

    Built without __post_init__: every object was validated when it was made. ``None`` in
    u_max (no saturation) becomes inf so that mixed lanes still clip correctly; fields that
    are not numbers must be equal in every lane (:func:`structure_key`).
    """
    cls = type(objs[0])
    out = object.__new__(cls)
    for f in dataclasses.fields(cls):
        vals = [getattr(o, f.name) for o in objs]
        if isinstance(vals[0], FrictionModel):
            value = stack(vals)
        elif f.name == "u_max":
            arr = np.array([math.inf if v is None else v for v in vals], dtype=float)
            value = None if all(v is None for v in vals) else scalar_or_array(arr)
        elif not isinstance(vals[0], int | float):
            if any(v != vals[0] for v in vals):
                raise ValueError(f"{cls.__name__}.{f.name} differs between lanes")
            value = vals[0]
        else:
            value = scalar_or_array(np.asarray(vals, dtype=float))
        object.__setattr__(out, f.name, value)
    return out


def scalar_or_array(arr: NDArray) -> float | NDArray:
    """One float where every lane holds the same value, else the lanes' (N,) array."""
    return float(arr[0]) if np.all(arr == arr[0]) else arr
