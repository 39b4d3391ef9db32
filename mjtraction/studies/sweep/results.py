"""A sweep's results as a labelled Dataset, and its files (NetCDF, Parquet, CSV).

Output files are checked before any work (:func:`check_output_path`) and written whole or
not at all; :func:`save_outputs` writes a table and its figure as a unit.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.case import Case
from mjtraction.closedloop.metrics import SETTLING_BAND
from mjtraction.files.atomic import atomic_path, check_output_path
from mjtraction.files.caseio import case_to_json, provenance, read_metadata
from mjtraction.files.inputfile import check_input
from mjtraction.studies.sweep.grid import Grid

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

__all__ = [
    "METRICS",
    "OUTCOMES",
    "RESULT_SUFFIXES",
    "check_output_path",
    "load_results",
    "make_dataset",
    "save_outputs",
    "save_results",
]

OUTCOMES = ("converged", "diverged", "undecided", "failed")
"""What a case's ``outcome`` may be: the rule is
:func:`mjtraction.analysis.describing.outcome_arrays`
(docs/analysis.md). "failed": a model, law or step produced NaN or inf; the Dataset's
``reason`` says which and when ('' for the other outcomes)."""
METRICS = {
    "settling_time": "s",
    "overshoot": "1",
    "peak_slip": "m/s",
    "peak_u": "m/s^2",
    "final_error": "m",
}
RESULT_SUFFIXES = (".nc", ".parquet", ".csv")
MAX_RESULTS_BYTES = 2**30  # [bytes] read back: 10^6 cases of ~300 bytes as CSV text, x3


def make_dataset(
    base: Case,
    grid: Grid,
    engine: str,
    parts: list[Mapping[str, NDArray]],
    *,
    window: float,
    tol: float,
    options: Mapping[str, Any],
    resumed: int,
    retried: int,
) -> xr.Dataset:
    """The Dataset over ``grid`` from the chunks' arrays ``parts`` (in flat case order)."""
    import xarray as xr

    flat = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in ("outcome", *METRICS)}
    flat["reason"] = np.concatenate(
        [np.asarray(p.get("reason", np.full(len(p["outcome"]), "")), dtype=str) for p in parts]
    )
    dims = grid.names
    coords = {n: np.array(v) for n, v in grid.axes}
    data = {
        "outcome": (
            dims,
            flat["outcome"].astype(str).reshape(grid.shape),
            {"long_name": "closed-loop outcome", "values": " ".join(OUTCOMES)},
        ),
        "reason": (
            dims,
            flat["reason"].astype(str).reshape(grid.shape),
            {"long_name": "why the case failed ('' unless its outcome is failed)"},
        ),
    }
    for k, unit in METRICS.items():
        data[k] = (dims, flat[k].astype(float).reshape(grid.shape), {"units": unit})
    prov = provenance(engine, options)
    return xr.Dataset(
        data,
        coords=coords,
        attrs={
            "engine": engine,
            "base_case": _case_text(base),  # mjtraction.files.caseio.case_from_json reads it
            "duration": base.duration,
            "output_dt": base.output_dt,
            "window": window,
            "tol": tol,
            "settling_band": SETTLING_BAND,
            "engine_options": prov["engine_options"],
            "versions": prov["versions"],
            "chunks_resumed": resumed,
            "chunk_retries": retried,
        },
    )


# --------------------------------------------------------------------------- paths
def _check_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in RESULT_SUFFIXES:
        raise ValueError(f"sweep output must end in .nc, .parquet or .csv, got {path.name!r}")
    return suffix


def _check_dataset(ds: xr.Dataset) -> None:
    if "outcome" not in ds or not np.isin(ds["outcome"].values, OUTCOMES).all():
        raise ValueError("refusing to write a sweep with missing or unknown outcomes")


def _case_text(base: Case) -> str:
    """The base case as JSON; its repr where a model of one's own holds a function."""
    try:
        return case_to_json(base)
    except ValueError:
        return repr(base)


def _table_metadata(ds: xr.Dataset) -> dict[str, str]:
    """The Dataset's attributes as strings, and its variables' units (JSON) as ``units``."""
    units = {str(k): str(v.attrs["units"]) for k, v in ds.variables.items() if "units" in v.attrs}
    return {**{str(k): str(v) for k, v in ds.attrs.items()}, "units": json.dumps(units)}


