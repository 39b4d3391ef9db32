"""Sweep benchmarks: every ratio is measured in this one run, on this machine.

1. Batched analytic engine vs a loop of per-case solve_ivp (LSODA) on the same cases of
   law (18) (default 1,000: 40 steps × 25 G2, 30 s each); also sweep() on a process pool.
2. Batched MuJoCo vs the single-cart Python step loop (passive callback), per simulated
   step, and vs mujoco.rollout's open-loop rate on the same model and number of carts;
   the batch's compiled loop (the default) and its NumPy loop (``compiled=False``); and
   the bare physics, ``Batch.step(nstep=T)`` without control or output (rollout also
   writes every step's full state, so a closed loop that keeps less can pass its rate).
3. The map of law (18) over (step command × G2): 64 × 64 on the analytic engine; on MuJoCo
   16 × 16 by default (``--full``: 64 × 64, about 20 minutes on 2 cores), with the two
   engines' critical-step boundaries compared on the same grid.
4. The MuJoCo map with the rolling tail (``engines.rolling``, the default) and with MuJoCo
   stepping every lane's whole run, interleaved: min/median, the outcomes' agreement and
   the largest relative metric difference.
5. What the checks before any work cost: the short probe runs of the grid's values
   (``mjtraction.studies.sweep.chunks.check_cases``) on the 64 × 64 map grid, each engine.
6. Memory of one sweep chunk on MuJoCo (256 cases × 60 s, 1 ms output): peak RSS of a
   fresh subprocess running ``run_chunk`` (metrics streamed, the sweep's path) and the
   same chunk with full trajectories kept; each minus that process's own RSS after its
   imports and before the run (the interpreter baseline).
7. A fresh process's time to its first result with the compiled loops' disk cache cold
   and warm (mjtraction.engines.codegen), each engine, in interleaved subprocesses
   (``--only startup``; ``--startup-against TREE`` times another checkout alike).

    PYTHONPATH=. python scripts/bench_sweep.py [--full] [--only startup ...] [--json results.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

from mjtraction import Case, simulate
from mjtraction.analysis.describing import outcome_arrays
from mjtraction.engines.analytic_batch import simulate_batch
from mjtraction.errors import SimulationError
from mjtraction.files.atomic import write_text
from mjtraction.studies.sweep import SWEEP_ENGINES, Grid, compare_boundaries, pd_step_map, sweep
from mjtraction.studies.sweep.chunks import check_cases


def _clock(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def bench_analytic(n_steps: int, n_g2: int, duration: float, reps: int = 3) -> dict:
    """Per-case LSODA loop (once: minutes) vs the batched engine, compiled (default) and
    NumPy, at 2.5 ms (the default step) and 10 ms, interleaved ``reps`` times each (min and
    median), each with its outcome agreement with the loop; the compile (first call of the
    structure in this process) is timed apart."""
    base = Case.from_specs(friction="coulomb", controller="pd", duration=duration)
    grid = Grid.of(
        {"controller.G2": np.linspace(0.5, 4.0, n_g2), "x_r": np.linspace(0.5, 8.0, n_steps)}
    )
    cases = grid.cases(base)

    def loop():
        xs = np.full((len(cases), len(base.t)), np.nan)
        for i, c in enumerate(cases):
            try:
                xs[i] = simulate(c).x
            except SimulationError:
                pass  # runaway: NaN row, "diverged"
        return xs

    _, t_compile = _clock(lambda: simulate_batch(cases[:2], compiled=True))
    x_ref, t_loop = _clock(loop)
    x_r = np.array([c.x_r for c in cases])
    o_ref = outcome_arrays(base.t, x_ref, x_r)
    runs = {
        "compiled_2.5ms": dict(compiled=True, max_step=0.0025),
        "numpy_2.5ms": dict(compiled=False, max_step=0.0025),
        "compiled_10ms": dict(compiled=True, max_step=0.01),
        "numpy_10ms": dict(compiled=False, max_step=0.01),
    }
    times: dict = {k: [] for k in runs}
    last: dict = {}
    for _ in range(reps):  # interleaved: A, B, C, D, A, B, ...
        for k, opts in runs.items():
            last[k], dt_k = _clock(lambda o=opts: simulate_batch(cases, **o))
            times[k].append(dt_k)
    _, t_pool = _clock(lambda: sweep(base, grid, progress=False))
    out = {
        "cases": len(cases),
        "duration_s": duration,
        "reps_interleaved": reps,
        "per_case_loop_s": t_loop,
        "compile_s (first call, excluded)": t_compile,
        "sweep_process_pool_s": t_pool,
        "speedup_sweep_pool": t_loop / t_pool,
    }
    for k, ts in times.items():
        out[f"{k}_s_min"] = min(ts)
        out[f"{k}_s_median"] = float(np.median(ts))
        out[f"{k}_speedup_min_time"] = t_loop / min(ts)
        out[f"{k}_speedup_median_time"] = t_loop / float(np.median(ts))
        o_k = outcome_arrays(base.t, last[k].x, x_r)
        out[f"{k}_outcome_mismatches"] = int((o_k != o_ref).sum())
    return out


def bench_mujoco_step(n_carts: int, n_steps: int, dt: float, reps: int = 3) -> dict:
    """Per simulated step: single cart (callback), batched carts, and rollout replaying them.

    The rollout is given, open loop, exactly the controls and injected forces the batched
    closed loop applied (ctrl and qfrc_applied per step), so it retraces the same
    trajectories; its rate is the engine's own limit for this model and number of carts.
    Threads: the CPUs this process may run on (``os.sched_getaffinity``), for both. The
    batch (metrics only, the sweep's path; and with trajectories) and the rollout run
    interleaved, ``reps`` times each; min and median of each are reported, and the outcome
    agreement of the replay with the batch next to the rates. A batch rate above the
    rollout's is not a result (the batch does the rollout's work and more): it is flagged.
    """
    import mujoco
    from mujoco import rollout

    from mjtraction.engines import simulate_batch as run_batch
    from mjtraction.engines.cart import Cart
    from mjtraction.engines.recording import StreamSpec

    duration = n_steps * dt
    base = Case.from_specs(friction="coulomb", controller="pd", duration=duration, output_dt=dt)
    cases = [base.replace(x_r=x) for x in np.linspace(0.5, 2.5, n_carts)]
    nthread = len(os.sched_getaffinity(0))
    sim = Cart(cases[0], physics_dt=dt)
    _, t_single = _clock(sim.run)
    n_single = len(base.t)
    # mj_step against mj_step: the rolling tail (section 4's bench) would skip MuJoCo's
    # steps in these converging lanes' stick phases and pass rollout's rate by not stepping
    opts = dict(nthread=nthread, physics_dt=dt, rolling_tail=False)
    res = run_batch(cases, "mujoco", **opts)  # the replay's inputs (untimed)
    n_batch = len(base.t) * n_carts

    model = sim.model
    sim.reset()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, sim.data, state0, spec)
    cspec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
    control = np.zeros((n_carts, len(base.t), model.nu + model.nv))
    force = sim.mass * np.nan_to_num(res.f)
    control[:, :, sim._act] = sim.torque_per_u * np.nan_to_num(res.u)
    control[:, :, model.nu + sim._iv] = force
    control[:, :, model.nu + sim._iw] = -sim.r * force
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    init = np.tile(state0, (n_carts, 1))

    def roll():
        return rollout.rollout(model, datas, init, control, control_spec=int(cspec))

    from mujoco import batch as mjbatch

    bare = mjbatch.Batch(model, n_carts, nthread)

    def physics_only():  # the bare physics: no control, no output, one call of nstep steps
        bare.reset()
        bare.step(nstep=len(base.t))

    runs = {
        "batched_metrics": lambda: run_batch(
            cases, "mujoco", metrics=StreamSpec(), trajectories=False, **opts
        ),
        "batched_trajectories": lambda: run_batch(cases, "mujoco", **opts),
        "batched_metrics_numpy_loop": lambda: run_batch(
            cases, "mujoco", metrics=StreamSpec(), trajectories=False, compiled=False, **opts
        ),
        "rollout": roll,
        "physics_only_batch_nstep": physics_only,
    }
    times: dict = {k: [] for k in runs}
    last: dict = {}
    for _ in range(reps):  # interleaved: A, B, C, A, B, C, ...
        for k, fn in runs.items():
            last[k], dt_k = _clock(fn)
            times[k].append(dt_k)
    states = last["rollout"][0]
    # the state after step k is the batch's sample k + 1; sample 0 is the common start
    x_roll = np.concatenate([res.x[:, :1], states[:, :-1, 1 + sim._ix]], axis=1)
    x_r = np.array([c.x_r for c in cases])
    o_batch = last["batched_metrics"].metrics["outcome"]
    o_roll = outcome_arrays(base.t, x_roll, x_r)
    us = lambda t, n: 1e6 * t / n  # noqa: E731
    out = {
        "carts": n_carts,
        "steps": len(base.t),
        "dt_s": dt,
        "threads (sched_getaffinity)": nthread,
        "reps_interleaved": reps,
        "single_cart_us_per_step": us(t_single, n_single),
        "rollout_replay_max_dx_m": float(np.nanmax(np.abs(x_roll[:, 1:] - res.x[:, 1:]))),
        "outcome_agreement_batch_vs_replay": f"{int((o_batch == o_roll).sum())}/{n_carts}",
        "outcome_agreement_compiled_vs_numpy_loop": (
            f"{int((o_batch == last['batched_metrics_numpy_loop'].metrics['outcome']).sum())}"
            f"/{n_carts}"
        ),
    }
    roll_min, roll_med = min(times["rollout"]), float(np.median(times["rollout"]))
    bare_min = min(times["physics_only_batch_nstep"])
    bare_med = float(np.median(times["physics_only_batch_nstep"]))
    for k, ts in times.items():
        out[f"{k}_us_per_cart_step_min"] = us(min(ts), n_batch)
        out[f"{k}_us_per_cart_step_median"] = us(float(np.median(ts)), n_batch)
        if k.startswith("batched"):
            out[f"{k}_fraction_of_physics_only_rate_min"] = bare_min / min(ts)
            out[f"{k}_fraction_of_physics_only_rate_median"] = bare_med / float(np.median(ts))
        if k != "rollout":
            fmin, fmed = roll_min / min(ts), roll_med / float(np.median(ts))
            out[f"{k}_fraction_of_rollout_rate_min"] = fmin
            out[f"{k}_fraction_of_rollout_rate_median"] = fmed
            if k.startswith("batched") and max(fmin, fmed) > 1.0:
                out[f"{k}_WARNING"] = (
                    "faster than rollout (which also writes every step's full state): the "
                    "rate is at rollout's, the excess is not a result"
                )
    best = min(times["batched_metrics"])
    out["speedup_batched_vs_single"] = (t_single / n_single) / (best / n_batch)
    return out


def bench_maps(n_analytic: int, n_mujoco: int, duration: float) -> dict:
    steps = np.linspace(0.5, 8.0, n_analytic)
    g2 = np.linspace(0.5, 4.0, n_analytic)
    _, t_a = _clock(
        lambda: pd_step_map("analytic", steps=steps, G2=g2, duration=duration, progress=False)
    )
    steps_m = np.linspace(0.5, 8.0, n_mujoco)
    g2_m = np.linspace(0.5, 4.0, n_mujoco)
    ds_m, t_m = _clock(
        lambda: pd_step_map("mujoco", steps=steps_m, G2=g2_m, duration=duration, progress=True)
    )
    ds_a2 = pd_step_map("analytic", steps=steps_m, G2=g2_m, duration=duration, progress=False)
    cmp = compare_boundaries(ds_a2, ds_m)
    return {
        "analytic_map": f"{n_analytic}x{n_analytic}",
        "analytic_map_s": t_a,
        "mujoco_map": f"{n_mujoco}x{n_mujoco}",
        "mujoco_map_s": t_m,
        "mujoco_64x64_estimate_s": t_m * (64 * 64) / (n_mujoco * n_mujoco),
        "duration_s": duration,
        "boundary_brackets_overlap": f"{int(cmp['overlap'].sum())}/{cmp.sizes['controller.G2']}",
        "boundary_max_abs_difference_m": float(np.nanmax(np.abs(cmp["difference"].values))),
        "grid_step_m": float(steps_m[1] - steps_m[0]),
    }


def bench_rolling(side: int, duration: float, reps: int = 3) -> dict:
    """The MuJoCo map with and without the rolling tail (engines.rolling), interleaved."""
    steps, g2 = np.linspace(0.5, 8.0, side), np.linspace(0.5, 4.0, side)

    def one(roll: bool):
        return pd_step_map(
            "mujoco", steps=steps, G2=g2, duration=duration, progress=False, rolling_tail=roll
        )

    one(True)  # compile (or load) first
    times: dict[bool, list] = {True: [], False: []}
    for _ in range(reps):
        for roll in (True, False):
            ds, s = _clock(lambda roll=roll: one(roll))
            times[roll].append(s)
            if roll:
                fast = ds
            else:
                ref = ds
    worst = 0.0
    for k in ("settling_time", "overshoot", "peak_slip", "peak_u", "final_error"):
        a, b = fast[k].values, ref[k].values
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            worst = np.inf
        d = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
        worst = max(worst, float(np.nanmax(d)) if np.isfinite(d).any() else 0.0)
    return {
        "map": f"{side}x{side}, {duration:g} s",
        "rolling_tail_s_min_median": [min(times[True]), statistics.median(times[True])],
        "mujoco_throughout_s_min_median": [min(times[False]), statistics.median(times[False])],
        "speedup_min_median": [
            min(times[False]) / min(times[True]),
            statistics.median(times[False]) / statistics.median(times[True]),
        ],
        "outcomes_equal": f"{int((fast.outcome.values == ref.outcome.values).sum())}"
        f"/{fast.outcome.size}",
        "max_relative_metric_difference": worst,
        "repetitions": reps,
    }


def bench_checks(n: int = 64) -> dict:
    grid = Grid.of({"controller.G2": np.linspace(0.5, 4.0, n), "x_r": np.linspace(0.5, 8.0, n)})
    out: dict = {"grid": f"{n}x{n}", "probe_cases": len(grid.probe_params())}
    for engine in SWEEP_ENGINES:
        dt = 0.01 if engine.startswith("analytic") else 0.001
        base = Case.from_specs(friction="coulomb", controller="pd", duration=60.0, output_dt=dt)
        _, out[f"{engine}_s"] = _clock(lambda b=base, e=engine: check_cases(b, grid, e, {}))
    return out


_MEMORY_CHILD = r"""
import resource, sys
import numpy as np
from mjtraction import Case
from mjtraction.engines import simulate_batch
from mjtraction.engines.cart_batch import simulate_batch_mujoco  # noqa: F401 (import cost)
from mjtraction.studies.sweep import Grid
from mjtraction.studies.sweep.chunks import Chunk, run_chunk
mode, n, duration = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
base = Case.from_specs(friction="coulomb", controller="pd", duration=duration, output_dt=1e-3)
grid = Grid.of({"x_r": np.linspace(0.5, 8.0, n)})
chunk = Chunk.of(grid, base, 0, n)
def rss_kb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
simulate_batch(chunk.cases[:2], "mujoco", trajectories=False,
               metrics=__import__("mjtraction.engines.recording", fromlist=["x"]).StreamSpec())
