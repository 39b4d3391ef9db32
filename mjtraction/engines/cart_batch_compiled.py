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

Each step is the NumPy path's step, statement for statement, on one lane: the state read
(x, v, v_s = r ω − v), the runaway check (|x|, |v|, |v_s| < bound and MuJoCo's bad
warnings, before the step), the law (its kernel) and the observer (eqs. 24-25, the
observer friction's kernel) at control steps, τ = clip(τ_u u, lo, hi), hold = τ/τ_u/c, the
traction a = force(v_s, z, v, hold + Δk·v_s) (the stick correction), qfrc_applied = (+m a,
−r m a), ``mj_step``, the friction state's step, and the output sample (trajectory buffers
and/or the running metrics of :class:`~.recording.MetricsRecorder`, the diverged early
exit of :func:`~.recording.decide`); in a lane's last stick phase the step is MuJoCo's
own recurrence in place of ``mj_step`` (:mod:`.rolling`). The kernels are the ones the
NumPy path's ufuncs are compiled from, so the numbers are the same floating-point
operations; tests/test_batch_compiled.py checks bit-identity with the NumPy path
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
defined by scalar kernels or with more than one state, laws without a kernel (user laws,
stateful laws), observers without kernels, sensors/actuators/estimators.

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

from mjtraction.engines import codegen, compiled, rolling
from mjtraction.engines.compiled import kernel_obstacle

__all__ = ["run_lanes", "why_not"]

_lock = threading.Lock()
_loops: dict[tuple, Callable[..., Any]] = {}


mj_step = compiled._mj_step
mj_forward = compiled.void_md("mj_forward")
mj_resetData = compiled.void_md("mj_resetData")


def why_not(loop: Any) -> str | None:
    """Why the lanes of ``loop`` (a lane ClosedLoop) cannot run compiled (None: they can):
    the per-case compiled loop's reasons (:func:`.compiled.kernel_obstacle`)."""
    return kernel_obstacle(loop)


