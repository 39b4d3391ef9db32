"""Time the compiled loops generated from the scalar step (mjtraction.closedloop.step).

    PYTHONPATH=. python scripts/bench_step.py [--lanes 64] [--duration 5] [--repeat 5]
        [--baseline /path/to/a/checkout]

(a) batched MuJoCo, compiled: tcs and abs on a road (patch, grade, rolling resistance,
    drag) through sensors (noise, delay, encoder) and an actuator (lag, rate limit),
    against the memoryless pd law on the paper's road (target: <= 1.3x), each with its
    outcome agreement: the batch's first lane against the per-case Python run of the same
    case (max |Δx| over the run; 0 is bit-identical).
(b) one case, compiled closed loop (Cart.run, compiled=True) against a bare mj_step loop
    on the same model from Python (target: <= 1.1x).

Every row is timed in interleaved rounds (min and median). ``--baseline`` runs the pd batch
and row (b) in a second process on another checkout (e.g. a worktree of commit f85c86e),
in the same rounds, and prints its times beside them (tcs and abs on a road did not run
batched there).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import mujoco
import numpy as np

from mjtraction import Case
from mjtraction.control.devices import Actuator, Sensors
from mjtraction.control.slipcontrol import ABS, TractionControl
from mjtraction.engines.cart import Cart
from mjtraction.engines.cart_batch import simulate_batch_mujoco
from mjtraction.road import Road

ROAD = Road(kind="patch", start=0.5, length=1.0, scale=0.4, grade=2.0, rolling=0.01, drag=0.05)
SENSORS = Sensors(noise_v=0.01, noise_wheel=0.02, delay=0.004, counts=500, seed=3)
ACTUATOR = Actuator(lag=0.01, rate=200.0)


def cases(kind: str, lanes: int, duration: float) -> list[Case]:
    base = Case.from_specs(
        friction="adhesion",
        controller="pd",
        duration=duration,
        output_dt=0.01,
        control_dt=0.002,
        x_r=1.0,
    )
    spread = np.linspace(0.8, 1.2, lanes)
    if kind == "pd":
        return [base.replace(x_r=float(s)) for s in spread]
    dev = dict(road=ROAD, sensors=SENSORS, actuator=ACTUATOR)
    if kind == "tcs":
        return [base.replace(controller=TractionControl(request=5.0 * s), **dev) for s in spread]
    return [base.replace(controller=ABS(capacity=20.0), v0=4.0 * float(s), **dev) for s in spread]


def batch_fn(kind: str, lanes: int, duration: float):
    cs = cases(kind, lanes, duration)

    def run():
        return simulate_batch_mujoco(cs, compiled=True, nthread=1)

    return run, cs


def single_fns(duration: float):
    case = Case.from_specs(
        friction="lugre", controller="slip", u_max=10.0, x_r=50.0, duration=duration,
        output_dt=1e-3,
    )  # fmt: skip
    cart = Cart(case, compiled=True)
    n = case.n_samples

    def closed():
        cart.reset()
        cart.run()

    def bare():
        cart.reset()
        step, m, d = mujoco.mj_step, cart.model, cart.data
        for _ in range(n):
            step(m, d)

    return closed, bare


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def worker(lanes: int, duration: float) -> None:
    """The baseline's side: one line in, one JSON line of times out."""
    pd, _ = batch_fn("pd", lanes, duration)
    closed, bare = single_fns(duration)
    pd(), closed()  # compile
    for line in sys.stdin:
        if line.strip() != "run":
            break
        print(json.dumps({"pd": timed(pd), "closed": timed(closed), "bare": timed(bare)}))
        sys.stdout.flush()


def stats(ts: list[float]) -> str:
    return f"min {min(ts):.4f} s  median {statistics.median(ts):.4f} s"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, default=64)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time [s]")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", help="a checkout to time beside this one (PYTHONPATH)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.lanes, args.duration)
        return
    fns = {k: batch_fn(k, args.lanes, args.duration) for k in ("pd", "tcs", "abs")}
    closed, bare = single_fns(args.duration)
    for run, _ in fns.values():
        run()  # compile (or load from the disk cache)
    closed()
    base = None
    if args.baseline:
        env = dict(os.environ, PYTHONPATH=args.baseline)
        base = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), "--worker", "--lanes", str(args.lanes),
             "--duration", str(args.duration)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd=args.baseline,
        )  # fmt: skip
    times: dict[str, list[float]] = {k: [] for k in ("pd", "tcs", "abs", "closed", "bare")}
    btimes: dict[str, list[float]] = {"pd": [], "closed": [], "bare": []}
    for _ in range(args.repeat):
        for k, (run, _) in fns.items():
            times[k].append(timed(run))
        times["closed"].append(timed(closed))
        times["bare"].append(timed(bare))
        if base is not None:
            assert base.stdin is not None and base.stdout is not None
            base.stdin.write("run\n")
            base.stdin.flush()
            for k, v in json.loads(base.stdout.readline()).items():
                btimes[k].append(v)
    if base is not None:
        base.communicate("stop\n")
    print(f"(a) batched MuJoCo compiled, {args.lanes} lanes x {args.duration:g} s, 1 thread")
    pd_min = min(times["pd"])
    for k in ("pd", "tcs", "abs"):
        _, cs = fns[k]
        res = fns[k][0]()
        ref = Cart(cs[0], compiled=False).run()
        dx = float(np.max(np.abs(np.asarray(res.x)[0] - ref.x)))
        ratio = min(times[k]) / pd_min
        print(
            f"  {k:4s} {stats(times[k])}  x{ratio:.3f} of pd  path {res.path}  "
            f"lane 0 vs per-case Python: max|dx| = {dx:.3g} m"
        )
    if btimes["pd"]:
        print(
            f"  pd at the baseline: {stats(btimes['pd'])}  "
            f"(this/baseline x{pd_min / min(btimes['pd']):.3f})"
        )
    print(f"(b) one case compiled, {args.duration:g} s at 1 ms")
    print(f"  closed loop {stats(times['closed'])}")
    print(f"  bare mj_step {stats(times['bare'])}")
    print(f"  closed/bare x{min(times['closed']) / min(times['bare']):.3f}")
    if btimes["closed"]:
        r = min(btimes["closed"]) / min(btimes["bare"])
        print(f"  at the baseline: closed {stats(btimes['closed'])}, closed/bare x{r:.3f}")


if __name__ == "__main__":
    main()
