"""The batched MuJoCo engine's closed loop compiled by numba, ``mj_step`` called per lane.

:func:`mjtraction.engines.cart_batch._simulate_group` steps N carts in a ``mujoco.batch``
Batch and does the closed loop's work between steps in NumPy, about twenty array
operations per physics step. With the contact-free injected cart a cart-step of MuJoCo is
about 1.5 µs, and one ``Batch.step()`` call per physics step alone (no control work at
all) reaches only about 76 % of ``mujoco.rollout``'s rate (scripts/bench_sweep.py's model,
N = 256, 2 threads), against about 100 % for ``Batch.step(nstep=T)``: the per-call cost,
not the physics. So the compiled loop owns the time loop, as rollout does: lane after lane
(lane-major), each lane's whole run in one numba function that calls MuJoCo's C
``mj_resetData``/``mj_forward``/``mj_step`` on one MjData per thread, the threads
(Python threads, the function releases the GIL) taking interleaved lanes.

Each step is the scalar step (:mod:`mjtraction.closedloop.step`, generated for the
structure by :mod:`mjtraction.closedloop.compile`) on one lane, in its order: the state read
(x, v, v_s = r ω − v), the runaway check (|x|, |v|, |v_s| < bound and MuJoCo's bad
warnings, before the step), at control steps the sample (sensors → law → saturation →
observer → actuator) and the clamp and hold, the traction (road, brake, resistance) into
qfrc_applied, ``mj_step``, the friction state's step, and the output sample (trajectory
buffers and/or the running metrics of :class:`~.recording.MetricsRecorder`, the diverged
early exit of :func:`~.recording.decide`); in a lane's last stick phase on the paper's
road the step is MuJoCo's own recurrence in place of ``mj_step`` (:mod:`.rolling`). The
kernels are the ones the per-case Python path and the NumPy path call:
tests/test_step.py checks bit-identity with the per-case Python path (stateful laws, a
road, sensors, actuator, brake, v0), tests/test_batch_compiled.py with the NumPy path
(friction × law × observer, trajectories and metrics, diverging lanes), and
tests/test_rolling.py the rolling tail against MuJoCo stepping throughout (to rounding).

One difference from the NumPy path: a MuJoCo *error* (``mju_error``, not a warning) in a
lane would end the process instead of making that lane a runaway (``Batch`` catches it per
simulation). The contact-free cart and the wheels' fixed contacts allocate the same memory
every step, so none is expected; bad states are MuJoCo warnings, which are runaways here
as there.

Lanes are independent (MuJoCo's results are bit-identical across threads and MjData
reuse: mj_resetData, the home pose, mj_forward, as Batch.reset + forward), so the order
does not change any number. Not covered (the NumPy path runs them): friction models not
defined by scalar kernels or with more than one state, laws with neither a law kernel nor
a step kernel, observers without kernels, the friction estimator.

The source of the loop is generated per structure (kernel arities, which pieces exist)
and compiled with numba's disk cache (:mod:`.codegen`, shared with the other compiled
loops): a later process loads it. Kernels without an importable module file
(``__main__``, a notebook, a closure) are compiled in-process only.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any

import mujoco
import numpy as np

from mjtraction.closedloop.compile import kernels, lane_rows, obstacle, step_source, structure
from mjtraction.engines import codegen, compiled, rolling

__all__ = ["run_lanes", "why_not"]

_lock = threading.Lock()
_loops: dict[tuple, Callable[..., Any]] = {}


mj_step = compiled._mj_step
mj_forward = compiled.void_md("mj_forward")
mj_resetData = compiled.void_md("mj_resetData")


def why_not(loop: Any) -> str | None:
    """Why the lanes of ``loop`` (a lane ClosedLoop) cannot run compiled (None: they can):
    :func:`mjtraction.closedloop.compile.obstacle`."""
    return obstacle(loop)


# The lane loop, appended to the generated step (mjtraction.closedloop.step): it owns the
# time loop, calls MuJoCo's C functions and the step's functions in the step's order.
_LOOP = """

from mjtraction.engines.cart_batch_compiled import mj_forward, mj_resetData, mj_step

ROLLS = not EXTENDED  # the rolling tail (mjtraction.engines.rolling): the paper's road only


