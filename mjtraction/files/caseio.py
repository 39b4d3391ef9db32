"""A run's case and provenance, written beside its data and read back: what every saved
result carries (CSV header lines, NetCDF attributes, Parquet metadata, sweep results).

:func:`case_to_dict` writes a :class:`~mjtraction.case.Case` as plain JSON values: each model
(friction, controller, observer, road, sensors, actuator, estimator, plant) by its class
(``module:QualName``; only mjtraction's own classes and registered plug-ins' are rebuilt,
:mod:`mjtraction.registry`) and its init fields, tuples
and arrays tagged so that :func:`case_from_dict` gives back an equal case.
:func:`provenance` adds the engine, its options and the package versions;
:func:`load` reads a saved trajectory back with its case.

>>> from mjtraction import Case
>>> from mjtraction.files.caseio import case_from_dict, case_to_dict
>>> case = Case.from_specs(friction="lugre", controller="slip", x_r=2.0)
>>> case_from_dict(case_to_dict(case)) == case
True
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mjtraction.case import Case, Trajectory

__all__ = [
    "CASE_KEY",
    "FORMAT",
    "case_from_dict",
    "case_from_json",
    "case_to_dict",
    "case_to_json",
    "load",
    "package_versions",
    "provenance",
    "read_metadata",
]

FORMAT = "mjtraction.case/1"
"""The format tag of a case written by :func:`case_to_dict`."""
CASE_KEY = "mjtraction_case"
"""The attribute / metadata key / CSV header key under which files carry the case (JSON)."""
_OWN = "mjtraction."
_VERSIONED = ("mjtraction", "mujoco", "numpy", "scipy", "numba", "clarabel")


def _encode(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        fields = {
            f.name: _encode(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init
        }
        return {"__class__": f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
    if isinstance(value, np.ndarray):
        return {"__array__": _encode(value.tolist()), "dtype": str(value.dtype)}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    if isinstance(value, list):
        return [_encode(v) for v in value]
    if isinstance(value, Mapping):
        return {"__dict__": [[_encode(k), _encode(v)] for k, v in value.items()]}
    if isinstance(value, np.generic):
        return _encode(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return {"__float__": repr(value)}  # inf, -inf, nan: JSON has no such numbers
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise ValueError(f"cannot write {type(value).__name__} {value!r} into a case file")


def _class(name: str) -> type:
    module, _, qual = name.partition(":")
    own = module == "mjtraction" or module.startswith(_OWN)
    if not qual or not (own or _plugin(name)):
        raise ValueError(
            f"the case names class {name!r}, not one of mjtraction's own or a registered "
            "plug-in's: it cannot be rebuilt from the file (the data can: "
            "Trajectory.load_columns)"
        )
    obj: Any = importlib.import_module(module)
    for part in qual.split("."):
        obj = getattr(obj, part)
    if not (isinstance(obj, type) and dataclasses.is_dataclass(obj)):
        raise ValueError(f"the case names {name!r}, which is not a model class")
    return obj


def _plugin(name: str) -> bool:
    """A class registered as a plug-in (mjtraction.registry), installed or by decorator."""
    from mjtraction.registry import trusted_class

    return trusted_class(name)


def _decode(value: Any) -> Any:
    if isinstance(value, list):
        return [_decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    if "__class__" in value:
        cls = _class(value["__class__"])
        return cls(**{k: _decode(v) for k, v in value["fields"].items()})
    if "__array__" in value:
        return np.array(_decode(value["__array__"]), dtype=value["dtype"])
    if "__tuple__" in value:
        return tuple(_decode(v) for v in value["__tuple__"])
    if "__dict__" in value:
        return {_decode(k): _decode(v) for k, v in value["__dict__"]}
    if "__float__" in value:
        return float(value["__float__"])
    raise ValueError(f"unknown entry in a case file: {sorted(value)}")


def case_to_dict(case: Case) -> dict[str, Any]:
    """The case as JSON-able values (module doc); :func:`case_from_dict` inverts it."""
    return {"format": FORMAT, "case": _encode(case)}


def case_from_dict(doc: Mapping[str, Any]) -> Case:
    """The case :func:`case_to_dict` wrote (validated again by its classes)."""
    from mjtraction.case import Case

    if not isinstance(doc, Mapping) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, Mapping) else type(doc).__name__
        raise ValueError(f"not a case written by mjtraction ({FORMAT}): format {got!r}")
    case = _decode(doc["case"])
    if not isinstance(case, Case):
        raise ValueError(f"the case file holds a {type(case).__name__}, not a Case")
    return case


def case_to_json(case: Case) -> str:
    """:func:`case_to_dict` as one line of JSON."""
    return json.dumps(case_to_dict(case), separators=(",", ":"), allow_nan=False)


def case_from_json(text: str) -> Case:
    """The case from :func:`case_to_json`'s text."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"the case is not valid JSON: {e}") from None
    return case_from_dict(doc)


