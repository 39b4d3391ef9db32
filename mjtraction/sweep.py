"""Parameter sweeps: a grid of cases, run in chunks on any executor, as a labelled table.

>>> from mjtraction import Case
>>> from mjtraction.sweep import Grid, sweep
>>> base = Case.from_specs(friction="coulomb", controller="pd", duration=60.0)
>>> grid = Grid.of({"x_r": [1, 2, 4], "controller.G2": [1.0, 1.414, 2.0]})
>>> ds = sweep(base, grid)  # doctest: +SKIP  (xarray Dataset: outcome + metrics per case)

Grid parameters are named ``x_r`` or ``<part>.<field>`` with part one of plant, friction,
controller, observer and field a dataclass field of that part (``controller.G2``,
``friction.sharpness``, ``observer.K2``, ``controller.u_max``...), plus ``friction.scale``
and ``observer.scale``: the model's level as a multiple of the plant's g·μmax. Plant fields
are applied first: ``plant.c`` also sets the observer's c (the observer knows the plant)
unless the grid sets ``observer.c``, and ``plant.g_mu_max`` rescales both friction levels.

Execution: the flattened grid is cut into chunks of ``chunk_size`` cases; each chunk is one
task for a ``concurrent.futures.Executor`` (a local process pool by default; a Dask cluster
through ``scheduler=`` or ``distributed.Client(...).get_executor()``). A chunk that raises
is logged with its cases and resubmitted up to ``retries`` times; a chunk that still fails
makes :func:`sweep` raise :class:`SweepError` listing its cases, after the other chunks
have finished. With ``store=DIR`` every finished chunk is saved there at once (whole or not
at all), and a later call with the same arguments resumes from them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import logging
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    BrokenExecutor,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .analysis import outcome_arrays
from .atomic import atomic_path
from .case import Case
from .errors import Diverged
from .friction import FrictionModel

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

__all__ = [
    "METRICS",
    "OUTCOMES",
    "SWEEP_ENGINES",
    "Chunk",
    "Grid",
    "SerialExecutor",
    "SweepError",
    "apply_params",
    "compare_boundaries",
    "critical_boundary",
    "load_results",
    "metrics_arrays",
    "observer_scale_map",
    "pd_step_map",
    "plot_stability_map",
    "run_chunk",
    "save_results",
    "sweep",
]

log = logging.getLogger(__name__)

OUTCOMES = ("converged", "diverged", "undecided")
METRICS = {
    "settling_time": "s",
    "overshoot": "1",
    "peak_slip": "m/s",
    "peak_u": "m/s^2",
    "final_error": "m",
}
SWEEP_ENGINES = ("analytic", "analytic-per-case", "mujoco", "mujoco-per-case")
PARTS = ("plant", "friction", "controller", "observer")
SETTLING_BAND = 0.02


class SweepError(RuntimeError):
    """Chunks that kept failing after their retries; ``failed`` lists them with their cases."""

    def __init__(self, failed: list[dict[str, Any]]):
        self.failed = failed
        lines = [
            f"chunk {f['chunk']} (cases {f['cases'][0]}..{f['cases'][-1]}, first "
            f"{f['params'][0]}, last {f['params'][-1]}) failed {f['attempts']} times: {f['error']}"
            for f in failed
        ]
        super().__init__(f"{len(failed)} chunk(s) failed:\n  " + "\n  ".join(lines))


# --------------------------------------------------------------------------- parameters
def _fields(obj: object) -> list[str]:
    return [f.name for f in dataclasses.fields(obj)]


def check_parameter(name: str, base: Case) -> None:
    """Raise ValueError unless ``name`` is a sweepable parameter of ``base``."""
    if name == "x_r":
        return
    if name in ("duration", "dt"):
        raise ValueError(
            f"grid parameter {name!r}: duration and dt are fixed for a whole sweep "
            "(set them on the base case)"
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
    if part in ("friction", "observer"):
        allowed.append("scale")
    if part == "observer":
        allowed += [f for f in _fields(base.observer.friction) if f != "level"]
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
                    if obs is not None:
                        obs = dataclasses.replace(
                            obs, friction=obs.friction.with_level(obs.friction.level * ratio)
                        )
                elif field == "c" and obs is not None and "observer.c" not in params:
                    obs = dataclasses.replace(obs, c=plant.c)
            elif part == "friction":
                fr = _set_friction(fr, field, value, plant.g_mu_max)
            elif part == "controller":
                ctrl = dataclasses.replace(ctrl, **{field: value})
            elif field in _fields(obs):
                obs = dataclasses.replace(obs, **{field: value})
            else:
                friction = _set_friction(obs.friction, field, value, plant.g_mu_max)
                obs = dataclasses.replace(obs, friction=friction)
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


# --------------------------------------------------------------------------- grid
@dataclass(frozen=True)
class Grid:
    """A Cartesian grid of parameter values; the first axis varies slowest.

    axes: ((name, (value, ...)), ...), names as in the module doc, values finite.
    """

    axes: tuple[tuple[str, tuple[float, ...]], ...]

    def __post_init__(self) -> None:
        axes = []
        names = set()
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

    def cases(self, base: Case) -> list[Case]:
        """Every case of the grid, in flat order; bad values raise naming the parameter."""
        for name in self.names:
            check_parameter(name, base)
        return [
            apply_params(base, dict(zip(self.names, vals, strict=True)))
            for vals in itertools.product(*(v for _, v in self.axes))
        ]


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
        if log_spaced:
            if a <= 0 or b <= 0:
                raise ValueError(f"grid parameter {name!r}: log spacing needs a, b > 0")
            return tuple(np.geomspace(a, b, n))
        return tuple(np.linspace(a, b, n))
    if ":" in text:
        raise ValueError(f"grid parameter {name!r}: {text!r} is not a:b:n, log:a:b:n or v1,v2,...")
    return tuple(num(s) for s in text.split(",") if s.strip())


# --------------------------------------------------------------------------- metrics
def metrics_arrays(
    t: NDArray,
    x: NDArray,
    v_s: NDArray,
    u: NDArray,
    x_r: NDArray,
    *,
    window: float = 0.2,
    tol: float = 0.01,
) -> dict[str, NDArray]:
    """Outcome and step-response metrics of lanes x[i, :] sampled at t (all starting at x = 0).

    outcome: :func:`mjtraction.analysis.outcome_arrays` (the project's one criterion)
    settling_time [s]: first sample time after which |x − x_r| stays within 2 % of |x_r|
        (NaN if the run ends outside the band)
    overshoot [-]: largest excursion past x_r in the direction of the step, / |x_r|
    peak_slip [m/s]: max |v_s|; peak_u [m/s²]: max |u|; final_error [m]: |x(T) − x_r|
    Lanes with NaN (a runaway) get NaN metrics and outcome "diverged".
    """
    x = np.atleast_2d(x)
    x_r = np.asarray(x_r, dtype=float).reshape(-1)
    step = np.abs(x_r)
    scale = np.where(step > 0, step, 1.0)
    err = x - x_r[:, None]
    finite = np.all(np.isfinite(x), axis=1)
    outside = ~(np.abs(err) <= SETTLING_BAND * scale[:, None])
    n = x.shape[1]
    last_out = n - 1 - np.argmax(outside[:, ::-1], axis=1)
    settle = np.where(~outside.any(axis=1), t[0], t[np.minimum(last_out + 1, n - 1)])
    settle = np.where(outside[:, -1] | ~finite, np.nan, settle)
    with np.errstate(invalid="ignore"):
        over = np.max(np.sign(x_r)[:, None] * err, axis=1).clip(min=0.0) / scale
    res = {
        "outcome": outcome_arrays(t, x, x_r, window=window, tol=tol),
        "settling_time": settle,
        "overshoot": np.where(finite, over, np.nan),
        "peak_slip": np.where(finite, np.max(np.abs(np.atleast_2d(v_s)), axis=1), np.nan),
        "peak_u": np.where(finite, np.max(np.abs(np.atleast_2d(u)), axis=1), np.nan),
        "final_error": np.where(finite, np.abs(err[:, -1]), np.nan),
    }
    return res


# --------------------------------------------------------------------------- chunks
@dataclass(frozen=True)
class Chunk:
    """One task: cases ``start .. start + len(cases) - 1`` of the flattened grid."""

    index: int
    start: int
    cases: tuple[Case, ...]


def _per_case(cases: Sequence[Case], engine: str, options: dict) -> dict[str, NDArray]:
    from .engines import simulate

    t = cases[0].t
    cols = {k: np.full((len(cases), len(t)), np.nan) for k in ("x", "v_s", "u")}
    for i, case in enumerate(cases):
        try:
            traj = simulate(case, engine, **options)
        except Diverged:
            # the per-case engines' runaway (a state past the bound, a bad MuJoCo warning)
            # is an outcome, the batched engines' NaN lane
            continue
        for k in cols:
            cols[k][i] = getattr(traj, k)
    return {"t": t, **cols}


def _run_engine(cases: Sequence[Case], engine: str, options: dict) -> dict[str, NDArray]:
    if engine == "analytic":
        from .engines.analytic_batch import simulate_batch

        r = simulate_batch(cases, **options)
        return {"t": r.t, "x": r.x, "v_s": r.v_s, "u": r.u}
    if engine == "mujoco":
        from .engines.cart_batch import simulate_batch_mujoco

        r = simulate_batch_mujoco(cases, **options)
        return {"t": r.t, "x": r.x, "v_s": r.v_s, "u": r.u}
    if engine in ("analytic-per-case", "mujoco-per-case"):
        return _per_case(cases, engine.removesuffix("-per-case"), options)
    raise ValueError(f"unknown sweep engine {engine!r}; allowed: {', '.join(SWEEP_ENGINES)}")


def _check_options(engine: str, options: Mapping[str, Any]) -> None:
    """Refuse engine options the engine does not take, before any chunk is sent."""
    import inspect

    names = sorted(options)
    if engine == "analytic":
        from .engines.analytic_batch import simulate_batch as fn
    elif engine == "mujoco":
        from .engines.cart_batch import simulate_batch_mujoco as fn
    elif engine == "analytic-per-case":
        from .engines.analytic import simulate_analytic as fn
    else:
        from .engines.cart import simulate_mujoco as fn
    try:
        inspect.signature(fn).bind((), **options)
    except TypeError as e:
        raise ValueError(f"engine {engine!r} options {names}: {e}") from None


def run_chunk(
    chunk: Chunk, engine: str, options: Mapping[str, Any], window: float, tol: float
) -> dict[str, NDArray]:
    """Simulate one chunk and return its outcome and metric arrays (what a worker runs)."""
    r = _run_engine(chunk.cases, engine, dict(options))
    x_r = np.array([k.x_r for k in chunk.cases])
    return metrics_arrays(r["t"], r["x"], r["v_s"], r["u"], x_r, window=window, tol=tol)


class SerialExecutor(Executor):
    """Runs each task at submit time in this process: for small sweeps and debugging."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as e:
            fut.set_exception(e)
        return fut


# --------------------------------------------------------------------------- store
def _fingerprint(
    base: Case,
    grid: Grid,
    engine: str,
    options: Mapping[str, Any],
    window: float,
    tol: float,
    chunk_size: int,
) -> str:
    # nthread changes no result (a Batch is bit-identical at any thread count)
    opts = sorted((k, v) for k, v in options.items() if k != "nthread")
    text = repr((repr(base), grid.axes, engine, opts, window, tol, chunk_size))
    return hashlib.sha256(text.encode()).hexdigest()


def _atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """``write(tmp)`` to a temp file that becomes ``path`` only once written whole."""
    with atomic_path(path) as tmp:
        write(str(tmp))


class _Store:
    """A folder of finished chunks (chunk-NNNNN.npz) and the sweep's fingerprint."""

    def __init__(self, root: str | os.PathLike, fingerprint: str, meta: dict):
        self.root = Path(root)
        manifest = self.root / "manifest.json"
        if manifest.exists():
            held = json.loads(manifest.read_text()).get("fingerprint")
            if held != fingerprint:
                raise ValueError(
                    f"store {self.root} holds chunks of a different sweep (other base case, "
                    "grid, engine, options or chunk size); use a new folder or delete it"
                )
        else:
            text = json.dumps({"fingerprint": fingerprint, **meta}, indent=1)
            _atomic_write(manifest, lambda p: Path(p).write_text(text))

    def _path(self, index: int) -> Path:
        return self.root / f"chunk-{index:05d}.npz"

    def load(self, index: int) -> dict[str, NDArray] | None:
        path = self._path(index)
        if not path.exists():
            return None
        with np.load(path) as z:
            return {k: z[k] for k in z.files}

    def save(self, index: int, result: Mapping[str, NDArray]) -> None:
        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, **{k: np.asarray(v) for k, v in result.items()})

        _atomic_write(self._path(index), write)


