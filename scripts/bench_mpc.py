"""Time the MPC controller's QP solves (mjtraction.control.mpc) in a closed loop, beside the PI TCS.

    PYTHONPATH=. python scripts/bench_mpc.py [--horizon 10] [--control-dt 0.01]

Runs the ice-patch case (adhesion, c = 2, 0.2 × μ from 2 m) on the MuJoCo cart with the MPC
and with the TCS, and prints the per-solve wall time (min / median / max over every solve),
each run's wall time, and the outcome next to it (the least adhesion utilisation and the
largest slip-ratio error 0.5 s after entering the patch).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mjtraction import Case, simulate
from mjtraction.control.mpc import solve_times
from mjtraction.control.slipcontrol import DRY_PEAK, slip_ratio


def run(controller: str, dt: float) -> tuple[float, float, float]:
    case = Case.from_specs(
        friction="adhesion", c=2.0, g_mu_max=9.81, controller=controller, x_r=0.0,
        duration=5.0, output_dt=dt, control_dt=dt, road="patch:start=2,length=500,scale=0.2",
    )  # fmt: skip
    t0 = time.perf_counter()
    t = simulate(case, "mujoco")
    wall = time.perf_counter() - t0
    on = t.x >= 2.0
    after = on & (t.t > t.t[np.argmax(on)] + 0.5)
    util = float(np.min(np.abs(t.f[after])) / (0.2 * 9.81))
    err = float(np.max(np.abs(slip_ratio(t.v[after], t.v_s[after], 0.5) - DRY_PEAK)))
    return wall, util, err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, default=10)
    ap.add_argument("--control-dt", type=float, default=0.01)
    a = ap.parse_args()
    n0 = len(solve_times())
    mpc = run(f"mpc:request=8,horizon={a.horizon}", a.control_dt)
    st = solve_times()[n0:] * 1e3
    tcs = run("tcs:request=8", a.control_dt)
    print(
        f"MPC horizon {a.horizon}, sample {a.control_dt:g} s: {len(st)} solves, "
        f"{st.min():.2f} / {np.median(st):.2f} / {st.max():.2f} ms (min / median / max)"
    )
    for name, (wall, util, err) in (("mpc", mpc), ("tcs", tcs)):
        print(f"  {name}: run {wall:.2f} s, utilisation >= {util:.5f}, |rho - rho*| <= {err:.2e}")


if __name__ == "__main__":
    main()
