"""What a batched engine keeps of its lanes as they run: trajectories, metrics, or both.

Both batched engines (:mod:`.analytic_batch`, :mod:`.cart_batch`) hand every output sample
of every lane to a recorder and never keep a trajectory themselves:

- :class:`TrajectoryRecorder` stores the samples time-major, one contiguous (N,) row per
  output time (no masked strided column writes); a runaway lane's samples from its
  runaway time on are set to NaN once, at the end; the (N, n) arrays returned are
  transposed views of those buffers.
- :class:`MetricsRecorder` reduces the samples to the sweep's outcome and step metrics as
  the run goes, O(N) memory whatever the duration. Each quantity is the running form of
  its definition in :mod:`mjtraction.closedloop.metrics` and
  :func:`mjtraction.analysis.describing.outcome_arrays`
  (window criterion, x0 = 0), with the same floating-point operations in the same order,
  so the numbers are bit-identical to those computed from the full trajectory
  (tests/test_streaming.py):

  settling_time: the index of the last sample outside the band (``last_out``);
  overshoot: running max of sign(x_r)·(x − x_r), clipped at 0 and scaled at the end;
  peak_slip, peak_u: running max |v_s|, |u|; final_error: the last x;
  outcome: running max of |x − x_r| over the samples in the last ``window`` of the run;
  a lane with any non-finite x gets NaN metrics and "diverged" if it ran away (left the
  runaway bound) or "failed" if a model, law or step produced NaN or inf (the engine
  says which, :meth:`Recorder.fail`, and the reason goes in "reason"); a non-finite v_s
  or u makes that peak NaN.

Early exit (``StreamSpec.early_exit``): :meth:`MetricsRecorder.exits` says which lanes'
outcome is already what the full-length run's would be, and the engine stops stepping them
(see :func:`decide` for the rule and what an exited lane's metrics are).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mjtraction.closedloop.metrics import SETTLING_BAND
from mjtraction.engines.batching import SIGNALS

__all__ = [
    "FAILED",
    "METRICS",
    "RAN_AWAY",
    "MetricsRecorder",
    "StreamSpec",
    "TrajectoryRecorder",
    "failure_reason",
    "stop_codes",
]

METRICS = ("outcome", "settling_time", "overshoot", "peak_slip", "peak_u", "final_error")

# Why a lane stopped stepping (the engines' per-lane stop codes; the compiled loops,
# analytic_loop.py and cart_batch_compiled.py, apply the same rule as stop_codes).
RAN_AWAY = 1  # a finite state past the runaway bound: the loop diverged
FAILED = 2  # a state, force or command that is NaN or inf: a numerical failure


def stop_codes(states: NDArray, bound: float) -> NDArray:
    """Per row of states (N, k): 0 (finite, within ``bound``), :data:`RAN_AWAY` (finite, some
    |component| > bound) or :data:`FAILED` (some component NaN or inf)."""
    states = np.asarray(states, dtype=float)
    finite = np.all(np.isfinite(states), axis=-1)
    with np.errstate(invalid="ignore"):
        past = np.max(np.abs(states), axis=-1) > bound
    return np.where(~finite, FAILED, np.where(past, RAN_AWAY, 0))


def failure_reason(case, t: float, y: NDArray, u=None, h: float = 0.0) -> str:
    """Why lane ``case`` went non-finite in a step from the finite analytic state y at t [s]
    (u: the held drive, None: continuous; h: the step [s]): the piece
    :meth:`~mjtraction.closedloop.ClosedLoop.blame` finds non-finite at y, or at the
    explicit Euler point y + h·ẏ, else the step itself."""
    from mjtraction.closedloop import ClosedLoop

    loop = ClosedLoop.of_cases([case])
    y = np.asarray(y, dtype=float)
    why = loop.blame(t, y, u)
    if why is None and h > 0:
        with np.errstate(all="ignore"):
            y1 = y + h * loop.rhs(t, y[None, :], u)[0]
        if np.all(np.isfinite(y1)):
            why = loop.blame(t + h, y1, u)
    if why is None:
        why = f"the integration step from t = {t:.6g} s produced NaN or inf (finite rates there)"
    return why


@dataclass(frozen=True)
class StreamSpec:
    """Which metrics a batched run computes as it goes (the sweep's; see module doc).

    window: the outcome window, a fraction of the run in (0, 1]; tol: the converged
        tolerance [-] (relative to |x_r|, metres for x_r = 0), > 0;
    band: the settling band [-] in (0, 1);
    early_exit: stop lanes whose outcome is decided (:func:`decide`); exited lanes get
        NaN for the metrics the rule does not decide, and their exit time [s].
    check_every: how often the early-exit rule is evaluated [s of simulated time], > 0.
    """

    window: float = 0.2
    tol: float = 0.01
    band: float = SETTLING_BAND
    early_exit: bool = False
    check_every: float = 0.5

    def __post_init__(self) -> None:
        if not 0 < self.window <= 1:
            raise ValueError(f"window must be in (0, 1], got {self.window!r}")
        if not (math.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be finite and > 0, got {self.tol!r}")
        if not 0 < self.band < 1:
            raise ValueError(f"band must be in (0, 1), got {self.band!r}")
        if not isinstance(self.early_exit, bool):
            raise ValueError(f"early_exit must be True or False, got {self.early_exit!r}")
        if not (math.isfinite(self.check_every) and self.check_every > 0):
            raise ValueError(f"check_every must be finite and > 0 [s], got {self.check_every!r}")


class TrajectoryRecorder:
    """Full trajectories of N lanes over n_t output samples, time-major buffers."""

    def __init__(self, n: int, n_t: int) -> None:
        self.buf = {k: np.empty((n_t, n)) for k in SIGNALS}

    def record(self, j: int, alive: NDArray | None, values: dict) -> None:
        """Sample j of every lane (values: signal -> (N,) array, scalar, or None = NaN)."""
        for k in SIGNALS:
            val = values.get(k)
            self.buf[k][j] = np.nan if val is None else val

    def finish(self, nan_from: NDArray) -> dict[str, NDArray]:
        """(N, n_t) arrays; lane i is NaN from sample nan_from[i] on (n_t or more: never)."""
        n_t = next(iter(self.buf.values())).shape[0]
        for lane in np.flatnonzero(nan_from < n_t):
            for b in self.buf.values():
                b[nan_from[lane] :, lane] = np.nan
        return {k: b.T for k, b in self.buf.items()}


class MetricsRecorder:
    """Running outcome and step metrics of N lanes (see module doc), O(N) memory.

    t: the output times [s] (n_t,); x_r: each lane's step [m] (N,); spec: StreamSpec;
    certificates: per lane, for early exit, a :class:`~mjtraction.analysis.convergence.Certificate`
        or None (no converged exit for that lane).
    """

    def __init__(
        self, t: NDArray, x_r: NDArray, spec: StreamSpec, certificates: Sequence | None = None
    ) -> None:
        n = len(x_r)
        self.t, self.spec, self.n_t = t, spec, len(t)
        self.x_r = np.asarray(x_r, dtype=float)
        step = np.abs(self.x_r)
        self.scale = np.where(step > 0, step, 1.0)  # metrics._scale; outcome's e0 (x0 = 0)
        self.band_abs = spec.band * self.scale
        self.sign = np.sign(self.x_r)
        self.in_window = t >= t[0] + (1.0 - spec.window) * (t[-1] - t[0])
        self.last_out = np.full(n, -1)
        self.over = np.full(n, -np.inf)
        self.peak_vs = np.zeros(n)
        self.peak_u = np.zeros(n)
        self.win_max = np.full(n, -np.inf)
        self.finite_x = np.ones(n, dtype=bool)
        self.finite_vs = np.ones(n, dtype=bool)
        self.finite_u = np.ones(n, dtype=bool)
        self.x_last = np.full(n, np.nan)
        self.exit_time = np.full(n, np.nan)
        self.decided = np.zeros(n, dtype=bool)
        self.exit_outcome = np.full(n, "", dtype="<U9")
        self.exit_settle = np.full(n, np.nan)
        self._groups = _certificate_groups(certificates) if spec.early_exit else []
        dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
        self.check_stride = max(1, round(spec.check_every / dt))

    def record(self, j: int, alive: NDArray, x, v_s, u) -> None:
        """Output sample j of every lane (lanes not ``alive`` count as NaN, a runaway)."""
        err = x - self.x_r
        aerr = np.abs(err)
        np.copyto(self.last_out, j, where=~(aerr <= self.band_abs))  # NaN: outside
        np.maximum(self.over, self.sign * err, out=self.over)
        avs, au = np.abs(v_s), np.abs(u)
        np.maximum(self.peak_vs, avs, out=self.peak_vs)
        np.maximum(self.peak_u, au, out=self.peak_u)
        if self.in_window[j]:
            np.maximum(self.win_max, aerr, out=self.win_max)
        self.finite_x &= alive
        self.finite_x &= np.isfinite(x)
        self.finite_vs &= np.isfinite(avs)
        self.finite_u &= np.isfinite(au)
        self.x_last = np.array(x, dtype=float)  # a copy: x may be a view of the state
        # (a live lane's u or v_s can't be non-finite without x going non-finite next)

    def exits(self, j: int, alive: NDArray, x, v, v_s) -> NDArray:
        """Lanes newly decided at sample j (all False unless early_exit; see :func:`decide`)."""
        if not self.spec.early_exit or j % self.check_stride or j == self.n_t - 1:
            return np.zeros(len(self.x_r), dtype=bool)
        new = decide(self, j, alive & ~self.decided, x, v, v_s)
        if new.any():
            self.decided |= new
            self.exit_time[new] = self.t[j]
        return new

    def finish(self, failure: NDArray | None = None) -> dict[str, NDArray]:
        """The metrics of :func:`mjtraction.studies.sweep.metrics_arrays`, plus exit_time [s].

        failure: per lane, '' or why it failed (those lanes are "failed", the other
        non-finite ones "diverged": they ran away)."""
        t, n = self.t, self.n_t
        fin = self.finite_x
        failed = np.zeros(len(fin), dtype=bool) if failure is None else failure != ""
        with np.errstate(invalid="ignore"):
            settle = np.where(self.last_out >= 0, t[np.minimum(self.last_out + 1, n - 1)], t[0])
            settle = np.where(self.last_out == n - 1, np.nan, settle)
            over = self.over.clip(min=0.0) / self.scale
            err = self.win_max / self.scale
            res = np.where(
                err <= self.spec.tol, "converged", np.where(err >= 1.0, "diverged", "undecided")
            )
            out = {
                "outcome": np.where(fin, res, np.where(failed, "failed", "diverged")),
                "settling_time": np.where(fin, settle, np.nan),
                "overshoot": np.where(fin, over, np.nan),
                "peak_slip": np.where(fin & self.finite_vs, self.peak_vs, np.nan),
                "peak_u": np.where(fin & self.finite_u, self.peak_u, np.nan),
                "final_error": np.where(fin, np.abs(self.x_last - self.x_r), np.nan),
            }
        d = self.decided
        if d.any():
            out["outcome"] = np.where(d, self.exit_outcome, out["outcome"])
            out["settling_time"] = np.where(d, self.exit_settle, out["settling_time"])
            for k in ("overshoot", "peak_slip", "peak_u", "final_error"):
                out[k] = np.where(d, np.nan, out[k])
        out["exit_time"] = self.exit_time
        out["reason"] = np.full(len(fin), "") if failure is None else failure
        return out


def _certificate_groups(certificates: Sequence | None) -> list:
    """[(certificate, lane indices)] for the lanes that have one."""
    if certificates is None:
        return []
    groups: dict = {}
    for i, c in enumerate(certificates):
        if c is not None:
            groups.setdefault(c, []).append(i)
    return [(c, np.array(idx)) for c, idx in groups.items()]


# Future |x − x_r| must stay below this fraction of tol·|x_r| (and of the settling band) for
# a converged exit: the bound is the continuous-time certificate's, the batched engine's
# trajectory deviates from it by its discretization error (< 2 % of the step against LSODA,
# tests/test_batch.py), so half the tolerance is a wide margin.
EXIT_MARGIN = 0.5


def decide(rec: MetricsRecorder, j: int, live: NDArray, x, v, v_s) -> NDArray:
    """Which ``live`` lanes have an outcome that the rest of the run cannot change.

    Diverged: sample j lies in the outcome window and |x − x_r| >= |x_r| there already; the
    window criterion's max can only grow, so the full run says "diverged". The exited lane's
    other metrics are NaN (as a runaway's).

    Converged: the lane has a certificate (:func:`mjtraction.analysis.convergence.certificate_for`:
    analytic engine, Coulomb or soft Coulomb friction, law (18) or (22), continuous law, no
    observer) that holds at the present state, and its bound on every future
    |x − x_r| (:func:`mjtraction.analysis.convergence.error_bound`) is below EXIT_MARGIN · min(tol,
    band) · |x_r|, and the window's max so far is within tol: then the full run's window
    criterion says "converged", the lane never leaves the settling band again (so its
    settling time is decided: the recorded one), and the run's remaining samples could
    only change overshoot, peaks and final error, which are NaN for an exited lane
    (final error is known only to be below the bound).
    """
    from mjtraction.analysis.convergence import error_bound

    new = np.zeros(len(rec.x_r), dtype=bool)
    with np.errstate(invalid="ignore"):
        if rec.in_window[j]:
            new |= live & rec.finite_x & (rec.win_max / rec.scale >= 1.0)
            rec.exit_outcome[new] = "diverged"
        limit = EXIT_MARGIN * min(rec.spec.tol, rec.spec.band) * rec.scale
        for cert, idx in rec._groups:
            sel = idx[live[idx] & ~new[idx] & rec.finite_x[idx]]
            if not len(sel):
                continue
            b = error_bound(cert, rec.x_r[sel], x[sel], v[sel], v_s[sel])
            ok = (b <= limit[sel]) & ~(rec.win_max[sel] / rec.scale[sel] > rec.spec.tol)
            lanes = sel[ok]
            new[lanes] = True
            rec.exit_outcome[lanes] = "converged"
            n = rec.n_t
            lo = rec.last_out[lanes]
            rec.exit_settle[lanes] = np.where(lo >= 0, rec.t[np.minimum(lo + 1, n - 1)], rec.t[0])
    return new


def exit_certificate(case):
    """The certificate early exit may use for ``case`` on the analytic engines, or None
    (:func:`~mjtraction.analysis.convergence.case_certificate`: the paper's loop, continuous law,
    the paper's road, ideal devices, a drive)."""
    from mjtraction.analysis.convergence import case_certificate

    return case_certificate(case, "analytic")


def check_outputs(metrics, trajectories) -> None:
    """Refuse an output request that is not a StreamSpec/None and a bool, or asks nothing."""
    if metrics is not None and not isinstance(metrics, StreamSpec):
        raise ValueError(f"metrics must be a StreamSpec or None, got {metrics!r}")
    if not isinstance(trajectories, bool):
        raise ValueError(f"trajectories must be True or False, got {trajectories!r}")
    if metrics is None and not trajectories:
        raise ValueError("trajectories=False needs metrics=StreamSpec(...): nothing to compute")


class Recorder:
    """The recorders one batched run asked for (trajectories, metrics, or both).

    Lanes are addressed globally (0..N-1); ``lanes`` (an index array, or None for all)
    says which global lanes the engine's present (possibly compacted) arrays hold.
    certify: the engine integrates the analytic model, so converged exits may use its
    convergence certificate (False: diverged exits only).
    """

    def __init__(
        self, cases, t, metrics: StreamSpec | None, trajectories: bool, certify: bool = True
    ) -> None:
        n = len(cases)
        self.n, self.n_t = n, len(t)
        self.traj = TrajectoryRecorder(n, len(t)) if trajectories else None
        certs = None
        if metrics is not None and metrics.early_exit and certify:
            certs = [exit_certificate(k) for k in cases]
        x_r = np.array([k.x_r for k in cases], dtype=float)
        self.metrics = None if metrics is None else MetricsRecorder(t, x_r, metrics, certs)
        self.nan_from = np.full(n, len(t))
        self.failure = np.full(n, "", dtype=object)  # why a lane failed ('' if it did not)

    @property
    def early_exit(self) -> bool:
        return self.metrics is not None and self.metrics.spec.early_exit

    def record(self, j, alive, x, v, v_s, u, f=None, v_s_hat=None, lanes=None) -> None:
        if self.traj is not None:
            vals = dict(x=x, v=v, v_s=v_s, u=u, f=f, v_s_hat=v_s_hat)
            if lanes is not None:
                vals = {k: _scatter(self.n, lanes, a) for k, a in vals.items()}
            self.traj.record(j, None, vals)
        if self.metrics is not None:
            if lanes is None:
                self.metrics.record(j, alive, x, v_s, np.broadcast_to(u, np.shape(x)))
            else:
                full_alive = np.zeros(self.n, dtype=bool)
                full_alive[lanes] = alive
                self.metrics.record(
                    j,
                    full_alive,
                    _scatter(self.n, lanes, x),
                    _scatter(self.n, lanes, v_s),
                    _scatter(self.n, lanes, u),
                )

    def exits(self, j, alive, x, v, v_s, lanes=None) -> NDArray:
        """Of the engine's present lanes, those that exit now (see :func:`decide`)."""
        m = self.metrics
        if m is None or not m.spec.early_exit:  # not self.early_exit
            return np.zeros(len(x), dtype=bool)
        if lanes is None:
            new = m.exits(j, alive, x, v, v_s)
        else:
            full_alive = np.zeros(self.n, dtype=bool)
            full_alive[lanes] = alive
            sc = lambda a: _scatter(self.n, lanes, a)  # noqa: E731
            new = m.exits(j, full_alive, sc(x), sc(v), sc(v_s))[lanes]
        if new.any():
            glob = np.flatnonzero(new) if lanes is None else lanes[new]
            self.nan_from[glob] = j + 1  # an exited lane's trajectory ends at its exit
        return new

    def fail(self, lanes, reasons) -> None:
        """Global ``lanes`` stopped on a NaN or inf, each for its reason (a str each): they
        are "failed", not "diverged" (the engine also gives them a runaway time)."""
        for i, why in zip(np.atleast_1d(lanes), reasons, strict=True):
            if not self.failure[int(i)]:  # the first reason stands
                self.failure[int(i)] = str(why)

    def finish(self, runaway_time: NDArray, runaway_index: NDArray) -> dict[str, Any]:
        """The SIGNALS ((N, n_t) arrays, or None each), "metrics" (or None), runaway_time,
        and "failure": per lane, '' or why it failed."""
        nan_from = np.minimum(self.nan_from, runaway_index)
        out: dict[str, Any] = {k: None for k in SIGNALS}
        if self.traj is not None:
            out.update(self.traj.finish(nan_from))
        if self.metrics is not None:  # a run that stopped early (all lanes done) saw no NaN
            self.metrics.finite_x &= runaway_index >= self.n_t
        failure = self.failure.astype(str)
        out["metrics"] = None if self.metrics is None else self.metrics.finish(failure)
        out["runaway_time"] = runaway_time
        out["failure"] = failure
        return out


def _scatter(n: int, lanes: NDArray, a):
    """A full (n,) array, NaN outside ``lanes``, from a's values on them (None stays None)."""
    if a is None:
        return None
    full = np.full(n, np.nan)
    full[lanes] = a
    return full
