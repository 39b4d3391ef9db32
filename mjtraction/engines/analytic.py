"""The analytic engine, one case: the reduced model (15)-(17) in closed loop.

The closed loop is :class:`mjtraction.closedloop.ClosedLoop` (one lane). In continuous time
(``case.control_dt`` None) the whole loop, observer included, is one ODE integrated over the
run by SciPy's ``solve_ivp`` (the Python path). Sampled (``control_dt`` set), the law and the
observer are evaluated at t_k = k·control_dt and u is held while the plant and its friction
state are integrated from t_k to t_k+1 (zero-order hold), on one of two paths
(``Trajectory.path``, ``path_reason``: :mod:`.paths`):

- **compiled** (``compiled=None`` where eligible, the default): the batched engine's
  compiled fixed-step ROS2 integrator (:mod:`.analytic_batch`, :mod:`.analytic_compiled`)
  run as a batch of one, step ``h`` <= :data:`SAMPLED_STEP` (5e-5 s) dividing both
  control_dt and output_dt. A 10 s run at 1 ms control costs 1.0-1.3× the same run on
  MuJoCo's Python step loop (what ``simulate`` runs for it) and 1.2-3.2× MuJoCo compiled,
  instead of 80× (Coulomb) to 2,200× (slipping LuGre) with one solve_ivp per sample
  (scripts/bench_analytic_sampled.py, 5 interleaved rounds on a loaded 2-core machine).
  **Accuracy**, measured against the solve_ivp path at rtol 1e-10 (law (18) at 1 ms
  control, runs of 0.4-6 s that roll, slip, stick and slip again, on Coulomb with and
  without stiction, soft Coulomb, LuGre and the other built-in models): max |Δ| <= 3e-4 of
  each signal's peak (x, v, v_s, u; worst measured: v_s on Coulomb with stiction 1.2, 2.0e-4;
  most runs 1e-6-1e-4). At a stick/slip switch every one-step method is first order, so the
  error is O(h) per switch (second order elsewhere; exact while the wheel rolls on
  Coulomb: ROS2 integrates a held drive exactly) and a run with many switches (a limit
  cycle) accumulates it: pass a smaller ``max_step`` or ``compiled=False`` there.
  tests/test_paths.py checks the bound and the exact rolling recurrence.
- **python**: one ``solve_ivp`` call per sample period (exact to rtol, slow for small
  periods): with ``compiled=False``, with solve_ivp's options (method, rtol, atol) given,
  or where the loop has no compiled form (a road, brake, devices, an estimator, a friction
  model without kernels: :func:`.analytic_compiled.why_not`), or where output_dt and
  control_dt have no common step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mjtraction.case import Case, Trajectory
from mjtraction.closedloop import RUNAWAY, ClosedLoop
from mjtraction.engines import analytic_compiled
from mjtraction.engines.paths import COMPILED, PYTHON, check_compiled, python_reason, warn_slow
from mjtraction.errors import Diverged, SimulationError
from mjtraction.params import PlantParams

__all__ = ["SAMPLED_STEP", "integrate", "rolling_acceleration", "simulate_analytic"]

SAMPLED_STEP = 5e-5
"""Largest ROS2 step [s] of the compiled sampled path. Measured on slipping runs (module
doc): 1 ms gives max |Δv_s| up to 6e-3 of its peak (LuGre), 1e-4 s 1.5e-5, 5e-5 s 1.3e-5,
2e-5 s 4e-6 (first order at switches); at 5e-5 s the compiled steps cost about as much as
the per-sample Python work (the law's sample) on LuGre, less on the static models."""

OPTIONS = ("method", "rtol", "atol", "max_step")


def rolling_acceleration(u: float, plant: PlantParams) -> float:
    """Cart acceleration [m/s²] rolling without slipping, eq. (13): v̇ = u / c."""
    return u / plant.c


def integrate(
    loop: ClosedLoop,
    t_eval: NDArray,
    y0: NDArray | None = None,
    u: float | None = None,
    *,
    method: str = "LSODA",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_step: float = np.inf,
    t0: float | None = None,
) -> NDArray:
    """States (n_y, len(t_eval)) of a one-lane loop from y0 (default: at rest) at t0
    (default t_eval[0]) to t_eval[-1]; u: the held drive [m/s²] (None: continuous time).

    A converging run's state decays towards zero, and over hundreds of seconds its
    components reach the subnormal range (1e-300), where LSODA's history breaks down and
    returns NaN while the state is still far inside the runaway bound. The integration is
    then restarted from the last finite sample with components below ``TINY`` set to zero
    (a change of at most 1e-200, some 190 orders below atol): the run continues as the
    converged run it is. NaN from a state with no tiny component is a failure
    (SimulationError naming the piece that returned NaN or inf and when, where one did:
    :meth:`ClosedLoop.blame`); a state past the bound is a divergence (Diverged).
    """
    t_eval = np.asarray(t_eval, dtype=float)
    y0 = loop.y0(1)[0] if y0 is None else np.asarray(y0, dtype=float)
    t0 = float(t_eval[0]) if t0 is None else t0
    out = np.empty((len(y0), len(t_eval)))
    done = 0  # output columns filled
    for _ in range(MAX_RESTARTS):
        y = _solve(loop, t_eval[done:], y0, u, t0, method, rtol, atol, max_step)
        finite = np.all(np.isfinite(y), axis=0)
        if finite.all():
            out[:, done:] = y
            return out
        first_bad = int(np.argmin(finite))
        out[:, done : done + first_bad] = y[:, :first_bad]
        if first_bad == 0 or not np.any(np.abs(y[:, first_bad - 1]) < TINY):
            raise SimulationError(
                f"solve_ivp ({method}) produced NaN or inf at t = {t_eval[done + first_bad]:.6g} s "
                "from a finite state inside the runaway bound"
            )
        done += first_bad - 1
        y0 = np.where(np.abs(y[:, first_bad - 1]) < TINY, 0.0, y[:, first_bad - 1])
        t0 = float(t_eval[done])
    raise SimulationError(f"solve_ivp ({method}) kept producing NaN ({MAX_RESTARTS} restarts)")


def _blamed(loop: ClosedLoop, t_bad: float, y_bad: NDArray, u: float | None, method: str) -> str:
    """The SimulationError message for rates that went NaN or inf at (t_bad, y_bad)."""
    why = loop.blame(t_bad, y_bad, u)
    if why is None:
        why = f"the closed loop's rates are NaN or inf at t = {t_bad:.6g} s"
    return f"{why} (solve_ivp {method}): the run failed"


TINY = 1e-200  # [state units] below this a decayed state component is zero
MAX_RESTARTS = 10


def _solve(
    loop: ClosedLoop,
    t_eval: NDArray,
    y0: NDArray,
    u: float | None,
    t0: float,
    method: str,
    rtol: float,
    atol: float,
    max_step: float,
) -> NDArray:
    def rhs(t: float, y: NDArray) -> NDArray:
        dy = loop.rhs(t, y[None, :], u)[0]
        # NaN or inf rates from a finite state inside the bound: a model or law returned
        # NaN or inf. Stop there (LSODA would retry ever smaller steps: measured, a law
        # returning inf ran for minutes); NaN states are the solver's own breakdown, judged
        # by the caller.
        if not np.isfinite(dy).all() and np.isfinite(y).all() and np.max(np.abs(y)) <= RUNAWAY:
            raise SimulationError(_blamed(loop, t, y.copy(), u, method))
        return dy

    def runaway(t: float, y: NDArray) -> float:
        return RUNAWAY - np.max(np.abs(y))

    runaway.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads the event's flag
    with np.errstate(invalid="ignore", over="ignore"):  # NaN is judged by the caller
        sol = solve_ivp(
            rhs,
            (t0, t_eval[-1]),
            y0,
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            events=runaway,
        )
    if sol.status == 1:
        t_run = float(sol.t_events[0][0])
        raise Diverged(
            f"state ran away past {RUNAWAY:g} at t = {t_run:.4g} s: the closed loop diverged",
            t_run,
        )
    if sol.status != 0:
        raise SimulationError(f"solve_ivp ({method}) failed: {sol.message}")
    return sol.y


def simulate_analytic(
    case: Case,
    *,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_step: float | None = None,
    compiled: bool | None = None,
) -> Trajectory:
    """Run ``case`` on the reduced model (see the module doc for the two paths).

    method, rtol, atol: solve_ivp's (default LSODA, 1e-8, 1e-10). LSODA switches to a stiff
    (BDF) method where the friction is stiff (LuGre, sharp soft Coulomb, the observer) and
    back. Giving any of them on a sampled case asks for the solve_ivp path.
    max_step [s]: solve_ivp's largest step, default the output interval (and the sample
    period when sampled), so the solver cannot step over a narrow stick band; on the
    compiled sampled path the largest ROS2 step (default :data:`SAMPLED_STEP`).
    compiled: None (default) the compiled ROS2 path for a sampled case where eligible,
    True requires it (a ValueError names what is missing; continuous time has none),
    False: solve_ivp. ``Trajectory.path``/``path_reason`` say which ran and why.
    Raises Diverged when a state passes the runaway bound, SimulationError on solver failure.
    """
    check_compiled(compiled)
    given = [n for n, o in (("method", method), ("rtol", rtol), ("atol", atol)) if o is not None]
    loop = ClosedLoop.of_cases([case], lanes=True)
    if case.control_dt is None:
        if compiled:
            raise ValueError(
                "compiled=True: the per-case analytic engine compiles sampled runs only "
                "(set case.control_dt); continuous time runs SciPy's solve_ivp"
            )
        reason = "continuous time: SciPy's solve_ivp (the compiled ROS2 path is for sampled runs)"
    else:
        why = _why_not(loop, case, given, max_step)
        if compiled is not False and why is None:
            return _sampled_compiled(case, SAMPLED_STEP if max_step is None else max_step)
        if compiled:
            raise ValueError(f"compiled=True: this case cannot run compiled ({why})")
        if compiled is None and why is not None:
            warn_slow("the analytic engine", why, loop)
        reason = python_reason(compiled, why)
    t = case.t
    step = case.output_dt if case.control_dt is None else min(case.output_dt, case.control_dt)
    opts: dict[str, Any] = dict(
        method="LSODA" if method is None else method,
        rtol=1e-8 if rtol is None else rtol,
        atol=1e-10 if atol is None else atol,
        max_step=step if max_step is None else max_step,
    )
    y0 = loop.y0(1)[0]
    mu = None
    if case.control_dt is None:
        y = integrate(loop, t, y0, None, **opts)
        u, vh = loop.drive(t, y.T)
        u = np.asarray(u, dtype=float)
    else:
        y, u, vh, mu = _sampled(loop, case, t, y0, opts)
    f = loop.forces(y.T, np.broadcast_to(u, y.shape[1:]))[0]
    return Trajectory(
        t=t,
        x=y[0],
        v=y[1],
        v_s=y[2],
        u=u,
        f=f,
        v_s_hat=None if case.observer is None else vh,
        case=case,
        engine="analytic",
        mu_hat=None if case.estimator is None else mu,
        path=PYTHON,
        path_reason=reason,
    )


def _why_not(loop: ClosedLoop, case: Case, given: list[str], max_step: float | None) -> str | None:
    """Why the sampled ``case`` does not take the compiled ROS2 path (None: it does)."""
    from mjtraction.engines.analytic_batch import step_size

    if given:
        return f"solve_ivp option(s) {', '.join(given)} given: the solve_ivp path"
    why = analytic_compiled.why_not(loop)
    if why is not None:
        return why
    if max_step is not None and not (math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
    try:
        step_size(case, SAMPLED_STEP if max_step is None else max_step)
    except ValueError as e:
        return str(e)
    return None


def _sampled_compiled(case: Case, max_step: float) -> Trajectory:
    """The sampled case as a batch of one on the compiled ROS2 path (module doc)."""
    from mjtraction.engines.analytic_batch import simulate_batch

    r = simulate_batch([case], max_step=max_step, compiled=True)
    if r.failure is not None and r.failure[0]:  # NaN or inf from a model or law
        raise SimulationError(str(r.failure[0]))
    t_run = float(r.runaway_time[0])
    if math.isfinite(t_run):
        raise Diverged(
            f"state ran away past {RUNAWAY:g} by t = {t_run:.4g} s: the closed loop diverged",
            t_run,
        )
    # the signals are kept: trajectories=True
    assert r.x is not None and r.v is not None and r.v_s is not None
    assert r.u is not None and r.f is not None and r.v_s_hat is not None
    return Trajectory(
        t=r.t,
        x=r.x[0],
        v=r.v[0],
        v_s=r.v_s[0],
        u=r.u[0],
        f=r.f[0],
        v_s_hat=None if case.observer is None else r.v_s_hat[0],
        case=case,
        engine="analytic",
        path=COMPILED,
        path_reason="",
    )


def _sampled(
    loop: ClosedLoop, case: Case, t: NDArray, y0: NDArray, opts: dict
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The zero-order-hold run: states at t, and the held u, v̂_s and μ̂ at each output time.

    The output at t_i carries the u of sample k = floor(t_i / control_dt): a sample at an
    output time is taken on the state at that time, as the fixed-step engines do.
    """
    dtc, T, tol = case.control_dt, case.duration, 1e-9
    assert dtc is not None  # the caller runs this only for a sampled law
    n = len(t)
    y = np.empty((loop.n_y, n))
    u_out = np.empty(n)
    vh_out = np.full(n, np.nan)
    mu_out = np.full(n, np.nan)
    q, w = loop.q0(1), loop.w0(np.zeros(1))
    yk, i = y0, 0

    def record(j: int, state: NDArray, u: float, vh: Any) -> None:
        y[:, j] = state
        u_out[j] = u
        vh_out[j] = float(np.reshape(vh, -1)[0])
        mu_out[j] = float(np.reshape(loop.mu_hat(q), -1)[0])

    last = math.floor(T / dtc + tol)
    for k in range(last + 1):
        tk = k * dtc
        u, q, w, vh = loop.sample(np.full(1, tk), yk[None, 0], yk[None, 1], yk[None, 2], q, w)
        uk = float(np.reshape(u, -1)[0])
        while i < n and t[i] <= tk + tol * max(1.0, tk):
            record(i, yk, uk, vh)
            i += 1
        t_next = min((k + 1) * dtc, T)
        if t_next <= tk + tol * max(1.0, tk):
            break
        inner = [j for j in range(i, n) if t[j] < t_next - tol * max(1.0, t_next)]
        ys = integrate(loop, np.array([*t[inner], t_next]), yk, uk, t0=tk, **opts)
        for col, j in enumerate(inner):
            record(j, ys[:, col], uk, vh)
        i += len(inner)
        yk = ys[:, -1]
        if k == last and i < n:  # the end falls between two samples
            record(i, yk, uk, vh)
            i += 1
    return y, u_out, vh_out, mu_out
