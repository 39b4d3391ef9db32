"""Parameter sweeps: a grid of cases, run in chunks on any executor, as a labelled table.

>>> from mjtraction import Case
>>> from mjtraction.studies.sweep import Grid, sweep
>>> base = Case.from_specs(friction="coulomb", controller="pd", duration=60.0)
>>> grid = Grid.of({"x_r": [1, 2, 4], "controller.G2": [1.0, 1.414, 2.0]})
>>> ds = sweep(base, grid)  # doctest: +SKIP  (xarray Dataset: outcome + metrics per case)

Modules, by concern:

- :mod:`.grid`: the parameter language (``x_r``, ``controller.G2``, ``observer.scale``...),
  :class:`Grid`, :func:`apply_params`, :func:`check_parameter`;
- :mod:`.chunks`: one task (:class:`Chunk`, :func:`run_chunk`, :func:`metrics_arrays`);
- :mod:`.run`: :func:`sweep`: executors, retries, a broken pool, Ctrl-C;
- :mod:`.store`: the resume store, every chunk verified against its own cases;
- :mod:`.results`: the Dataset and its files (NetCDF, Parquet, CSV);
- :mod:`.boundaries`: :func:`critical_boundary`, :func:`compare_boundaries`;
- :mod:`.plots`: :func:`plot_stability_map`;
- :mod:`.presets`: the paper's maps, :func:`pd_step_map`, :func:`observer_scale_map`.
"""

from mjtraction.studies.sweep.boundaries import compare_boundaries, critical_boundary
from mjtraction.studies.sweep.chunks import (
    SWEEP_ENGINES,
    Chunk,
    SerialExecutor,
    metrics_arrays,
    run_chunk,
)
from mjtraction.studies.sweep.grid import MAX_CASES, Grid, apply_params, check_parameter
from mjtraction.studies.sweep.plots import plot_stability_map
from mjtraction.studies.sweep.presets import observer_scale_map, pd_step_map
from mjtraction.studies.sweep.results import (
    METRICS,
    OUTCOMES,
    check_output_path,
    load_results,
    save_outputs,
    save_results,
)
from mjtraction.studies.sweep.run import SweepError, SweepInterrupted, sweep

__all__ = [
    "MAX_CASES",
    "METRICS",
    "OUTCOMES",
    "SWEEP_ENGINES",
    "Chunk",
    "Grid",
    "SerialExecutor",
    "SweepError",
    "SweepInterrupted",
    "apply_params",
    "check_output_path",
    "check_parameter",
    "compare_boundaries",
    "critical_boundary",
    "load_results",
    "metrics_arrays",
    "observer_scale_map",
    "pd_step_map",
    "plot_stability_map",
    "run_chunk",
    "save_outputs",
    "save_results",
    "sweep",
]
