"""The outcome map of any two-axis outcome Dataset (a sweep's, or one built by hand)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from mjtraction.studies.sweep.boundaries import critical_boundary
from mjtraction.studies.sweep.results import OUTCOMES

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

__all__ = ["OUTCOME_COLORS", "plot_stability_map"]

OUTCOME_COLORS = {
    "converged": "#3a9d5d",
    "undecided": "#f2b134",
    "diverged": "#c8423b",
    "failed": "#7a7a7a",  # a numerical failure (NaN or inf), not a property of the loop
}


def plot_stability_map(
    ds: xr.Dataset | xr.DataArray,
    x: str | None = None,
    y: str | None = None,
    *,
    ax=None,
    boundary: bool = True,
    title: str | None = None,
    log: Sequence[str] = (),
    reference: Mapping[str, float] | None = None,
    reference_label: str | None = None,
    labels: Mapping[str, str] | None = None,
) -> Figure:
    """Outcome map over two axes (x horizontal, y vertical), the boundary along x drawn.

    ds: a Dataset with an ``outcome`` variable (or that DataArray) over exactly two axes of
        more than one value (select the others with ``ds.sel``), outcomes one of
        converged / diverged / undecided / failed. A sweep's Dataset is one; so is
        ``xr.Dataset({"outcome": (("observer.scale", "x_r"), table)}, coords=...)``.
    boundary: draw :func:`critical_boundary` along x (solid black);
    log: axes drawn on a log scale;
    reference: {axis: value}, a dashed line at that value (e.g. ``{"observer.scale": 1.0}``,
        the true friction level), labelled ``reference_label`` in the legend;
    labels: {axis: axis label} (default: the axis name).
    Returns the figure; draws into ``ax`` when given.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from xarray import DataArray

    if isinstance(ds, DataArray):
        ds = ds.to_dataset(name="outcome")
    if "outcome" not in ds:
        raise ValueError("plot_stability_map needs an 'outcome' variable")
    dims = [str(d) for d in ds["outcome"].dims if ds.sizes[d] > 1]
    x = x or (dims[0] if dims else None)
    y = y or next((d for d in dims if d != x), None)
    if x is None or y is None or len(dims) != 2 or {x, y} != set(dims):
        raise ValueError(
            f"plot_stability_map needs two axes with several values; this sweep "
            f"has {dims}: select the others with ds.sel(...)"
        )
    reference = dict(reference or {})
    for name, value in reference.items():
        if name not in (x, y) or not np.isfinite(value):
            raise ValueError(
                f"reference {name!r} = {value!r}: expected a finite value on axis {x!r} or {y!r}"
            )
    ds = ds.squeeze().sortby([x, y])
    o = ds["outcome"].transpose(y, x).values.astype(str)
    unknown = sorted(set(np.unique(o)) - set(OUTCOMES))
    if unknown:
        raise ValueError(f"outcomes must be one of {', '.join(OUTCOMES)}; got {unknown}")
    codes = np.zeros(o.shape, dtype=int)
    for i, name in enumerate(OUTCOMES):
        codes[o == name] = i
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.5, 4.5), layout="constrained")
    else:
        fig = ax.figure
    cmap = ListedColormap([OUTCOME_COLORS[n] for n in OUTCOMES])
    ax.pcolormesh(
        ds[x].values,
        ds[y].values,
        codes,
        cmap=cmap,
        norm=BoundaryNorm(np.arange(len(OUTCOMES) + 1) - 0.5, len(OUTCOMES)),
        shading="nearest",
    )
    shown = [n for n in OUTCOMES if n != "failed" or (o == n).any()]  # failed: if present
    handles: list = [Patch(color=OUTCOME_COLORS[n], label=n) for n in shown]
    if boundary:
        b = critical_boundary(ds, along=x)
        est = b["estimate"].values
        ax.plot(np.where(np.isfinite(est), est, np.nan), ds[y].values, "k-", lw=1.5)
        handles.append(Line2D([], [], color="k", lw=1.5, label="boundary"))
    for name, value in reference.items():
        line = ax.axhline if name == y else ax.axvline
        line(value, color="k", ls="--", lw=1)
        label = reference_label or f"{name} = {value:g}"
        handles.append(Line2D([], [], color="k", ls="--", lw=1, label=label))
    if x in log:
        ax.set_xscale("log")
    if y in log:
        ax.set_yscale("log")
    labels = dict(labels or {})
    ax.set_xlabel(labels.get(x, x))
    ax.set_ylabel(labels.get(y, y))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(title or f"{ds.attrs.get('engine', '')} sweep".strip())
    return fig