base_kb = rss_kb()
if mode == "metrics":
    out = run_chunk(chunk, "mujoco", {}, 0.2, 0.01)
else:
    r = simulate_batch(chunk.cases, "mujoco")
    out = r.x.shape
peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(base_kb, peak_kb)
"""


def bench_memory(n_cases: int = 256, duration: float = 60.0) -> dict:
    """Peak RSS above the interpreter baseline of one MuJoCo chunk, in fresh subprocesses.

    Baseline: VmRSS after the imports and a 2-case warm-up run (the code and MuJoCo's
    libraries loaded, no chunk data); peak: the process's ru_maxrss at the end.
    """
    import subprocess
    import sys

    out: dict = {"cases": n_cases, "duration_s": duration, "output_dt_s": 1e-3}
    for mode in ("metrics", "trajectories"):
        t0 = time.perf_counter()
        res = subprocess.run(
            [sys.executable, "-c", _MEMORY_CHILD, mode, str(n_cases), str(duration)],
            capture_output=True,
            text=True,
            check=True,
        )
        base_kb, peak_kb = (int(v) for v in res.stdout.split()[-2:])
        out[f"{mode}_baseline_MB"] = base_kb / 1024
        out[f"{mode}_peak_MB"] = peak_kb / 1024
        out[f"{mode}_above_baseline_MB"] = (peak_kb - base_kb) / 1024
        out[f"{mode}_s"] = time.perf_counter() - t0
    return out


_STARTUP_CHILD = r"""
import hashlib, sys, time
t0 = time.perf_counter()
import numpy as np
from mjtraction import Case
from mjtraction.engines import simulate_batch
from mjtraction.engines.cart import Cart
t1 = time.perf_counter()
what = sys.argv[1]
base = Case.from_specs(friction="coulomb", controller="pd", duration=10.0, output_dt=0.01)
cases = [base.replace(x_r=x) for x in np.linspace(0.5, 8.0, 18)]
if what == "analytic":
    r = simulate_batch(cases, "analytic")