# --------------------------------------------------------------------------- sweep
def _open_executor(
    executor: Executor | None, scheduler: Any, workers: int | None, n_chunks: int
) -> tuple[Executor, Callable[[], None]]:
    if executor is not None:
        if scheduler is not None:
            raise ValueError("give either executor or scheduler, not both")
        return executor, lambda: None
    if scheduler is not None:
        from distributed import Client

        if isinstance(scheduler, Client):
            return scheduler.get_executor(), lambda: None
        client = Client(scheduler)
        return client.get_executor(), client.close
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or n_chunks == 1:
        return SerialExecutor(), lambda: None
    pool = ProcessPoolExecutor(max_workers=min(workers, n_chunks))
    return pool, pool.shutdown


def sweep(
    base: Case,
    grid: Grid | Mapping[str, ArrayLike],
    *,
    engine: str = "analytic",
    executor: Executor | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    chunk_size: int = 256,
    store: str | os.PathLike | None = None,
    retries: int = 2,
    window: float = 0.2,
    tol: float = 0.01,
    progress: bool = True,
    **options: Any,
) -> xr.Dataset:
    """Run every case of ``grid`` around ``base``; return outcome and metrics as a Dataset.

    engine: 'analytic' (batched, :mod:`mjtraction.batch`), 'mujoco' (batched MuJoCo),
        or 'analytic-per-case' / 'mujoco-per-case' (one :func:`simulate` per case).
    executor: any concurrent.futures.Executor (not shut down here); default a local
        process pool of ``workers`` processes (one per CPU), or in-process for one chunk.
    scheduler: a Dask scheduler address ('tcp://host:8786') or a distributed.Client.
    chunk_size: cases per task; store: folder for finished chunks (resume);
    retries: resubmissions of a failing chunk; window, tol: the outcome criterion of
        :func:`mjtraction.analysis.outcome_arrays`; options: passed to the engine.
    """
    import xarray as xr
    from tqdm.auto import tqdm

    if engine not in SWEEP_ENGINES:
        raise ValueError(f"unknown sweep engine {engine!r}; allowed: {', '.join(SWEEP_ENGINES)}")
    if not isinstance(base, Case):
        raise TypeError(f"base must be a Case, got {type(base).__name__}")
    grid = grid if isinstance(grid, Grid) else Grid.of(grid)
    if int(chunk_size) != chunk_size or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if int(retries) != retries or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    outcome_arrays(np.array([0.0, 1.0]), np.zeros((1, 2)), np.zeros(1), window=window, tol=tol)
    _check_options(engine, options)
    cases = grid.cases(base)
    chunks = [
        Chunk(i, s, tuple(cases[s : s + chunk_size]))
        for i, s in enumerate(range(0, len(cases), chunk_size))
    ]
    results: dict[int, dict[str, NDArray]] = {}
    saver = None
    if store is not None:
        fp = _fingerprint(base, grid, engine, options, window, tol, chunk_size)
        saver = _Store(
            store,
            fp,
            {
                "engine": engine,
                "grid": [list(a) for a in grid.axes],
                "chunk_size": chunk_size,
                "n_chunks": len(chunks),
            },
        )
        for ch in chunks:
            got = saver.load(ch.index)
            if got is not None:
                results[ch.index] = got
    todo = [ch for ch in chunks if ch.index not in results]
    resumed = len(chunks) - len(todo)
    failed: list[dict[str, Any]] = []
    n_retried = 0
    bar = tqdm(
        total=len(cases),
        initial=sum(len(chunks[i].cases) for i in results),
        unit="case",
        desc=f"sweep ({engine})",
        disable=not progress,
    )
    owned = executor is None and scheduler is None
    ex, close = _open_executor(executor, scheduler, workers, max(1, len(todo)))
    if engine == "mujoco" and isinstance(ex, ProcessPoolExecutor) and "nthread" not in options:
        options = {**options, "nthread": 1}  # one process per core, one Batch thread each
    try:
        attempts = {ch.index: 0 for ch in todo}
        pending: dict[Future, Chunk] = {}

        def submit(ch: Chunk) -> None:
            nonlocal ex, close
            attempts[ch.index] += 1
            try:
                fut = ex.submit(run_chunk, ch, engine, options, window, tol)
            except BrokenExecutor:
                if not owned:
                    raise
                # a worker died (the pool is unusable): our own pool is replaced
                log.warning("sweep: the process pool broke; starting a new one")
                close()
                ex, close = _open_executor(None, None, workers, max(2, len(pending) + 1))
                fut = ex.submit(run_chunk, ch, engine, options, window, tol)
            pending[fut] = ch

        for ch in todo:
            submit(ch)
        while pending:
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in done:
                ch = pending.pop(fut)
                err = fut.exception()
                if err is None:
                    res = fut.result()
                    results[ch.index] = res
                    if saver is not None:
                        saver.save(ch.index, res)
                    bar.update(len(ch.cases))
                    continue
                info = _chunk_info(ch, grid, attempts[ch.index], err)
                if attempts[ch.index] <= retries:
                    n_retried += 1
                    log.warning(
                        "sweep chunk %d failed (attempt %d of %d), cases %d..%d, "
                        "first %s, last %s: %s; retrying",
                        ch.index,
                        attempts[ch.index],
                        retries + 1,
                        info["cases"][0],
                        info["cases"][-1],
                        info["params"][0],
                        info["params"][-1],
                        info["error"],
                    )
                    submit(ch)
                else:
                    log.error("sweep chunk %d failed for good: %s", ch.index, info["error"])
                    failed.append(info)
    finally:
        bar.close()
        close()
    if failed:
        raise SweepError(sorted(failed, key=lambda f: f["chunk"]))
    return _dataset(
        xr,
        base,
        grid,
        engine,
        results,
        len(chunks),
        window,
        tol,
        options,
        resumed=resumed,
        retried=n_retried,
    )