@numba.njit(nogil=True)
def _npmax(a, b):
    # np.maximum: NaN if either is NaN
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@numba.njit(cache=CACHE, nogil=True)  # its cache holds the step's and the kernels' code
def run(lanes, m, d, qpos, qvel, ctrl, qfrc, qfrc_passive, qfrc_bias, warn, warn_ids, home,
        ints, flt, S0, P, K, bases, xs, ss, t, in_window, traj, keep_traj, met, fin,
        last_out, keep_met, runaway, runaway_index, exit_j, roll_i, fail, stop):
    ix, iv, iw, iact, ctrl_every, out_every = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    n_t, early, stride, roll_stride = ints[6], ints[7], ints[8], ints[9]
    r, bound, dt = flt[0], flt[1], flt[2]
    n_t1 = n_t - 1
    n_phys = n_t1 * out_every + 1
    S = np.empty(S0.shape[1])
    s_S = np.empty(S0.shape[1])
    for lane in lanes:
        p, k_ = P[lane], K[lane]
        band, sign, scale = p[BAND], p[SIGN], p[SCALE]
        inv_m, inv_j = p[ROLL_INV_M], p[ROLL_INV_J]  # where the rolling tail applies, else -1
        rolls = ROLLS and inv_m > 0.0
        mj_resetData(m, d)
        for q in range(qpos.shape[0]):
            qpos[q] = home[q]
        for q in range(qvel.shape[0]):
            qvel[q] = 0.0
        if p[V0] != 0.0:  # rolling at v0, no slip
            qvel[iv] = p[V0]
            qvel[iw] = p[V0] / r
        mj_forward(m, d)
        S[:] = S0[lane]
        free, tau = False, 0.0
        # the rolling tail: ff while the recurrence steps; s_*: the state where a try began
        ff, retry, i0 = False, 0, 0
        fx, fv, fw = 0.0, 0.0, 0.0
        s_free, s_tau, s_lo = free, tau, -1
        s_met = met[:, lane].copy()
        s_fin = fin[:, lane].copy()
        i = 0
        while i < n_phys:
            if i % 4096 == 0 and stop[0]:
                return
            if ff:
                x, v, om = fx, fv, fw
            else:
                x, v, om = qpos[ix], qvel[iv], qvel[iw]
            vs = r * om - v
            # the stop rule of recording.stop_codes: NaN/inf failed, past the bound ran away
            code = stop_code(x, v, vs, bound)
            if not ff and code == 0:
                for k in range(warn_ids.shape[0]):
                    if warn[warn_ids[k]] > 0:
                        code = 1
            if code:
                k = min(n_t1, -(-i // out_every))
                runaway[lane], runaway_index[lane] = t[k], k
                fin[0, lane] = False
                if code == 3:
                    fail[lane, 0], fail[lane, 1] = 3, i
                break
            if i % ctrl_every == 0:
                raw = sample(i * dt, x, v, vs, S, k_, p, bases[lane])
                if not math.isfinite(raw):  # before MuJoCo sees it: failed, law
                    k = min(n_t1, -(-i // out_every))
                    runaway[lane], runaway_index[lane] = t[k], k
                    fin[0, lane] = False
                    fail[lane, 0], fail[lane, 1] = 1, i
                    break
                tau, req = actuate(S, p)
                free = -p[UMAX] < raw < p[UMAX] and p[LO] < req < p[HI]
                ctrl[iact] = tau
            a, f_v, f_w = traction(x, v, om, r, S, k_, p, xs, ss, qfrc_passive[iv],
                                   qfrc_passive[iw], qfrc_bias[iv], qfrc_bias[iw])
            S[A] = a
            if not math.isfinite(a):  # failed, friction
                k = min(n_t1, -(-i // out_every))
                runaway[lane], runaway_index[lane] = t[k], k
                fin[0, lane] = False
                fail[lane, 0], fail[lane, 1] = 2, i
                break
            if ff:
                # Coulomb stick, the law free
                h = (S[HOLD] + p[DK] * vs if STICK else S[HOLD]) + p[STICK_RATE] * vs
                if not (free and abs(vs) < p[STICK_EPS]
                        and abs(h) < p[STICK_LEVEL] * (1.0 - 1e-9)):
                    ff, retry, i = False, i, i0  # MuJoCo's state is where the try began
                    S[:] = s_S
                    free, tau = s_free, s_tau
                    ctrl[iact] = tau
                    last_out[lane] = s_lo
                    met[:, lane] = s_met
                    fin[:, lane] = s_fin
                    continue
                f = p[MASS] * a
                fv = fv + f * inv_m * dt
                fw = fw + (-r * f + tau) * inv_j * dt
                fx = fx + fv * dt
            else:
                qfrc[iv] = f_v
                qfrc[iw] = f_w
                mj_step(m, d)
            advance(vs, S, k_, dt)
            if i % out_every == 0:
                j = i // out_every
                u, vh = S[U], S[VH]
                if keep_traj:
                    traj[0, lane, j], traj[1, lane, j], traj[2, lane, j] = x, v, vs
                    traj[3, lane, j], traj[4, lane, j], traj[5, lane, j] = u, a, vh
                if keep_met:
                    err = x - p[XR]
                    aerr = abs(err)
                    if not (aerr <= band):
                        last_out[lane] = j
                    met[0, lane] = _npmax(met[0, lane], sign * err)
                    avs, au = abs(vs), abs(u)
                    met[1, lane] = _npmax(met[1, lane], avs)
                    met[2, lane] = _npmax(met[2, lane], au)
                    if in_window[j]:
                        met[3, lane] = _npmax(met[3, lane], aerr)
                    if not math.isfinite(x):
                        fin[0, lane] = False
                    if not math.isfinite(avs):
                        fin[1, lane] = False
                    if not math.isfinite(au):
                        fin[2, lane] = False
                    met[4, lane] = x
                    if early and j % stride == 0 and j != n_t1 and in_window[j]:
                        if fin[0, lane] and met[3, lane] / scale >= 1.0:
                            exit_j[lane] = j
                            break
                if (rolls and not ff and j % roll_stride == 0 and j != n_t1 and i >= retry
                        and free and abs(r * qvel[iw] - qvel[iv]) < p[STICK_EPS]):
                    ff, i0 = True, i + 1
                    fx, fv, fw = qpos[ix], qvel[iv], qvel[iw]
                    s_S[:] = S
                    s_free, s_tau, s_lo = free, tau, last_out[lane]
                    s_met[:] = met[:, lane]
                    s_fin[:] = fin[:, lane]
            i += 1
        if ff and exit_j[lane] < 0:
            roll_i[lane] = i0
"""


def _loop_for(loop: Any) -> Callable:
    """The compiled loop of ``loop``'s structure (built once per process, then cached):
    the scalar step (mjtraction.closedloop.step) for it, with the lane loop appended."""
    s = structure(loop)
    with _lock:
        fn = _loops.get(s)
        if fn is None:
            compiled._load()
            src = step_source(s) + _LOOP
            fn = _loops[s] = codegen.load("batchstep", src, kernels(s)).run
    return fn


def run_lanes(
    carts: list,
    which: np.ndarray,
    loop: Any,
    rec: Any,
    t: np.ndarray,
    *,
    bound: float,
    nthread: int,
    warn_ids: list[int],
    rolling_tail: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run every lane of a batched MuJoCo group compiled; fill the recorder ``rec``.

    carts: the template carts (:func:`~.cart_batch._templates`), ``which`` each lane's;
    loop: the lanes' ClosedLoop (lane models, the engine's c); rec: the run's
    :class:`~.recording.Recorder` (its buffers and running metrics are written in place,
    exits marked as :meth:`~.recording.Recorder.exits` would); bound: the runaway bound;
    warn_ids: the mjtWarning numbers that make a lane a runaway; rolling_tail: run a lane's
    last stick phase with the step recurrence where :func:`.rolling.eligible` (see there).
    Returns (runaway_time [s], runaway_index, rolling_from [s]) per lane (NaN / n_t / NaN:
    none); a lane whose command, traction or state went NaN or inf is also given its reason
    (:meth:`~.recording.Recorder.fail`: it failed, the others with a runaway time ran away).
    """
    from mjtraction.closedloop import step as st

    ref = carts[0]
    n, t = len(which), np.asarray(t, dtype=float)
    n_t = len(t)
    fn = _loop_for(loop)
    fr, ctrl = loop.friction, loop.controller

    def per_lane(get: Callable[[Any], float]) -> np.ndarray:
        return np.array([get(c) for c in carts], dtype=float)[which]

    plant = dict(
        mass=per_lane(lambda c: c.mass),
        tq=per_lane(lambda c: c.torque_per_u),
        c=per_lane(lambda c: c.c),
        lo=per_lane(lambda c: c._ctrl_lo),
        hi=per_lane(lambda c: c._ctrl_hi),
        inertia=per_lane(lambda c: c.inertia),
        r=np.full(n, ref.r),
    )
    rows = lane_rows(loop, plant, n)
    P = rows["P"]
    inv = [rolling.eligible(c, loop) if rolling_tail else None for c in carts]
    P[:, st.ROLL_INV_M] = np.array([-1.0 if q is None else q[0] for q in inv])[which]
    P[:, st.ROLL_INV_J] = np.array([-1.0 if q is None else q[1] for q in inv])[which]
    if rolling.sticks_like_coulomb(fr):  # the tail's stick test, by the fields' names
        P[:, st.STICK_LEVEL] = np.asarray(fr.level) * np.asarray(fr.stiction)
        P[:, st.STICK_EPS] = fr.eps
        P[:, st.STICK_RATE] = fr.stick_rate
    m = rec.metrics
    if m is not None:
        P[:, st.BAND], P[:, st.SIGN], P[:, st.SCALE] = m.band_abs, m.sign, m.scale
    if rec.traj is not None:
        # lane-major (each lane's samples contiguous: this loop runs lane by lane); the
        # recorder's time-major (n_t, N) buffers are transposed views of it
        traj = np.empty((6, n, n_t))
        rec.traj.buf = {k: traj[i].T for i, k in enumerate(rec.traj.buf)}
    else:
        traj = np.empty((6, 1, 1))
    met = np.empty((5, n))
    met[0], met[1], met[2], met[3], met[4] = -np.inf, 0.0, 0.0, -np.inf, np.nan
    fin = np.ones((3, n), dtype=bool)
    last_out = m.last_out if m is not None else np.full(n, -1)
    in_window = m.in_window if m is not None else np.zeros(n_t, dtype=bool)
    early = m is not None and m.spec.early_exit
    stride = m.check_stride if m is not None else 1
    ints = np.array(
        [ref._ix, ref._iv, ref._iw, ref._act, ref.control_every, ref.output_every, n_t,
         int(early), stride, max(1, round(1.0 / float(t[1] - t[0])))],
        dtype=np.int64,
    )  # fmt: skip
    flt = np.array([ref.r, float(bound), ref.model.opt.timestep])
    runaway, runaway_index = np.full(n, np.nan), np.full(n, n_t, dtype=np.int64)
    exit_j = np.full(n, -1, dtype=np.int64)
    roll_i = np.full(n, -1, dtype=np.int64)
    # per lane: what went NaN or inf (1 law, 2 friction, 3 state: names below), at which step
    fail = np.zeros((n, 2), dtype=np.int64)
    wids = np.array(warn_ids, dtype=np.int64)
    nthread = max(1, min(int(nthread), n))

    def work(th: int) -> None:
        # POSIX may hand a process-directed signal (Ctrl-C, SIGTERM) to any thread that
        # does not block it; blocked here, it goes to the main thread, which runs Python's
        # handler at its next 0.1 s wake-up (below).
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        for g, cart in enumerate(carts):
            lanes = np.flatnonzero(which == g)[th::nthread]
            if not len(lanes):
                continue
            d = mujoco.MjData(cart.model)
            fn(
                lanes, cart.model._address, d._address, d.qpos, d.qvel, d.ctrl,
                d.qfrc_applied, d.qfrc_passive, d.qfrc_bias, d.warning.number, wids,
                np.array(cart.home), ints, flt, rows["S0"], P, rows["K"], rows["bases"],
                rows["xs"], rows["ss"], t, in_window, traj, rec.traj is not None, met,
                fin, last_out, m is not None, runaway, runaway_index, exit_j, roll_i, fail,
                stop,
            )  # fmt: skip

    # The caller waits on the threads, not in the compiled code, and wakes every 0.1 s, so
    # Ctrl-C (or any error) reaches it at once; ``stop`` then ends every lane's loop within
    # 4096 steps.
    stop = np.zeros(1, dtype=np.int64)
    with ThreadPoolExecutor(max_workers=nthread) as pool:
        try:
            futures = [pool.submit(work, th) for th in range(nthread)]
            while wait(futures, timeout=0.1).not_done:
                pass
            for f in futures:
                f.result()
        except BaseException:
            stop[0] = 1
            raise
    if m is not None:
        m.over, m.peak_vs, m.peak_u, m.win_max, m.x_last = met
        m.finite_x, m.finite_vs, m.finite_u = fin
        ex = exit_j >= 0
        if ex.any():
            m.decided |= ex
            m.exit_time[ex] = t[exit_j[ex]]
            m.exit_outcome[ex] = "diverged"
            rec.nan_from[ex] = exit_j[ex] + 1
    rolling_from = np.where(roll_i >= 0, roll_i * float(flt[2]), np.nan)
    names = {
        1: f"control law {ctrl.name or type(ctrl).__name__} returned a NaN or inf",
        2: f"friction model {fr.name or type(fr).__name__} returned a NaN or inf",
        3: "the state is not finite",
    }
    failed = np.flatnonzero(fail[:, 0] > 0)
    rec.fail(failed, [
        f"{names[int(fail[i, 0])]} at t = {fail[i, 1] * float(flt[2]):.6g} s" for i in failed
    ])  # fmt: skip
    return runaway, runaway_index, rolling_from