elif what == "cart":
    r = Cart(base.replace(duration=1.0, output_dt=1e-3), compiled=True).run()
else:
    r = simulate_batch([c.replace(duration=1.0, output_dt=1e-3) for c in cases], "mujoco")
t2 = time.perf_counter()
digest = hashlib.sha256(np.ascontiguousarray(r.x).tobytes()).hexdigest()
print(t1 - t0, t2 - t1, digest, __import__("mjtraction").__file__)
"""


def bench_startup(reps: int = 3, against: str | None = None) -> dict:
    """A fresh process's time to its first result, its compiled loop's disk cache cold (an
    empty ``MJTRACTION_CACHE_DIR``) vs warm (filled by an untimed run first): the batched
    analytic engine (18 cases of law (18) on Coulomb friction, 10 s), the per-case MuJoCo
    cart (``Cart(compiled=True)``, 1 s) and the batched MuJoCo engine (the 18 cases, 1 s).
    Each is a new subprocess, ``reps`` of each kind, interleaved (cold, warm, cold, ...);
    min and median of the time from after the imports to the result, and of the process's
    wall time (interpreter start and imports included). The kernels' own ufuncs are cached
    by numba beside the package, warm in both. ``against``: another source tree (e.g. a
    checkout of an older commit), its children timed in the same rounds. The results'
    sha256 must agree across every run of an engine (``same_result``)."""
    import subprocess
    import sys
    import tempfile

    import mjtraction

    here = os.path.dirname(os.path.dirname(os.path.abspath(mjtraction.__file__)))
    trees = {"this": here} | ({"against": os.path.abspath(against)} if against else {})

    def child(what: str, cache: str, tree: str) -> tuple[float, float, str]:
        env = dict(os.environ, MJTRACTION_CACHE_DIR=cache, PYTHONPATH=tree)
        t0 = time.perf_counter()
        res = subprocess.run(  # cwd: not a tree (``-c`` puts the cwd first on sys.path)
            [sys.executable, "-c", _STARTUP_CHILD, what],
            env=env,
            cwd=tempfile.gettempdir(),
            capture_output=True,
            text=True,
            check=True,
        )
        wall = time.perf_counter() - t0
        _, first, digest, where = res.stdout.split()
        if not where.startswith(tree + os.sep):
            raise RuntimeError(f"the child imported {where}, not the tree {tree}")
        return float(first), wall, digest

    engines = ("analytic", "cart", "batch")
    with tempfile.TemporaryDirectory() as tmp:
        warm = {(e, t): f"{tmp}/warm-{e}-{t}" for e in engines for t in trees}
        for (e, t), d in warm.items():
            child(e, d, trees[t])  # fills the warm cache (untimed)
        runs: dict = {(e, t, c): [] for e in engines for t in trees for c in ("cold", "warm")}
        for i in range(reps):  # interleaved: every kind once per round
            for e in engines:
                for t in trees:
                    cold = f"{tmp}/cold-{e}-{t}-{i}"
                    runs[(e, t, "cold")].append(child(e, cold, trees[t]))
                    runs[(e, t, "warm")].append(child(e, warm[(e, t)], trees[t]))
    out: dict = {"reps_interleaved": reps, "trees": trees}
    for e in engines:
        digests = {r[2] for (e2, _, _), rs in runs.items() if e2 == e for r in rs}
        out[f"{e}_same_result"] = len(digests) == 1
        for (e2, t, c), rs in runs.items():
            if e2 != e:
                continue
            name = f"{e}_{t}_{c}"
            first, wall = [r[0] for r in rs], [r[1] for r in rs]
            out[f"{name}_first_result_s_min"] = min(first)
            out[f"{name}_first_result_s_median"] = float(np.median(first))
            out[f"{name}_process_wall_s_min"] = min(wall)
            out[f"{name}_process_wall_s_median"] = float(np.median(wall))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="the MuJoCo map at 64 x 64 too")
    p.add_argument("--steps", type=int, default=40, help="analytic bench: steps (x G2 axis)")
    p.add_argument("--g2", type=int, default=25, help="analytic bench: G2 values")
    p.add_argument("--carts", type=int, default=256, help="MuJoCo step bench: carts")
    p.add_argument("--mj-steps", type=int, default=5000, help="MuJoCo step bench: steps")
    p.add_argument("--mujoco-map", type=int, default=16, help="MuJoCo map side (default 16)")
    p.add_argument("--map-duration", type=float, default=60.0, help="map run length [s]")
    p.add_argument(
        "--skip",
        nargs="*",
        default=(),
        choices=("analytic", "mujoco", "maps", "rolling", "checks", "memory", "startup"),
    )
    p.add_argument(
        "--only",
        nargs="*",
        default=None,
        choices=("analytic", "mujoco", "maps", "checks", "memory", "startup", "rolling"),
        help="run only these",
    )
    p.add_argument("--startup-reps", type=int, default=3, help="fresh processes of each kind")
    p.add_argument(
        "--startup-against", default=None, help="startup bench: also time this source tree"
    )
    p.add_argument("--memory-duration", type=float, default=60.0, help="memory bench run [s]")
    p.add_argument("--json", default=None, help="also write the results here")
    args = p.parse_args()
    if args.only is not None:
        every = ("analytic", "mujoco", "maps", "checks", "memory", "startup", "rolling")
        args.skip = [k for k in every if k not in args.only]
    results: dict = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
    }
    if "analytic" not in args.skip:
        results["analytic"] = bench_analytic(args.steps, args.g2, 30.0)
        print(json.dumps(results["analytic"], indent=1), flush=True)
    if "mujoco" not in args.skip:
        results["mujoco_step"] = bench_mujoco_step(args.carts, args.mj_steps, 0.001)
        print(json.dumps(results["mujoco_step"], indent=1), flush=True)
    if "maps" not in args.skip:
        side = 64 if args.full else args.mujoco_map
        results["maps"] = bench_maps(64, side, args.map_duration)
        print(json.dumps(results["maps"], indent=1), flush=True)
    if "rolling" not in args.skip:
        results["rolling"] = bench_rolling(args.mujoco_map, args.map_duration)
        print(json.dumps(results["rolling"], indent=1), flush=True)
    if "checks" not in args.skip:
        results["checks"] = bench_checks()
        print(json.dumps(results["checks"], indent=1), flush=True)
    if "memory" not in args.skip:
        results["memory"] = bench_memory(256, args.memory_duration)
        print(json.dumps(results["memory"], indent=1), flush=True)
    if "startup" not in args.skip:
        results["startup"] = bench_startup(args.startup_reps, args.startup_against)
        print(json.dumps(results["startup"], indent=1), flush=True)
    if args.json:
        write_text(args.json, json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