def _write(ds: xr.Dataset, tmp: Path, suffix: str) -> None:
    """NetCDF keeps the attributes itself; Parquet gets them as schema metadata, CSV as
    ``# key: value`` lines after the rows (:func:`load_results` reads both back)."""
    if suffix == ".nc":
        ds.to_netcdf(tmp)
        return
    df = ds.to_dataframe().reset_index()
    meta = _table_metadata(ds)
    if suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(df, preserve_index=False)
        schema_meta = {**(table.schema.metadata or {})}
        schema_meta.update({k.encode(): v.encode() for k, v in meta.items()})
        pq.write_table(table.replace_schema_metadata(schema_meta), tmp)
    else:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            df.to_csv(fh, index=False)
            fh.writelines(f"# {k}: {v}\n" for k, v in meta.items())


# --------------------------------------------------------------------------- files
def save_results(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write a sweep Dataset as NetCDF (.nc), Parquet (.parquet) or CSV (.csv), atomically.

    Parquet and CSV hold the flat table (one row per case, grid columns first); NetCDF keeps
    the grid and the attributes. A Dataset with a missing outcome is refused.
    """
    path = Path(path)
    suffix = _check_suffix(path)
    _check_dataset(ds)
    with atomic_path(path) as tmp:
        _write(ds, tmp, suffix)
    return path


def save_outputs(
    ds: xr.Dataset,
    path: str | os.PathLike,
    fig: Figure | None = None,
    plot: str | os.PathLike | None = None,
    *,
    dpi: int = 110,
) -> list[Path]:
    """Write the table ``path`` and the figure ``fig`` to ``plot`` as a unit: both or neither.

    Both go to temp files first; only when both are written whole do they replace their
    targets (the figure first); if the table's rename then fails, the new figure is
    removed again. The figure is closed.
    """
    path = Path(path)
    suffix = _check_suffix(path)
    _check_dataset(ds)
    if (fig is None) != (plot is None):
        raise ValueError("give both fig and plot, or neither")
    if fig is None or plot is None:  # both None (checked above)
        return [save_results(ds, path)]
    import matplotlib.pyplot as plt

    plot = Path(plot)
    figure_placed = False
    try:
        with atomic_path(path) as tmp_table:
            _write(ds, tmp_table, suffix)
            with atomic_path(plot) as tmp_fig:
                fig.savefig(tmp_fig, dpi=dpi)
            figure_placed = True
    except BaseException:
        if figure_placed:  # the table's rename failed after the figure's
            plot.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return [path, plot]


def load_results(path: str | os.PathLike) -> xr.Dataset:
    """Read back what :func:`save_results` wrote, as a Dataset over the grid."""
    import pandas as pd
    import xarray as xr

    path = Path(path)
    suffix = path.suffix.lower()
    check_input(path, limit=MAX_RESULTS_BYTES, what="sweep file")  # a FIFO would block
    if suffix == ".nc":
        with xr.open_dataset(path) as ds:
            out = ds.load()
        out["outcome"] = out["outcome"].astype(str)
        if "reason" in out:
            out["reason"] = out["reason"].astype(str)
        return out
    if suffix not in (".parquet", ".csv"):
        raise ValueError(f"sweep file must end in .nc, .parquet or .csv, got {path.name!r}")
    if suffix == ".parquet":
        df = pd.read_parquet(path)
    else:  # an empty reason reads back as a missing string: ''
        df = pd.read_csv(path, comment="#", dtype={"reason": "string"})
    dims = [c for c in df.columns if c not in ("outcome", "reason") and c not in METRICS]
    if "reason" in df:
        df["reason"] = df["reason"].fillna("").astype(str)
    ds = xr.Dataset.from_dataframe(df.set_index(dims))
    ds["outcome"] = ds["outcome"].astype(str)
    meta = read_metadata(path)
    units = json.loads(meta.pop("units", "{}"))
    for k, unit in units.items():
        if k in ds.variables:
            ds[k].attrs["units"] = unit
    ds.attrs.update(meta)
    return ds
