"""Stability boundaries of a sweep: where convergence first fails along one axis."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["compare_boundaries", "critical_boundary"]


def critical_boundary(ds: xr.Dataset, along: str = "x_r") -> xr.Dataset:
    """Where convergence first fails along ``along``, for every value of the other axes.

    lower: the last value of ``along`` before the first non-converged case (NaN if even the
    first fails); upper: that first non-converged value (inf if all converge). The boundary
    lies in [lower, upper]; ``estimate`` is their midpoint.
    """
    import xarray as xr

    if along not in ds.dims:
        axes = ", ".join(map(str, ds.dims))
        raise ValueError(f"{along!r} is not an axis of this sweep; axes: {axes}")
    ds = ds.sortby(along)
    conv = (ds["outcome"] == "converged").transpose(..., along)
    vals = ds[along].values
    ok = conv.values
    first_bad = np.where(ok.all(axis=-1), len(vals), np.argmin(ok, axis=-1))
    lower = np.where(first_bad > 0, vals[np.maximum(first_bad - 1, 0)], np.nan)
    upper = np.where(first_bad < len(vals), vals[np.minimum(first_bad, len(vals) - 1)], np.inf)
    dims = conv.dims[:-1]
    coords = {d: ds[d] for d in dims}
    return xr.Dataset(
        {
            "lower": (dims, lower),
            "upper": (dims, upper),
            "estimate": (dims, np.where(np.isfinite(upper), 0.5 * (lower + upper), np.inf)),
        },
        coords=coords,
        attrs={"along": along},
    )


def compare_boundaries(a: xr.Dataset, b: xr.Dataset, along: str = "x_r") -> xr.Dataset:
    """The critical boundaries of two sweeps of one grid (e.g. the two engines) side by side.

    Returns lower/upper of each (suffixes _a, _b), ``overlap`` (the brackets [lower, upper]
    intersect: the two agree to the grid's resolution) and ``difference`` of the estimates.
    """
    ba, bb = critical_boundary(a, along), critical_boundary(b, along)
    if ba.sizes != bb.sizes or any(not np.array_equal(ba[d].values, bb[d].values) for d in ba.dims):
        raise ValueError("compare_boundaries needs two sweeps of the same grid")
    lo = np.fmax(ba["lower"].values, bb["lower"].values)
    hi = np.fmin(ba["upper"].values, bb["upper"].values)
    same_bracket = (ba["lower"].values == bb["lower"].values) | (
        np.isnan(ba["lower"].values) & np.isnan(bb["lower"].values)
    )
    out = ba.rename({k: f"{k}_a" for k in ba.data_vars}).merge(
        bb.rename({k: f"{k}_b" for k in bb.data_vars})
    )
    out["overlap"] = (ba["lower"].dims, same_bracket | (lo < hi))
    with np.errstate(invalid="ignore"):
        out["difference"] = out["estimate_b"] - out["estimate_a"]
    return out