# The loop's source; {F}, {A}, {L}, {O}: the kernels' parameter lists (lane rows).
_TEMPLATE = """
import math
import numba
from mjtraction.engines.cart_batch_compiled import mj_forward, mj_resetData, mj_step

_force = numba.njit(_force_py)
_advance = numba.njit(_advance_py)
_law = numba.njit(_law_py)
_obs = numba.njit(_obs_py)
HAS_ADV, HAS_OBS, HAS_DK, USES_SLIP = {has_adv}, {has_obs}, {has_dk}, {uses_slip}


@numba.njit(nogil=True)
def _npmax(a, b):
    # np.maximum: NaN if either is NaN
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@numba.njit(cache=CACHE, nogil=True)  # its cache holds _npmax's and the kernels' code
def run(lanes, m, d, qpos, qvel, ctrl, qfrc, warn, warn_ids, home, ints, flt, lane_c,
        fp, lp, op, z0, w0, t, in_window, traj, keep_traj, met, fin, last_out, keep_met,
        runaway, runaway_index, exit_j, roll_i, fail, stop):
    ix, iv, iw, iact, ctrl_every, out_every = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]
    n_t, early, stride, roll_stride = ints[6], ints[7], ints[8], ints[9]
    r, bound, dt, nan = flt[0], flt[1], flt[2], math.nan
    n_t1 = n_t - 1
    n_phys = n_t1 * out_every + 1
    for lane in lanes:
        p = lane_c[lane]
        mass, tq, c, lo, hi, dk, x_r, u_max = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
        K1, K2, oc, o_dk, o_dt, band, sign, scale = (
            p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15]
        )
        inv_m, inv_j = p[16], p[17]  # 1/m, 1/J where the rolling tail applies, else -1
        rolls = inv_m > 0.0
        mj_resetData(m, d)
        for q in range(qpos.shape[0]):
            qpos[q] = home[q]
        for q in range(qvel.shape[0]):
            qvel[q] = 0.0
        mj_forward(m, d)
        z, w = z0[lane], w0[lane]
        u, hold, vh, a, free, tau = 0.0, 0.0, nan, 0.0, False, 0.0
        # the rolling tail (mjtraction.engines.rolling): ff while the recurrence steps
        ff, retry, i0 = False, 0, 0
        fx, fv, fw = 0.0, 0.0, 0.0
        s_z, s_w, s_u, s_hold, s_vh, s_a, s_free, s_tau, s_lo = z, w, u, hold, vh, a, free, tau, -1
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
            nonfinite = not (math.isfinite(x) and math.isfinite(v) and math.isfinite(vs))
            bad = nonfinite or not (abs(x) < bound and abs(v) < bound and abs(vs) < bound)
            if not ff:
                for k in range(warn_ids.shape[0]):
                    if warn[warn_ids[k]] > 0:
                        bad = True
            if bad:
                k = min(n_t1, -(-i // out_every))
                runaway[lane], runaway_index[lane] = t[k], k
                fin[0, lane] = False
                if nonfinite:
                    fail[lane, 0], fail[lane, 1] = 3, i
                break
            if i % ctrl_every == 0:
                if HAS_OBS:
                    vh = K1 * x + K2 * v + w
                    u = _law({L}, x_r, x, v, vh)
                else:
                    u = _law({L}, x_r, x, v, vs if USES_SLIP else 0.0)
                if not math.isfinite(u):  # before MuJoCo sees it: failed, law
                    k = min(n_t1, -(-i // out_every))
                    runaway[lane], runaway_index[lane] = t[k], k
                    fin[0, lane] = False
                    fail[lane, 0], fail[lane, 1] = 1, i
                    break
                free = -u_max < u < u_max
                u = -u_max if u < -u_max else (u_max if u > u_max else u)
                if HAS_OBS:
                    a_hat = _obs({O}, vh, 0.0, v, u / oc + o_dk * vh)
                    w = w + o_dt * (-(oc + K2) * a_hat - K1 * v + u)
                req = tq * u
                free = free and lo < req < hi
                tau = lo if req < lo else (hi if req > hi else req)
                hold = tau / tq / c
                ctrl[iact] = tau
            a = _force({F}, vs, z, v, hold + dk * vs if HAS_DK else hold)
            if not math.isfinite(a):  # failed, friction
                k = min(n_t1, -(-i // out_every))
                runaway[lane], runaway_index[lane] = t[k], k
                fin[0, lane] = False
                fail[lane, 0], fail[lane, 1] = 2, i
                break
            f = mass * a
            if ff:
                # Coulomb stick (fp: level, stiction, eps, stick_rate), the law free
                h = (hold + dk * vs if HAS_DK else hold) + fp[lane, 3] * vs
                if not (free and abs(vs) < fp[lane, 2]
                        and abs(h) < fp[lane, 0] * fp[lane, 1] * (1.0 - 1e-9)):
                    ff, retry, i = False, i, i0  # MuJoCo's state is where the try began
                    z, w, u, hold, vh, a, free = s_z, s_w, s_u, s_hold, s_vh, s_a, s_free
                    tau = s_tau
                    ctrl[iact] = tau
                    last_out[lane] = s_lo
                    met[:, lane] = s_met
                    fin[:, lane] = s_fin
                    continue
                fv = fv + f * inv_m * dt
                fw = fw + (-r * f + tau) * inv_j * dt
                fx = fx + fv * dt
            else:
                qfrc[iv] = f
                qfrc[iw] = -r * f
                mj_step(m, d)
            if HAS_ADV:
                z = _advance({A}, vs, z, dt)
            if i % out_every == 0:
                j = i // out_every
                if keep_traj:
                    traj[0, lane, j], traj[1, lane, j], traj[2, lane, j] = x, v, vs
                    traj[3, lane, j], traj[4, lane, j], traj[5, lane, j] = u, a, vh
                if keep_met:
                    err = x - x_r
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
                        and free and abs(r * qvel[iw] - qvel[iv]) < fp[lane, 2]):
                    ff, i0 = True, i + 1
                    fx, fv, fw = qpos[ix], qvel[iv], qvel[iw]
                    s_z, s_w, s_u, s_hold, s_vh, s_a, s_free = z, w, u, hold, vh, a, free
                    s_tau, s_lo = tau, last_out[lane]
                    s_met[:] = met[:, lane]
                    s_fin[:] = fin[:, lane]
            i += 1
        if ff and exit_j[lane] < 0:
            roll_i[lane] = i0
"""


def _params(p: tuple, n: int) -> np.ndarray:
    """Kernel parameters (floats or (N,) arrays) as an (N, max(1, P)) float array."""
    cols = [np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in p] or [np.zeros(n)]
    return np.ascontiguousarray(np.stack(cols, axis=1))