def _chunk_info(ch: Chunk, grid: Grid, attempts: int, err: BaseException) -> dict[str, Any]:
    idx = list(range(ch.start, ch.start + len(ch.cases)))
    return {
        "chunk": ch.index,
        "cases": idx,
        "params": [grid.params(i) for i in idx],
        "attempts": attempts,
        "error": f"{type(err).__name__}: {err}",
    }


def _dataset(
    xr,
    base: Case,
    grid: Grid,
    engine: str,
    results: dict,
    n_chunks: int,
    window: float,
    tol: float,
    options: Mapping[str, Any],
    *,
    resumed: int,
    retried: int,
) -> xr.Dataset:
    parts = [results[i] for i in range(n_chunks)]
    flat = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in ("outcome", *METRICS)}
    dims = grid.names
    coords = {n: np.array(v) for n, v in grid.axes}
    data = {
        "outcome": (
            dims,
            flat["outcome"].astype(str).reshape(grid.shape),
            {"long_name": "closed-loop outcome", "values": " ".join(OUTCOMES)},
        )
    }
    for k, unit in METRICS.items():
        data[k] = (dims, flat[k].astype(float).reshape(grid.shape), {"units": unit})
    return xr.Dataset(
        data,
        coords=coords,
        attrs={
            "engine": engine,
            "base_case": repr(base),
            "duration": base.duration,
            "dt": base.dt,
            "window": window,
            "tol": tol,
            "settling_band": SETTLING_BAND,
            "engine_options": json.dumps({k: repr(v) for k, v in options.items()}),
            "chunks_resumed": resumed,
            "chunk_retries": retried,
        },
    )


