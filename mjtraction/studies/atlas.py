"""The atlas: two stability boundaries computed four ways, and over MuJoCo's contact settings.

Boundaries (both found by :func:`mjtraction.analysis.describing.critical_step`, bisection on runs):

- **law (18)**: the critical step [m] of the paper's case (Coulomb, c = 1, G1 = 1,
  G2 = 1.414; 60 s runs lengthened while undecided);
- **observer**: the critical step [m] of law (22) (G1 = 1, G2 = 4, G3 = 25, |u| <= 10) on the
  slip observer with an overestimated friction level (:data:`OBSERVER_SCALE` × the true one,
  K1 = 0, K2 = 1, soft Coulomb model), the paper's Figure 8-9 failure (120 s runs).

Ways: ``df`` (the describing function's predicted step: :func:`mjtraction.studies.provedmap.
predicted_step` for law 18, :func:`mjtraction.analysis.observerdf.observer_boundary_prediction` for
the
observer, a two-nonlinearity harmonic balance that underestimates that boundary about
threefold, docs/analysis.md), ``analytic`` (the reduced model, soft Coulomb for the observer
case), ``injected`` (MuJoCo with the package's friction through the passive callback) and
``native`` (MuJoCo's own contact friction, μ = g·μmax/g: a regularised Coulomb cone, creep
and no true stiction, google-deepmind/mujoco#3328). Native contact is then varied one
setting at a time around :class:`mjtraction.engines.cartmodel.NativeContact`'s defaults:
impratio, the solref time constant, the cone, noslip iterations and the time step.

Compute (:func:`run_atlas`, rows), then write (:func:`atlas_frame`, :func:`markdown_tables`),
then plot (:func:`plot_atlas`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from mjtraction.engines.cartmodel import NativeContact

__all__ = [
    "BOUNDARIES",
    "OBSERVER_SCALE",
    "AtlasRow",
    "AtlasSettings",
    "atlas_case",
    "atlas_frame",
    "atlas_size",
    "markdown_tables",
    "plot_atlas",
    "run_atlas",
]

BOUNDARIES = ("law18", "observer")
OBSERVER_SCALE = 2.0  # the observer's friction level over the true one (the paper's 2x)
WAYS = ("df", "analytic", "injected", "native")
SETTINGS = ("impratio", "solref", "cone", "noslip", "dt")
DEFAULT_NATIVE: dict[str, Any] = {  # the shipped native contact's (NativeContact()) values
    "impratio": NativeContact().impratio,
    "solref": NativeContact().solref[0],
    "cone": NativeContact().cone,
    "noslip": NativeContact().noslip_iterations,
    "dt": 1e-3,
}


@dataclass(frozen=True)
class AtlasSettings:
    """What the atlas varies and how finely.

    impratio [-], solref (time constants [s]), cone ('elliptic', 'pyramidal'), noslip
    (iterations [-]), dt (MuJoCo time steps [s]): the values of each native-contact setting,
    varied one at a time (the others at NativeContact's defaults: impratio 1e6, solref 5 ms,
    elliptic, noslip 0, dt 1 ms; see DEFAULT_NATIVE); rtol: the critical steps' relative
    bracket [-];
    boundaries: which of :data:`BOUNDARIES`.
    """

    impratio: tuple[float, ...] = (1.0, 10.0, 100.0)
    solref: tuple[float, ...] = (0.004, 0.01, 0.02)
    cone: tuple[str, ...] = ("elliptic", "pyramidal")
    noslip: tuple[int, ...] = (0, 10)
    dt: tuple[float, ...] = (5e-4, 1e-3, 2e-3)
    rtol: float = 1e-3
    boundaries: tuple[str, ...] = BOUNDARIES

    def __post_init__(self) -> None:
        for name in ("impratio", "solref", "dt"):
            vals = getattr(self, name)
            if not all(isinstance(v, int | float) and v > 0 and math.isfinite(v) for v in vals):
                raise ValueError(f"{name} values must be finite numbers > 0, got {vals!r}")
        if not set(self.cone) <= {"elliptic", "pyramidal"}:
            raise ValueError(f"cone values must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if not all(int(v) == v and v >= 0 for v in self.noslip):
            raise ValueError(f"noslip values must be integers >= 0, got {self.noslip!r}")
        if any(d > 0.004 for d in self.dt):
            raise ValueError(f"dt values must be <= 4 ms (the contact's stability), got {self.dt}")
        floor = 2.0 * DEFAULT_NATIVE["dt"]  # the solref entries run at the default time step
        if any(v < floor for v in self.solref):
            raise ValueError(
                f"solref values must be >= {floor * 1e3:g} ms (2 × the default time step): "
                "MuJoCo raises a smaller time constant to that, so the row "
                f"would name a setting never applied; got {self.solref}"
            )
        if not 1e-6 <= self.rtol <= 0.1:
            raise ValueError(f"rtol must be in [1e-6, 0.1], got {self.rtol!r}")
        if not self.boundaries or not set(self.boundaries) <= set(BOUNDARIES):
            raise ValueError(f"boundaries must be a non-empty subset of {BOUNDARIES}")

    @classmethod
    def quick(cls, **changes) -> AtlasSettings:
        """One non-default value per setting, law (18) only, rtol 1e-2 (tests)."""
        base: dict[str, Any] = dict(
            impratio=(10.0,),
            solref=(0.02,),
            cone=("pyramidal",),
            noslip=(10,),
            dt=(2e-3,),
            rtol=1e-2,
            boundaries=("law18",),
        )
        return cls(**(base | changes))


@dataclass(frozen=True)
class AtlasRow:
    """One atlas entry: a boundary computed one way, with one native setting changed.

    boundary: 'law18' or 'observer'; way: 'df', 'analytic', 'injected', 'native';
    setting: the changed native setting ('' for the other ways and the native default);
    value: its value; critical_step [m] (inf: every step up to 1e4 converged; a bisection's
    lower end: the boundary is in [critical_step, (1 + rtol) critical_step]); options:
    what :func:`mjtraction.engines.simulate` got (contact, native, physics_dt); rtol: the
    bisection's relative bracket (0: a closed form, the describing function); value is
    the setting as the model applied it and ``requested`` what was asked for where the
    model changed it (a solref time constant below 2·dt is raised to 2·dt:
    :meth:`~mjtraction.engines.cartmodel.NativeContact.applied`), else None.
    """

    boundary: str
    way: str
    setting: str
    value: Any
    critical_step: float
    options: dict = field(default_factory=dict, compare=False)
    rtol: float = 0.0
    requested: Any = None


def atlas_case(boundary: str, dt: float = 1e-3):
    """The :class:`mjtraction.Case` of a boundary (module doc), output every ``dt`` [s] on
    MuJoCo (every 10 ms on the analytic engine: pass dt=0.01)."""
    from mjtraction.case import Case

    if boundary == "law18":
        return Case.from_specs(duration=60.0, output_dt=dt)
    if boundary == "observer":
        return Case.from_specs(
            friction="soft-coulomb",
            controller="slip",
            observer=f"soft-coulomb:scale={OBSERVER_SCALE:g},K1=0,K2=1",
            u_max=10.0,
            duration=120.0,
            output_dt=dt,
        )
    raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")


def native_options(setting: str = "", value: Any = None) -> dict:
    """simulate()'s options for native contact with ``setting`` = ``value`` (the rest at
    the defaults): contact, native (a NativeContact, as the model applies it at
    physics_dt: :meth:`~mjtraction.engines.cartmodel.NativeContact.applied`), physics_dt."""
    s: dict[str, Any] = dict(DEFAULT_NATIVE)
    if setting:
        if setting not in SETTINGS:
            raise ValueError(f"setting must be one of {SETTINGS}, got {setting!r}")
        s[setting] = value
    native = NativeContact(
        impratio=float(s["impratio"]),
        solref=(float(s["solref"]), 1.0),
        cone=str(s["cone"]),
        noslip_iterations=int(s["noslip"]),
    )
    dt = float(s["dt"])
    return {"contact": "native", "native": native.applied(dt), "physics_dt": dt}


def _applied(setting: str, value: Any, options: dict) -> Any:
    """The value of ``setting`` in ``options`` as the model applies it."""
    if setting == "solref":
        return options["native"].solref[0]
    return value


def _jobs(settings: AtlasSettings) -> list[tuple[str, str, str, Any]]:
    """(boundary, way, setting, value) of every entry, the cheap ones first."""
    jobs = []
    for b in settings.boundaries:
        jobs.append((b, "df", "", None))
        jobs += [(b, "analytic", "", None), (b, "injected", "", None), (b, "native", "", None)]
        for name in SETTINGS:
            for v in getattr(settings, name):
                if v != DEFAULT_NATIVE[name]:
                    jobs.append((b, "native", name, v))
    return jobs


def atlas_size(settings: AtlasSettings) -> int:
    """How many entries (each a bisection on simulations) ``settings`` makes."""
    return len(_jobs(settings))


def _start(boundary: str) -> float:
    return 2.0 if boundary == "law18" else 20.0  # the first step the bisection tries [m]


def run_job(boundary: str, way: str, setting: str, value: Any, rtol: float) -> AtlasRow:
    """One atlas entry (see :class:`AtlasRow`)."""
    from mjtraction.analysis.describing import critical_step

    if way == "df":
        case = atlas_case(boundary)
        if boundary == "law18":
            from mjtraction.studies.provedmap import predicted_step

            return AtlasRow(boundary, way, "", None, predicted_step(case))
        from mjtraction.analysis.observerdf import observer_boundary_prediction

        step = observer_boundary_prediction(
            case.plant, case.controller, case.observer, case.friction
        )
        return AtlasRow(boundary, way, "", None, step)
    if way == "analytic":
        opts: dict[str, Any] = {}
        case, engine = atlas_case(boundary, 0.01), "analytic"
    elif way == "injected":
        case, engine, opts = atlas_case(boundary), "mujoco", {"contact": "injected"}
    else:
        opts = native_options(setting, value)
        case, engine = atlas_case(boundary, max(opts["physics_dt"], 1e-3)), "mujoco"
    applied = _applied(setting, value, opts) if way == "native" else value
    asked = None if applied == value else value
    xc = critical_step(case, engine, rtol=rtol, start=_start(boundary), progress=False, **opts)
    return AtlasRow(boundary, way, setting, applied, float(xc), opts, rtol, asked)


def run_atlas(
    settings: AtlasSettings | None = None, progress: bool = True, workers: int = 1
) -> list[AtlasRow]:
    """Every atlas entry, in order (a tqdm bar, one tick per entry, with ``progress``);
    ``workers`` > 1: that many processes (spawned), each entry one task."""
    from tqdm.auto import tqdm

    settings = settings or AtlasSettings()
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    jobs = _jobs(settings)
    rows: list[AtlasRow | None] = [None] * len(jobs)
    with tqdm(total=len(jobs), desc="atlas", unit="boundary", disable=not progress) as bar:
        if workers == 1:
            for i, (b, way, name, v) in enumerate(jobs):
                bar.set_postfix_str(f"{b} {way} {name}={v}" if name else f"{b} {way}")
                rows[i] = run_job(b, way, name, v, settings.rtol)
                bar.update()
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor, as_completed

            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futs = {pool.submit(run_job, *j, settings.rtol): i for i, j in enumerate(jobs)}
                for f in as_completed(futs):
                    rows[futs[f]] = f.result()
                    bar.update()
    return [r for r in rows if r is not None]


def _label(r: AtlasRow) -> str:
    if r.setting == "":
        return "default" if r.way == "native" else ""
    if r.setting == "dt":
        return f"dt = {r.value * 1e3:g} ms"
    if r.setting == "solref":
        asked = "" if r.requested is None else f" (asked {r.requested * 1e3:g} ms, below 2·dt)"
        return f"solref = {r.value * 1e3:g} ms{asked}"
    return f"{r.setting} = {r.value}"


def atlas_frame(rows: Sequence[AtlasRow]):
    """The rows as a pandas DataFrame: boundary, way, setting, value (as applied),
    requested (what was asked for where the model applied another value, else ''),
    critical_step [m], rtol, change [-] (relative to the native default of the same
    boundary; NaN for other ways)."""
    import pandas as pd

    ref = {r.boundary: r.critical_step for r in rows if r.way == "native" and not r.setting}
    data = [
        {
            "boundary": r.boundary,
            "way": r.way,
            "setting": r.setting or ("default" if r.way == "native" else ""),
            "value": "" if r.value is None else r.value,
            "requested": "" if r.requested is None else r.requested,
            "critical_step": r.critical_step,
            "rtol": r.rtol,
            "change": (r.critical_step / ref[r.boundary] - 1.0)
            if r.way == "native" and r.boundary in ref
            else math.nan,
        }
        for r in rows
    ]
    return pd.DataFrame(data)


_TITLES = {"law18": "law (18) critical step [m]", "observer": "observer boundary [m]"}
_WAYS = {
    "df": "describing function",
    "analytic": "analytic engine",
    "injected": "MuJoCo, injected friction",
    "native": "MuJoCo, native contact",
}


def markdown_tables(rows: Sequence[AtlasRow]) -> str:
    """Two Markdown tables: the boundaries four ways, and native contact over its settings
    (each step a bisection's lower end; the relative bracket is said under the tables)."""
    bounds = [b for b in BOUNDARIES if any(r.boundary == b for r in rows)]
    get = {(r.boundary, r.way, r.setting, r.value): r.critical_step for r in rows}
    out = ["| way | " + " | ".join(_TITLES[b] for b in bounds) + " |"]
    out.append("|---|" + "---|" * len(bounds))
    for way in WAYS:
        cells = []
        for b in bounds:
            v = get.get((b, way, "", None))
            cells.append("—" if v is None else f"{v:.4g}")
        out.append(f"| {_WAYS[way]} | " + " | ".join(cells) + " |")
    out += ["", "| native setting | " + " | ".join(_TITLES[b] for b in bounds) + " |"]
    out.append("|---|" + "---|" * len(bounds))
    ref = {b: get.get((b, "native", "", None)) for b in bounds}
    seen: list[tuple[str, Any]] = []
    asked: dict[tuple[str, Any], Any] = {}
    for r in rows:
        if r.way == "native" and (r.setting, r.value) not in seen:
            seen.append((r.setting, r.value))
            asked[(r.setting, r.value)] = r.requested
    for setting, value in seen:
        cells = []
        for b in bounds:
            v, v_ref = get.get((b, "native", setting, value)), ref[b]
            if v is None:
                cells.append("—")
            elif setting and v_ref:
                cells.append(f"{v:.4g} ({v / v_ref - 1:+.1%})")
            else:
                cells.append(f"{v:.4g}")
        label = _label(AtlasRow("", "native", setting, value, 0.0, requested=asked[setting, value]))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    rtols = sorted({r.rtol for r in rows if r.rtol > 0})
    if rtols:
        out += [
            "",
            f"Each simulated step is a bisection's last converging step; the boundary lies "
            f"within {', '.join(f'{x:g}' for x in rtols)} (relative) above it.",
        ]
    return "\n".join(out) + "\n"


def plot_atlas(rows: Sequence[AtlasRow], *, axes=None):
    """One panel per boundary: a row per way and per native setting, each critical step a
    dot with its bisection bracket [x, (1 + rtol) x] as a bar to its right; the analytic
    value dashed, the native default dotted. Returns the figure."""
    import matplotlib.pyplot as plt

    bounds = [b for b in BOUNDARIES if any(r.boundary == b for r in rows)]
    if axes is None:
        fig, axes = plt.subplots(
            1, len(bounds), figsize=(5.5 * len(bounds), 5.0), layout="constrained", squeeze=False
        )
        axes = axes[0]
    fig = axes[0].figure
    colours = {"df": "#6a3d9a", "analytic": "#1f78b4", "injected": "#33a02c", "native": "#e6550d"}
    for ax, b in zip(axes, bounds, strict=True):
        mine = [r for r in rows if r.boundary == b]
        labels = [_WAYS[r.way] if r.way != "native" else f"native: {_label(r)}" for r in mine]
        vals = [r.critical_step if math.isfinite(r.critical_step) else math.nan for r in mine]
        y = list(range(len(mine)))
        for yi, r, v in zip(y, mine, vals, strict=True):
            ax.errorbar(v, yi, xerr=[[0.0], [v * r.rtol]], fmt="o", color=colours[r.way], capsize=3)
        ax.set_yticks(y, labels, fontsize=8)
        ax.grid(axis="x", alpha=0.3)
        ax.invert_yaxis()
        for r in mine:
            if r.way == "analytic":
                ax.axvline(r.critical_step, color="#1f78b4", ls="--", lw=1)
            if r.way == "native" and not r.setting:
                ax.axvline(r.critical_step, color="k", ls=":", lw=1)
        finite = [v for v in vals if math.isfinite(v)]
        if finite:
            lo, hi = min(finite), max(finite) * (1 + max(r.rtol for r in mine))
            pad = 0.08 * (hi - lo) + 1e-3 * hi
            ax.set_xlim(lo - pad, hi + pad)
        ax.set_xlabel(_TITLES[b])
        ax.set_title(b.replace("law18", "law (18)").replace("observer", "law (22) + 2x observer"))
    fig.suptitle("Critical steps four ways and over MuJoCo's native contact settings")
    return fig