def package_versions() -> dict[str, str]:
    """The versions of mjtraction and the packages its results depend on (absent: '')."""
    from importlib import metadata

    from mjtraction import __version__

    out = {"mjtraction": __version__}
    for name in _VERSIONED[1:]:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = ""
    return out


def provenance(engine: str, options: Mapping[str, Any] | None = None) -> dict[str, str]:
    """What made a result, as string attributes: engine, its options (JSON), versions
    (JSON). Options that are not plain values are written as their repr."""
    opts = {}
    for k, v in (options or {}).items():
        try:
            opts[k] = _encode(v)
        except ValueError:
            opts[k] = repr(v)
    return {
        "engine": engine,
        "engine_options": json.dumps(opts, separators=(",", ":")),
        "versions": json.dumps(package_versions(), separators=(",", ":")),
    }


def load(path: str | os.PathLike) -> Trajectory:
    """A trajectory saved by :meth:`Trajectory.save` (.csv, .nc, .parquet, .npz) with its
    case and engine, as it was run. A file without a case (written before 0.2.0, or .npz,
    which carries none) is refused: :meth:`Trajectory.load_columns` reads its columns."""
    from mjtraction.case import Trajectory

    path = Path(path)
    meta = read_metadata(path)
    if CASE_KEY not in meta:
        raise ValueError(f"{path}: no case in the file; Trajectory.load_columns reads its data")
    cols = Trajectory.load_columns(path)
    case = case_from_json(meta[CASE_KEY])
    options = json.loads(meta.get("engine_options", "{}"))
    missing = [k for k in ("t", "x", "v", "v_s", "u", "f") if k not in cols]
    if missing:
        raise ValueError(f"{path}: no column(s) {', '.join(missing)}")
    return Trajectory(
        t=cols["t"],
        x=cols["x"],
        v=cols["v"],
        v_s=cols["v_s"],
        u=cols["u"],
        f=cols["f"],
        v_s_hat=cols.get("v_s_hat"),
        mu_hat=cols.get("mu_hat"),
        case=case,
        engine=meta.get("engine", "analytic"),
        options={k: _decode(v) for k, v in options.items()},
    )


def read_metadata(path: str | os.PathLike) -> dict[str, str]:
    """The string metadata a saved result carries: NetCDF global attributes, Parquet
    key-value metadata, a CSV's ``# key: value`` lines (after the data); NPZ: none."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".nc":
        import xarray as xr

        with xr.open_dataset(path, engine="scipy") as ds:
            return {str(k): str(v) for k, v in ds.attrs.items()}
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        raw = pq.read_schema(path).metadata or {}
        return {
            k.decode(): v.decode() for k, v in raw.items() if not k.lower().startswith(b"pandas")
        }
    if suffix == ".csv":  # ``# key: value`` lines after the data
        out = {}
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("# "):
                    key, sep, val = line[2:].rstrip("\n").partition(": ")
                    if sep:
                        out[key] = val
        return out
    return {}