# --------------------------------------------------------------------------- files
def save_results(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write a sweep Dataset as NetCDF (.nc), Parquet (.parquet) or CSV (.csv), atomically.

    Parquet and CSV hold the flat table (one row per case, grid columns first); NetCDF keeps
    the grid and the attributes. A Dataset with a missing outcome is refused.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".nc", ".parquet", ".csv"):
        raise ValueError(f"sweep output must end in .nc, .parquet or .csv, got {path.name!r}")
    if "outcome" not in ds or not np.isin(ds["outcome"].values, OUTCOMES).all():
        raise ValueError("refusing to write a sweep with missing or unknown outcomes")
    if suffix == ".nc":
        _atomic_write(path, lambda p: ds.to_netcdf(p))
    else:
        df = ds.to_dataframe().reset_index()
        if suffix == ".parquet":
            _atomic_write(path, lambda p: df.to_parquet(p, index=False))
        else:
            _atomic_write(path, lambda p: df.to_csv(p, index=False))
    return path


def load_results(path: str | os.PathLike) -> xr.Dataset:
    """Read back what :func:`save_results` wrote, as a Dataset over the grid."""
    import pandas as pd
    import xarray as xr

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".nc":
        with xr.open_dataset(path) as ds:
            out = ds.load()
        out["outcome"] = out["outcome"].astype(str)
        return out
    if suffix not in (".parquet", ".csv"):
        raise ValueError(f"sweep file must end in .nc, .parquet or .csv, got {path.name!r}")
    df = pd.read_parquet(path) if suffix == ".parquet" else pd.read_csv(path)
    dims = [c for c in df.columns if c != "outcome" and c not in METRICS]
    ds = xr.Dataset.from_dataframe(df.set_index(dims))
    ds["outcome"] = ds["outcome"].astype(str)
    return ds


