"""Batched analytic engine: many cases of eqs. (15)-(17) advance together, one lane per case.

Cases are grouped by structure (friction class, controller class, observer friction class or
none, duration, dt); within a group every parameter may differ from lane to lane. A group is
simulated by one set of *lane models*: instances of the ordinary friction, controller and
observer classes whose fields hold arrays of shape (N,) instead of floats (fields equal in
every lane stay scalars). The core classes already broadcast, so the closed-loop equations
are the same code paths that the per-case SciPy engine (:mod:`mjtraction.plant`) runs.

Integrator: ROS2, the two-stage Rosenbrock W-method of Verwer, Spee, Blom & Hundsdorfer
(1999, SIAM J. Sci. Comput. 20(4)), γ = 1 + 1/√2:

    (I − γ h J) k1 = F(y_n)
    (I − γ h J) k2 = F(y_n + h k1) − 2 k1
    y_{n+1} = y_n + (3/2) h k1 + (1/2) h k2

Why this one: the plant is stiff only in a few lane-local states (the slip velocity under a
sticking or sharp friction law, a LuGre bristle state, the observer's w), and ROS2 is second
order for *any* matrix J (a W-method), L-stable when J is the exact Jacobian. So J is a
per-lane finite-difference Jacobian over those stiff columns only (v_s, friction state,
observer state), the x and v columns are treated explicitly (their rates are the gains
G1, G2 ~ 1/s), and each step costs three to five right-hand-side evaluations on all lanes
and one batched small-matrix inverse, with no Newton iteration and no step-size control to
serialize the lanes. At the friction laws' kinks (Coulomb's stick/slip switch, saturation
of u) every one-step method drops to first order; the step is therefore fixed by
``max_step`` and accuracy against LSODA is stated in the tests and docs/sweeps.md.

A lane whose state leaves ``bound`` or stops being finite is a runaway: it is frozen, its
samples after that time are NaN, and :attr:`BatchResult.runaway_time` records when; the
per-case engine raises SimulationError in the same situation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .control import Controller
from .friction import FrictionModel, FriedlandHysteresis
from .observer import SlipObserver
from .sim import Case, Trajectory

__all__ = ["BatchResult", "LaneModels", "run_grouped", "simulate_batch", "structure_key"]

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)

# Fields that select a code path (a Python ``if`` on the value) and so must be one scalar per
# group: lanes that differ in them go to different groups.
_STRUCTURAL: dict[type, tuple[str, ...]] = {FriedlandHysteresis: ("eps",)}


def _structural_values(model: object) -> tuple:
    for cls, names in _STRUCTURAL.items():
        if isinstance(model, cls):
            return tuple((n, getattr(model, n) > 0) for n in names)
    return ()


def structure_key(case: Case) -> tuple:
    """Cases with equal keys can share one vectorized group."""
    obs = case.observer
    return (
        type(case.friction),
        _structural_values(case.friction),
        type(case.controller),
        None if obs is None else (type(obs.friction), _structural_values(obs.friction)),
        case.duration,
        case.dt,
    )


def _stack(objs: Sequence[Any]) -> Any:
    """One instance of the objects' common dataclass whose differing fields are (N,) arrays.

    Built without __post_init__: every object was validated when it was made. ``None`` in
    u_max (no saturation) becomes inf so that mixed lanes still clip correctly.
    """
    cls = type(objs[0])
    out = object.__new__(cls)
    for f in dataclasses.fields(cls):
        vals = [getattr(o, f.name) for o in objs]
        if isinstance(vals[0], FrictionModel):
            value = _stack(vals)
        elif f.name == "u_max":
            arr = np.array([math.inf if v is None else v for v in vals], dtype=float)
            value = None if all(v is None for v in vals) else _scalar_or_array(arr)
        else:
            value = _scalar_or_array(np.asarray(vals, dtype=float))
        object.__setattr__(out, f.name, value)
    return out


def _scalar_or_array(arr: NDArray) -> float | NDArray:
    return float(arr[0]) if np.all(arr == arr[0]) else arr


@dataclass(frozen=True)
class LaneModels:
    """The closed loop of one structure group with per-lane parameters.

    c, x_r: (N,) arrays; friction, controller, observer: lane models (see module doc).
    State y has shape (N, n): [x, v, v_s, friction state..., observer w].
    """

    c: NDArray
    x_r: NDArray
    friction: FrictionModel
    controller: Controller
    observer: SlipObserver | None

    @classmethod
    def from_cases(cls, cases: Sequence[Case]) -> LaneModels:
        keys = {structure_key(k) for k in cases}
        if len(keys) != 1:
            raise ValueError("LaneModels needs cases of one structure; use simulate_batch")
        obs = [k.observer for k in cases]
        return cls(
            c=np.array([k.plant.c for k in cases]),
            x_r=np.array([k.x_r for k in cases]),
            friction=_stack([k.friction for k in cases]),
            controller=_stack([k.controller for k in cases]),
            observer=None if obs[0] is None else _stack(obs),
        )

    @property
    def n_z(self) -> int:
        return self.friction.n_states

    @property
    def n_states(self) -> int:
        return 3 + self.n_z + (self.observer is not None)

    @property
    def stiff_columns(self) -> list[int]:
        """States whose own rates can be stiff: v_s, the friction state, the observer state."""
        return list(range(2, self.n_states))

    def initial_state(self) -> NDArray:
        """At rest, unloaded friction, the observer believing there is no slip."""
        n = len(self.c)
        y = np.zeros((n, self.n_states))
        if self.n_z:
            y[:, 3 : 3 + self.n_z] = self.friction.z0((n,))
        if self.observer is not None:
            y[:, -1] = self.observer.w0(y[:, 0], y[:, 1])
        return y

    def signals(self, y: NDArray) -> dict[str, NDArray | None]:
        """u [m/s²], hold [m/s²], traction f [m/s²], slip estimate [m/s] at states y (N, n)."""
        x, v, vs = y[:, 0], y[:, 1], y[:, 2]
        z = y[:, 3 : 3 + self.n_z] if self.n_z else None
        if self.observer is not None:
            vs_hat = self.observer.estimate(x, v, y[:, -1])
            vs_used = vs_hat
        else:
            vs_hat = None
            vs_used = vs
        u = self.controller(self.x_r, x, v, vs_used)
        hold = u / self.c
        f = self.friction.force(vs, z, v=v, hold=hold)
        return {"u": u, "hold": hold, "f": f, "v_s_hat": vs_hat, "z": z}

    def rhs(self, y: NDArray) -> NDArray:
        """dy/dt, the same equations as :meth:`mjtraction.plant.ClosedLoop.rhs`, lane-wise."""
        s = self.signals(y)
        dy = np.empty_like(y)
        dy[:, 0] = y[:, 1]
        dy[:, 1] = s["f"]
        dy[:, 2] = self.c * (s["hold"] - s["f"])
        if self.n_z:
            dy[:, 3 : 3 + self.n_z] = self.friction.dz(y[:, 2], s["z"])
        if self.observer is not None:
            dy[:, -1] = self.observer.dw(y[:, 0], y[:, 1], y[:, -1], s["u"])
        return dy

    def ros2_step(self, y: NDArray, h: float) -> NDArray:
        """One ROS2 step of size h [s] for every lane (see module doc).

        J has nonzero columns only for the stiff states s, so I − γhJ is block triangular:
        the stiff block (I − γh J_ss), at most 3 × 3, is inverted in closed form lane by
        lane, and the x, v rows follow by substitution, k_xv = F_xv + γh J_xv,s k_s.
        """
        f0 = self.rhs(y)
        cols = self.stiff_columns
        jac = np.empty((y.shape[0], y.shape[1], len(cols)))  # ∂F/∂y_s, lanes first
        for m, j in enumerate(cols):
            delta = 1e-7 * np.maximum(1.0, np.abs(y[:, j]))
            yp = y.copy()
            yp[:, j] += delta
            jac[:, :, m] = (self.rhs(yp) - f0) / delta[:, None]
        gh = GAMMA * h
        w_ss = _inverse(np.eye(len(cols)) - gh * jac[:, cols, :])
        j_xs = gh * jac[:, :2, :]

        def solve(rhs: NDArray) -> NDArray:
            k = np.empty_like(rhs)
            k_s = np.einsum("lij,lj->li", w_ss, rhs[:, cols])
            k[:, cols] = k_s
            k[:, :2] = rhs[:, :2] + np.einsum("lij,lj->li", j_xs, k_s)
            return k

        k1 = solve(f0)
        k2 = solve(self.rhs(y + h * k1) - 2.0 * k1)
        return y + 1.5 * h * k1 + 0.5 * h * k2


def _inverse(a: NDArray) -> NDArray:
    """Inverses of a stack of k × k matrices (L, k, k): closed form for k <= 3.

    LAPACK's batched inverse costs about a microsecond per tiny matrix in call overhead;
    the adjugate formula is a few vector operations over all lanes.
    """
    k = a.shape[-1]
    if k == 1:
        return 1.0 / a
    if k == 2:
        det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
        adj = np.stack(
            [np.stack([a[:, 1, 1], -a[:, 0, 1]], -1), np.stack([-a[:, 1, 0], a[:, 0, 0]], -1)], -2
        )
        return adj / det[:, None, None]
    if k == 3:
        c = np.cross(a[:, 1], a[:, 2]), np.cross(a[:, 2], a[:, 0]), np.cross(a[:, 0], a[:, 1])
        adj = np.stack(c, axis=-1)  # columns are the cofactor rows
        det = np.einsum("li,li->l", a[:, 0], c[0])
        return adj / det[:, None, None]
    return np.linalg.inv(a)


@dataclass(frozen=True)
class BatchResult:
    """Sampled signals of N cases at the common times t.

    t [s] (n,); x [m], v [m/s], v_s [m/s], u [m/s²], f [m/s²], v_s_hat [m/s] (NaN in lanes
    without an observer): (N, n) arrays, NaN after a lane's runaway.
    runaway_time: (N,) the first output time [s] after the lane left the bound, from which
        its samples are NaN (NaN if it never did).
    """

    t: NDArray
    x: NDArray
    v: NDArray
    v_s: NDArray
    u: NDArray
    f: NDArray
    v_s_hat: NDArray
    runaway_time: NDArray
    cases: tuple[Case, ...]
    engine: str = "analytic-batch"

    def __len__(self) -> int:
        return len(self.cases)

    def trajectory(self, i: int) -> Trajectory:
        """Lane i as a per-case Trajectory (refused for a runaway lane: it has NaN)."""
        if np.isfinite(self.runaway_time[i]):
            raise ValueError(
                f"lane {i} ran away at t = {self.runaway_time[i]:.4g} s; it has no full trajectory"
            )
        case = self.cases[i]
        return Trajectory(
            t=self.t,
            x=self.x[i],
            v=self.v[i],
            v_s=self.v_s[i],
            u=self.u[i],
            f=self.f[i],
            v_s_hat=None if case.observer is None else self.v_s_hat[i],
            case=case,
            engine=self.engine,
        )


def _simulate_group(cases: Sequence[Case], max_step: float, bound: float) -> dict[str, NDArray]:
    lanes = LaneModels.from_cases(cases)
    t = cases[0].t
    dt = cases[0].dt
    n_sub = max(1, math.ceil(dt / max_step - 1e-9))
    h = dt / n_sub
    n_lanes, n_t = len(cases), len(t)
    out = {k: np.full((n_lanes, n_t), np.nan) for k in ("x", "v", "v_s", "u", "f", "v_s_hat")}
    runaway = np.full(n_lanes, np.nan)
    alive = np.ones(n_lanes, dtype=bool)
    y = lanes.initial_state()

    def record(i: int) -> None:
        s = lanes.signals(y)
        for k, val in (
            ("x", y[:, 0]),
            ("v", y[:, 1]),
            ("v_s", y[:, 2]),
            ("u", s["u"]),
            ("f", s["f"]),
            ("v_s_hat", s["v_s_hat"]),
        ):
            if val is not None:
                out[k][alive, i] = np.broadcast_to(val, (n_lanes,))[alive]

    record(0)
    for i in range(1, n_t):
        for _ in range(n_sub):
            y_new = lanes.ros2_step(y, h)
            bad = alive & ~(
                np.all(np.isfinite(y_new), axis=1) & (np.max(np.abs(y_new), axis=1) <= bound)
            )
            if bad.any():
                runaway[bad] = t[i]
                alive &= ~bad
            y = np.where(alive[:, None], y_new, y)
        record(i)
    out["runaway_time"] = runaway
    out["t"] = t
    return out


def check_batch(cases: Sequence[Case], what: str) -> tuple[Case, ...]:
    """The cases as a tuple, refused unless they are Cases sharing one duration and dt."""
    cases = tuple(cases)
    if not cases:
        raise ValueError(f"{what} needs at least one case")
    for k in cases:
        if not isinstance(k, Case):
            raise TypeError(f"cases must be Case objects, got {type(k).__name__}")
    grids = {(k.duration, k.dt) for k in cases}
    if len(grids) != 1:
        raise ValueError(f"all cases of a batch must share duration and dt; got {sorted(grids)}")
    return cases


def simulate_batch(
    cases: Sequence[Case], *, max_step: float = 0.01, bound: float = 1e8
) -> BatchResult:
    """Simulate many cases of the analytic model together (ROS2, fixed step).

    cases: all must share duration [s] and dt [s] (the output grid).
    max_step: largest integration step [s]; each output interval dt is split into
        ceil(dt/max_step) equal steps.
    bound: a state past this magnitude is a runaway (the lane is frozen, NaN after).
    """
    cases = check_batch(cases, "simulate_batch")
    if not (math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
    return run_grouped(cases, lambda group: _simulate_group(group, max_step, bound))


SIGNALS = ("x", "v", "v_s", "u", "f", "v_s_hat")


def run_grouped(
    cases: tuple[Case, ...],
    run_group: Callable[[list[Case]], dict[str, NDArray]],
    engine: str = "analytic-batch",
) -> BatchResult:
    """Run each structure group of ``cases`` with ``run_group``; lanes back in case order.

    One group (the usual sweep) is returned as computed, without a second copy.
    """
    groups: dict[tuple, list[int]] = {}
    for i, k in enumerate(cases):
        groups.setdefault(structure_key(k), []).append(i)
    t = cases[0].t
    if len(groups) == 1:
        res = run_group(list(cases))
        cols, runaway = {k: res[k] for k in SIGNALS}, res["runaway_time"]
    else:
        cols = {k: np.full((len(cases), len(t)), np.nan) for k in SIGNALS}
        runaway = np.full(len(cases), np.nan)
        for idx in groups.values():
            res = run_group([cases[i] for i in idx])
            for k in cols:
                cols[k][idx] = res[k]
            runaway[idx] = res["runaway_time"]
    return BatchResult(t=t, runaway_time=runaway, cases=cases, engine=engine, **cols)