def _args(name: str, k: int) -> str:
    return ", ".join(f"{name}[lane, {i}]" for i in range(k)) if k else ""


def _build(force, advance, law, obs, n_f, n_a, n_l, n_o, has_dk, uses_slip) -> Callable:
    """Generate the loop of one structure and compile or load it (:mod:`.codegen`)."""
    src = _TEMPLATE.format(
        F=_args("fp", n_f),
        A=_args("fp", n_a),
        L=_args("lp", n_l),
        O=_args("op", n_o),
        has_adv=advance is not None,
        has_obs=obs is not None,
        has_dk=has_dk,
        uses_slip=uses_slip,
    )
    # kernels with no parameters would leave a leading ", ": none of the built-ins has none
    src = src.replace("(, ", "(")
    kernels = dict(
        _force_py=force,
        _advance_py=advance if advance is not None else _no_advance,
        _law_py=law,
        _obs_py=obs if obs is not None else _no_force,
    )
    return codegen.load("batchloop", src, kernels).run


def _no_advance(v_s, z, dt):
    return z


def _no_force(v_s, z, v, hold):
    return 0.0


def _loop_for(loop: Any) -> Callable:
    """The compiled loop of ``loop``'s structure (built once per process, then cached)."""
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    law, law_p = ctrl.kernel()
    o_fk = None if obs is None else obs.kernel()[3]
    o_np = 0 if obs is None else len(obs.kernel()[4])
    has_dk = not (np.ndim(loop.dk) == 0 and loop.dk == 0.0)
    adv = fr.advance_kernel.py if fr.n_states else None
    n_f = len(fr.params())
    k = (fr.force_kernel.py, adv, law, o_fk, n_f, len(law_p), o_np, has_dk, ctrl.uses_slip)
    with _lock:
        fn = _loops.get(k)
        if fn is None:
            compiled._load()
            fn = _loops[k] = _build(
                fr.force_kernel.py, adv, law, o_fk, n_f, n_f, len(law_p), o_np, has_dk,
                ctrl.uses_slip,
            )  # fmt: skip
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
    ref = carts[0]
    n, t = len(which), np.asarray(t, dtype=float)
    n_t = len(t)
    fn = _loop_for(loop)
    fr, ctrl, obs = loop.friction, loop.controller, loop.observer
    lane_c = np.zeros((n, 18))
    lane_c[:, 0] = np.array([c.mass for c in carts])[which]
    lane_c[:, 1] = np.array([c.torque_per_u for c in carts])[which]
    lane_c[:, 2] = np.array([c.c for c in carts])[which]
    lane_c[:, 3] = np.array([c._ctrl_lo for c in carts])[which]
    lane_c[:, 4] = np.array([c._ctrl_hi for c in carts])[which]
    lane_c[:, 5] = loop.dk
    lane_c[:, 6] = loop.x_r
    lane_c[:, 7] = np.inf if ctrl.u_max is None else ctrl.u_max
    inv = [rolling.eligible(c, loop) if rolling_tail else None for c in carts]
    lane_c[:, 16] = np.array([-1.0 if q is None else q[0] for q in inv])[which]
    lane_c[:, 17] = np.array([-1.0 if q is None else q[1] for q in inv])[which]
    if obs is not None:
        K1, K2, oc, _, _ = obs.kernel()
        lane_c[:, 8], lane_c[:, 9], lane_c[:, 10] = K1, K2, oc
        lane_c[:, 11] = obs._dk(loop.sample_dt)
        lane_c[:, 12] = loop.sample_dt
        op = _params(obs.kernel()[4], n)
    else:
        op = np.zeros((n, 1))
    m = rec.metrics
    if m is not None:
        lane_c[:, 13], lane_c[:, 14], lane_c[:, 15] = m.band_abs, m.sign, m.scale
    fp, lp = _params(fr.params(), n), _params(ctrl.kernel()[1], n)
    z0 = np.ascontiguousarray(loop.z0(n)[:, 0]) if fr.n_states else np.zeros(n)
    w0 = np.broadcast_to(np.asarray(loop.w0(np.zeros(n)), dtype=float), (n,)).copy()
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
                d.qfrc_applied, d.warning.number, wids, np.array(cart.home), ints, flt,
                lane_c, fp, lp, op, z0, w0, t, in_window, traj, rec.traj is not None, met,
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