# --------------------------------------------------------------------------- maps
def critical_boundary(ds: xr.Dataset, along: str = "x_r") -> xr.Dataset:
    """Where convergence first fails along ``along``, for every value of the other axes.

    lower: the last value of ``along`` before the first non-converged case (NaN if even the
    first fails); upper: that first non-converged value (inf if all converge). The boundary
    lies in [lower, upper]; ``estimate`` is their midpoint.
    """
    import xarray as xr

    if along not in ds.dims:
        raise ValueError(f"{along!r} is not an axis of this sweep; axes: {', '.join(ds.dims)}")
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


_COLORS = {"converged": "#3a9d5d", "undecided": "#f2b134", "diverged": "#c8423b"}


def plot_stability_map(
    ds: xr.Dataset,
    x: str | None = None,
    y: str | None = None,
    *,
    ax=None,
    boundary: bool = True,
    title: str | None = None,
    log: Sequence[str] = (),
) -> Figure:
    """Outcome map over two grid axes (x horizontal, y vertical), boundary along x drawn.

    ds: a sweep Dataset with exactly two axes of more than one value (select the others
    with ``ds.sel``); log: axes drawn on a log scale. Returns the figure; draws into
    ``ax`` when given.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    dims = [d for d in ds["outcome"].dims if ds.sizes[d] > 1]
    x = x or (dims[0] if dims else None)
    y = y or next((d for d in dims if d != x), None)
    if x is None or y is None or len(dims) != 2 or {x, y} != set(dims):
        raise ValueError(
            f"plot_stability_map needs two axes with several values; this sweep "
            f"has {dims}: select the others with ds.sel(...)"
        )
    ds = ds.squeeze().sortby([x, y])
    o = ds["outcome"].transpose(y, x).values
    codes = np.zeros(o.shape, dtype=int)
    for i, name in enumerate(OUTCOMES):
        codes[o == name] = i
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.5, 4.5), layout="constrained")
    else:
        fig = ax.figure
    cmap = ListedColormap([_COLORS[n] for n in OUTCOMES])
    ax.pcolormesh(
        ds[x].values,
        ds[y].values,
        codes,
        cmap=cmap,
        norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3),
        shading="nearest",
    )
    if boundary:
        b = critical_boundary(ds, along=x)
        est = b["estimate"].values
        ax.plot(
            np.where(np.isfinite(est), est, np.nan), ds[y].values, "k-", lw=1.5, label="boundary"
        )
    if x in log:
        ax.set_xscale("log")
    if y in log:
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    handles = [Patch(color=_COLORS[n], label=n) for n in OUTCOMES]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(title or f"{ds.attrs.get('engine', '')} sweep")
    return fig


def pd_step_map(
    engine: str = "analytic",
    *,
    steps: ArrayLike | None = None,
    G2: ArrayLike | None = None,
    friction: str = "coulomb",
    duration: float = 60.0,
    dt: float | None = None,
    **sweep_options: Any,
) -> xr.Dataset:
    """Outcome map of law (18) over (step command x_r [m] × G2 [1/s]), G1 = 1, c = 1.

    The paper's Figures 5-6 setting; the critical step is ``critical_boundary(ds)``.
    Defaults: 64 × 64, x_r 0.5..8 m, G2 0.5..4.
    """
    steps = np.linspace(0.5, 8.0, 64) if steps is None else steps
    G2 = np.linspace(0.5, 4.0, 64) if G2 is None else G2
    dt = (0.01 if engine.startswith("analytic") else 0.001) if dt is None else dt
    base = Case.from_specs(friction=friction, controller="pd", duration=duration, dt=dt)
    return sweep(base, Grid.of({"controller.G2": G2, "x_r": steps}), engine=engine, **sweep_options)


def observer_scale_map(
    engine: str = "analytic",
    *,
    steps: ArrayLike | None = None,
    scales: ArrayLike | None = None,
    friction: str = "soft-coulomb",
    u_max: float = 10.0,
    duration: float = 120.0,
    dt: float | None = None,
    **sweep_options: Any,
) -> xr.Dataset:
    """Outcome map of law (22) on the observer's v̂_s over (x_r [m] × observer friction scale).

    Scale is the observer's friction level over the true one: < 1 underestimates (the paper
    finds it safe), > 1 overestimates (unstable for large steps). The paper's Figure 8
    setting as the reproduction report runs it: soft Coulomb (sharpness 100 s/m) in plant
    and observer, K1 = 0, K2 = 1, gains G1 = 1, G2 = 4, G3 = 25, |u| <= 10 m/s².
    Defaults: 32 × 32, x_r 2..100 m log-spaced, scale 0.25..3, 120 s (enough for the
    slowest underestimating observer at the largest step to settle).
    """
    steps = np.geomspace(2.0, 100.0, 32) if steps is None else steps
    scales = np.linspace(0.25, 3.0, 32) if scales is None else scales
    dt = (0.01 if engine.startswith("analytic") else 0.001) if dt is None else dt
    base = Case.from_specs(
        friction=friction,
        controller="slip",
        observer=f"{friction}:K1=0,K2=1",
        u_max=u_max,
        duration=duration,
        dt=dt,
    )
    return sweep(
        base, Grid.of({"observer.scale": scales, "x_r": steps}), engine=engine, **sweep_options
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
