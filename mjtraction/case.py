"""What a run is and what it returns: :class:`Case` and :class:`Trajectory`, whatever the engine.

>>> from mjtraction import Case, simulate
>>> traj = simulate(Case.from_specs(controller="slip", x_r=50.0, u_max=10.0, duration=40.0))
>>> traj.x[-1]  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.control.devices import Actuator, Sensors
from mjtraction.control.estimator import FrictionEstimator
from mjtraction.control.laws import Controller, PDController
from mjtraction.control.observer import Observer, SlipObserver
from mjtraction.errors import SimulationError
from mjtraction.files.atomic import atomic_path
from mjtraction.files.inputfile import check_input
from mjtraction.friction import Coulomb, FrictionModel
from mjtraction.friction.base import check_time_constants
from mjtraction.params import PlantParams, check_finite, check_positive
from mjtraction.road import Road
from mjtraction.specstrings import (
    make_actuator,
    make_controller,
    make_estimator,
    make_friction,
    make_observer,
    make_road,
    make_sensors,
)

__all__ = ["Case", "Trajectory", "whole_multiple"]

MAX_SAMPLES = 10_000_000
# [bytes] the largest run file read back: MAX_SAMPLES rows of 8 columns as CSV text, x2
MAX_RUN_BYTES = 4 * 2**30
MAX_STEP = 1e6  # [m] the largest step command: beyond it the physics is not a cart's
MIN_STEP = 1e-9  # [m] the smallest nonzero step (below it the solvers work in subnormals)
MAX_DURATION = 1e6  # [s]
MAX_SPEED = 1e3  # [m/s] an initial speed beyond any road vehicle's


@dataclass(frozen=True)
class Case:
    """Everything that defines one closed-loop run, whatever the engine.

    plant: normalized plant (c, g·μmax)
    friction: the plant's friction model (its level is the true g·μmax·scale); None (the
        default) is Coulomb friction at the plant's g·μmax
    controller: the drive law (eq. 18, eq. 22, an open-loop torque, or one's own)
    observer: slip observer (24)-(25); when set, the controller uses v̂_s
    x_r: step command [m]
    duration: simulated time [s], a whole multiple of output_dt
    output_dt: output sampling interval [s] (an engine's own step is an engine option:
        the analytic solver steps adaptively, MuJoCo's physics step is ``physics_dt``)
    control_dt: the law's sample period [s] with zero-order hold; None (default): the law
        acts in continuous time (analytic engines) or every physics step (MuJoCo)
    road: the road (friction profile, grade, resistance; default the paper's: uniform, flat)
    v0: initial speed [m/s], wheels rolling with it (no slip); default 0 (at rest)
    sensors, actuator: what the law reads and drives through (:mod:`mjtraction.control.devices`;
        default ideal); other than ideal they need a sampled law (control_dt, or MuJoCo's
        physics step)
    estimator: an online friction estimator (:mod:`mjtraction.control.estimator`), logged as the
        trajectory's ``mu_hat``; it needs a sampled law too
    """

    plant: PlantParams = field(default_factory=PlantParams)
    # None (the default) becomes Coulomb at the plant's level in __post_init__, so the
    # attribute is always a FrictionModel; the default depends on plant, hence no factory.
    friction: FrictionModel = None  # type: ignore[assignment]
    controller: Controller = field(default_factory=PDController)
    observer: Observer | None = None
    x_r: float = 1.0
    duration: float = 30.0
    output_dt: float = 0.01
    control_dt: float | None = None
    road: Road = field(default_factory=Road)
    v0: float = 0.0
    sensors: Sensors = field(default_factory=Sensors)
    actuator: Actuator = field(default_factory=Actuator)
    estimator: FrictionEstimator | None = None

    def __post_init__(self) -> None:
        if self.friction is None and isinstance(self.plant, PlantParams):
            object.__setattr__(self, "friction", Coulomb(level=self.plant.g_mu_max))
        for name, typ in (
            ("plant", PlantParams),
            ("friction", FrictionModel),
            ("controller", Controller),
            ("road", Road),
            ("sensors", Sensors),
            ("actuator", Actuator),
        ):
            if not isinstance(getattr(self, name), typ):
                raise ValueError(f"{name} must be a {typ.__name__}, got {getattr(self, name)!r}")
        if self.estimator is not None and not isinstance(self.estimator, FrictionEstimator):
            raise ValueError(
                f"estimator must be a FrictionEstimator or None, got {self.estimator!r}"
            )
        if self.observer is not None and not isinstance(self.observer, Observer):
            raise ValueError(f"observer must be an Observer or None, got {self.observer!r}")
        object.__setattr__(self, "x_r", check_finite("x_r (step command)", self.x_r))
        if abs(self.x_r) > MAX_STEP or 0 < abs(self.x_r) < MIN_STEP:
            raise ValueError(
                f"x_r (step command) must be 0 or {MIN_STEP:g} to {MAX_STEP:g} m in size, "
                f"got {self.x_r:g}"
            )
        object.__setattr__(self, "v0", check_finite("v0 (initial speed)", self.v0))
        if abs(self.v0) > MAX_SPEED:
            raise ValueError(
                f"v0 (initial speed) must be within ±{MAX_SPEED:g} m/s, got {self.v0:g}"
            )
        object.__setattr__(self, "duration", check_positive("duration", self.duration))
        if self.duration > MAX_DURATION:
            raise ValueError(f"duration must be <= {MAX_DURATION:g} s, got {self.duration:g}")
        object.__setattr__(self, "output_dt", check_positive("output_dt", self.output_dt))
        dt = self.output_dt
        if dt > self.duration:
            raise ValueError(f"output_dt ({dt:g} s) must not exceed duration ({self.duration:g} s)")
        if self.duration / dt > MAX_SAMPLES:
            raise ValueError(
                f"duration/output_dt = {self.duration / dt:.3g} samples is more than "
                f"{MAX_SAMPLES:.0e}; raise output_dt or shorten duration"
            )
        whole_multiple("duration", self.duration, "output_dt", dt)
        check_time_constants(self.friction, self.plant.c, self.duration)
        if self.control_dt is not None:
            object.__setattr__(self, "control_dt", check_positive("control_dt", self.control_dt))
            if self.control_dt > self.duration:
                raise ValueError(
                    f"control_dt ({self.control_dt:g} s) must not exceed duration "
                    f"({self.duration:g} s)"
                )
        elif self.controller.sampled:
            raise ValueError(
                f"controller {self.controller.name or type(self.controller).__name__} has a "
                "state and is sampled: give control_dt [s]"
            )

    @property
    def dt(self) -> float:
        """Deprecated alias of :attr:`output_dt` [s]."""
        return self.output_dt

    @classmethod
    def from_specs(
        cls,
        *,
        c: float = 1.0,
        g_mu_max: float = 1.0,
        friction: str | FrictionModel = "coulomb",
        controller: str | Controller = "pd",
        observer: str | SlipObserver | None = None,
        u_max: float | None = None,
        x_r: float = 1.0,
        duration: float = 30.0,
        output_dt: float = 0.01,
        control_dt: float | None = None,
        road: str | Road = "uniform",
        grade: float = 0.0,
        rolling: float = 0.0,
        drag: float = 0.0,
        v0: float = 0.0,
        sensors: str | Sensors | None = None,
        actuator: str | Actuator | None = None,
        estimator: str | FrictionEstimator | None = None,
        dt: float | None = None,
    ) -> Case:
        """A case from the CLI's SPEC strings (see :mod:`mjtraction.specstrings`).

        road: a road SPEC (uniform, patch:..., step:..., table:file=...) or a Road; grade
        [%], rolling (C_rr) [-] and drag [1/m] are set on it (see :class:`~.road.Road`).
        sensors, actuator: SPECs ``noise_v=0.01,delay=0.002,seed=1`` / ``lag=0.02,rate=500``
        or the objects (:mod:`mjtraction.control.devices`); None: ideal.
        dt: deprecated alias of output_dt.
        """
        if dt is not None:
            warnings.warn("Case.from_specs(dt=) is now output_dt=", DeprecationWarning, 2)
            output_dt = dt
        plant = PlantParams(c=c, g_mu_max=g_mu_max)
        return cls(
            plant=plant,
            friction=make_friction(friction, plant.g_mu_max),
            controller=make_controller(controller, u_max),
            observer=make_observer(observer, plant),
            x_r=x_r,
            duration=duration,
            output_dt=output_dt,
            control_dt=control_dt,
            road=make_road(road, grade=grade, rolling=rolling, drag=drag),
            v0=v0,
            sensors=make_sensors(sensors),
            actuator=make_actuator(actuator),
            estimator=make_estimator(estimator),
        )

    def replace(self, **changes: Any) -> Case:
        """A copy with some fields changed (validated again); ``dt`` means output_dt."""
        if "dt" in changes:
            changes["output_dt"] = changes.pop("dt")
        return dataclasses.replace(self, **changes)

    @property
    def n_samples(self) -> int:
        """Number of output samples, t = 0 and t = duration included."""
        return round(self.duration / self.output_dt) + 1

    @property
    def t(self) -> NDArray:
        """Output sample times [s]."""
        return np.arange(self.n_samples) * self.output_dt


def whole_multiple(name: str, value: float, of_name: str, of: float) -> int:
    """value / of as an int, or a ValueError naming both when it is not a whole number."""
    ratio = value / of
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"{name} ({value:g} s) must be a whole multiple of {of_name} ({of:g} s)")
    return n


COLUMNS = ("t", "x", "v", "v_s", "u", "f", "v_s_hat", "mu_hat")
UNITS = {
    "t": "s",
    "x": "m",
    "v": "m/s",
    "v_s": "m/s",
    "u": "m/s^2",
    "f": "m/s^2",
    "v_s_hat": "m/s",
    "mu_hat": "1",
}
DESCRIPTIONS = {
    "t": "time",
    "x": "cart position",
    "v": "cart velocity",
    "v_s": "slip velocity r*omega - v",
    "u": "drive r*tau/J",
    "f": "traction per unit mass g*mu",
    "v_s_hat": "observer's slip estimate",
    "mu_hat": "estimated friction coefficient",
}
SUFFIXES = (".csv", ".npz", ".nc", ".parquet")


@dataclass(frozen=True)
class Trajectory:
    """Sampled closed-loop signals; arrays are read-only.

    t [s], x [m], v [m/s], v_s slip velocity [m/s], u drive r τ/J [m/s²],
    f traction per unit mass g·μ [m/s²] (× m for newtons), v_s_hat observer's estimate
    [m/s] (None without an observer); case, engine and the engine's options: what ran
    (every saved file carries them: :meth:`metadata`, read back by :func:`mjtraction.load`).
    path: which path of the engine ran, "compiled" or "python"
        (:mod:`mjtraction.engines.paths`); path_reason: why not compiled ("" if it was)
    """

    t: NDArray
    x: NDArray
    v: NDArray
    v_s: NDArray
    u: NDArray
    f: NDArray
    v_s_hat: NDArray | None
    case: Case
    engine: str = "analytic"
    mu_hat: NDArray | None = None
    path: str = "python"
    path_reason: str = ""
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in COLUMNS:
            a = getattr(self, name)
            if a is None:
                continue
            a = np.array(a, dtype=float)
            if a.shape != (n,):
                raise ValueError(f"trajectory column {name} has shape {a.shape}, expected ({n},)")
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    def columns(self) -> dict[str, NDArray]:
        """The output columns in file order (v_s_hat only with an observer)."""
        return {k: getattr(self, k) for k in COLUMNS if getattr(self, k) is not None}

    def metadata(self) -> dict[str, str]:
        """What a saved file carries besides its columns, as strings: the case (JSON,
        :mod:`mjtraction.files.caseio`), engine, engine options and package versions (JSON), and
        the columns' units (JSON)."""
        from mjtraction.files.caseio import CASE_KEY, case_to_json, provenance

        units = {k: UNITS[k] for k in self.columns()}
        try:
            case = {CASE_KEY: case_to_json(self.case)}
        except ValueError:  # a model of one's own holding what JSON cannot (a function)
            case = {"case_repr": repr(self.case)}
        return {
            **case,
            **provenance(self.engine, self.options),
            "units": json.dumps(units, separators=(",", ":")),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write CSV (header row) or NPZ, whole or not at all.

        Refuses a trajectory with NaN or inf: a file of garbage is worse than none.
        """
        path = Path(path)
        with atomic_path(path) as tmp:
            self.write(tmp, path.suffix)
        return path

    def write(self, path: str | os.PathLike, suffix: str | None = None) -> None:
        """Write to ``path`` as it is (no temp file) in the format of ``suffix`` ('.csv',
        '.npz', '.nc' or '.parquet'; default: the path's own). :meth:`save` is the atomic
        version. NetCDF and Parquet carry :meth:`metadata` (the case, engine and options,
        versions, units) as attributes / schema metadata; CSV as ``# key: value`` lines
        after the data (numpy's readers skip them; pandas: ``read_csv(path, comment="#")``);
        NPZ carries the columns alone (units: :data:`UNITS`)."""
        path = Path(path)
        suffix = (suffix or path.suffix).lower()
        if suffix not in SUFFIXES:
            raise ValueError(f"output file must end in {', '.join(SUFFIXES)}, got {path.name!r}")
        cols = self.columns()
        bad = [k for k, a in cols.items() if not np.all(np.isfinite(a))]
        if bad:
            raise SimulationError(f"refusing to write non-finite columns: {', '.join(bad)}")
        if suffix == ".csv":
            data = np.column_stack(list(cols.values()))
            with open(path, "w", encoding="utf-8") as fh:
                np.savetxt(fh, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
                fh.writelines(f"# {k}: {v}\n" for k, v in self.metadata().items())
        elif suffix == ".npz":
            arrays: dict[str, Any] = cols  # savez's **kwds: no column is named allow_pickle
            with open(path, "wb") as fh:
                np.savez(fh, **arrays)
        elif suffix == ".nc":
            self.to_xarray().to_netcdf(path, engine="scipy")
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            df = self.to_pandas()
            table = pa.Table.from_pandas(df, preserve_index=False)
            meta = {**(table.schema.metadata or {})}
            meta.update({k.encode(): v.encode() for k, v in self.metadata().items()})
            meta[b"PANDAS_ATTRS"] = json.dumps(df.attrs).encode()  # pd.read_parquet's attrs
            pq.write_table(table.replace_schema_metadata(meta), path)

    def to_xarray(self):
        """The columns as an ``xarray.Dataset`` over ``t``, units and meanings in attributes."""
        import xarray as xr

        cols = self.columns()
        ds = xr.Dataset(
            {
                k: ("t", a, {"units": UNITS[k], "long_name": DESCRIPTIONS[k]})
                for k, a in cols.items()
                if k != "t"
            },
            coords={"t": ("t", cols["t"], {"units": UNITS["t"], "long_name": DESCRIPTIONS["t"]})},
        )
        ds.attrs.update(x_r=self.case.x_r, duration=self.case.duration, **self.metadata())
        return ds

    def to_pandas(self):
        """The columns as a ``pandas.DataFrame`` (column ``t`` first); in ``df.attrs``: units
        (a dict), engine and :meth:`metadata`'s other strings."""
        import pandas as pd

        cols = self.columns()
        df = pd.DataFrame(cols)
        df.attrs.update(self.metadata())
        df.attrs["units"] = {k: UNITS[k] for k in cols}
        return df

    @classmethod
    def load_columns(cls, path: str | os.PathLike) -> dict[str, NDArray]:
        """Read back the columns written by :meth:`save`."""
        path = Path(path)
        suffix = path.suffix.lower()
        check_input(path, limit=MAX_RUN_BYTES, what="run file")  # a FIFO would block
        if suffix == ".npz":
            with np.load(path) as z:
                return {k: z[k] for k in z.files}
        if suffix == ".nc":
            import xarray as xr

            with xr.open_dataset(path, engine="scipy") as ds:
                return {"t": ds["t"].values, **{str(k): ds[k].values for k in ds.data_vars}}
        if suffix == ".parquet":
            import pandas as pd

            df = pd.read_parquet(path)
            return {k: df[k].to_numpy() for k in df.columns}
        data = np.genfromtxt(path, delimiter=",", names=True)
        return {k: np.asarray(data[k]) for k in data.dtype.names or ()}
