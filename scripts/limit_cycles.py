"""Limit cycles of law (18): harmonic-balance prediction against the orbit the simulations shadow.

For each friction model: the static prediction of eqs. (20)-(21) on its sliding curve, the
harmonic-balance solution of G(jω) N(A, ω) = −1 (mjtraction.analysis.limitcycle), and, per engine,
the critical step (mjtraction.analysis.describing.critical_step) and the periodic orbit a run
started
there shadows (mjtraction.paper.study.measure_periodic_orbit). Prints a Markdown table and
writes it (and the Nyquist-style figure) whole.

    python scripts/limit_cycles.py --out table.md --figure docs/img/nyquist_loci.png
    python scripts/limit_cycles.py --engines analytic mujoco   # MuJoCo with injected contact
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from tqdm.auto import tqdm

from mjtraction import Case, simulate
from mjtraction.analysis.describing import critical_amplitude, critical_step, limit_cycle_frequency
from mjtraction.analysis.limitcycle import nyquist_loci, plot_nyquist_loci, predict_limit_cycle
from mjtraction.control.laws import PDController
from mjtraction.files.atomic import save_figure, write_text
from mjtraction.friction import Coulomb, FriedlandHysteresis, LuGre, LuGreServo, ResetIntegrator
from mjtraction.paper import ENGINE_DT, measure_periodic_orbit
from mjtraction.params import PlantParams

MODELS = {
    "coulomb": Coulomb(),
    "lugre": LuGre(),
    "lugre-servo (1995)": LuGreServo(),
    "friedland (K = 100)": FriedlandHysteresis(),
    "friedland (K = 2)": FriedlandHysteresis(K=2.0),
    "reset-integrator": ResetIntegrator(),
}


def _pct(pred: float, meas: float) -> str:
    return "n/a" if not (math.isfinite(pred) and math.isfinite(meas)) else f"{meas / pred - 1:+.0%}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--engines", nargs="+", default=["analytic"], choices=sorted(ENGINE_DT))
    p.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    p.add_argument("--rtol", type=float, default=1e-6, help="critical-step bisection width")
    p.add_argument("--predict-only", action="store_true", help="no simulations (figure only)")
    p.add_argument("--out", help="write the Markdown table here")
    p.add_argument("--figure", help="write the Nyquist-style figure here (PNG)")
    args = p.parse_args(argv)
    if not args.rtol > 0:
        p.error("--rtol must be > 0")

    plant, ctrl = PlantParams(), PDController()
    rows = []
    cycles = {}
    for name in tqdm(args.models, desc="models"):
        model = MODELS[name]
        a_s = critical_amplitude(model, plant, ctrl)
        w_s = limit_cycle_frequency(plant, ctrl)
        lc = predict_limit_cycle(model, plant, ctrl)
        cycles[name] = lc
        a_h, w_h = (lc.amplitude, lc.omega) if lc else (math.nan, math.nan)
        for engine in [] if args.predict_only else args.engines:
            base = Case(plant=plant, friction=model, controller=ctrl, duration=40.0)
            base = base.replace(output_dt=ENGINE_DT[engine])
            opts = {"contact": "injected"} if engine == "mujoco" else {}
            xc = critical_step(base, engine, rtol=args.rtol, progress=True, **opts)
            period, amp = measure_periodic_orbit(simulate(base.replace(x_r=xc), engine, **opts))
            w_m = 2 * math.pi / period if period > 0 else math.nan
            rows.append(
                [
                    name,
                    engine,
                    f"{xc:.4f}",
                    f"{a_s:.3f} / {w_s:.3f}",
                    f"{a_h:.3f} / {w_h:.4f}",
                    f"{amp:.3f} / {w_m:.4f}",
                    f"{_pct(a_h, amp)} / {_pct(w_h, w_m)}",
                    f"{_pct(a_s, amp)} / {_pct(w_s, w_m)}",
                ]
            )
            tqdm.write("| " + " | ".join(rows[-1]) + " |")
    header = [
        "friction",
        "engine",
        "critical step [m]",
        "static A* [m/s] / Ω [rad/s]",
        "harmonic balance A / ω",
        "simulated orbit A / ω",
        "error vs harmonic balance",
        "error vs static",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    table = "\n".join(lines) + "\n"
    sys.stdout.write(table)
    if args.out:
        write_text(args.out, table)
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")  # off-screen
        import matplotlib.pyplot as plt

        names = [n for n in ("friedland (K = 2)", "lugre") if n in args.models]
        fig, axes = plt.subplots(
            1, len(names), figsize=(6 * len(names), 4.5), squeeze=False, layout="constrained"
        )
        for ax, name in zip(axes[0], names, strict=True):
            lc = cycles[name]
            w0 = lc.omega if lc else 1.0
            data = nyquist_loci(
                MODELS[name],
                plant,
                ctrl,
                amplitudes=np.geomspace(0.3, 20, 60),
                locus_omega=np.round(w0 * np.array([0.5, 0.75, 1.0, 1.5]), 3),
                loop_omega=np.geomspace(0.3, 5, 400),
                cycle=lc,
            )
            plot_nyquist_loci(data, ax=ax)
            ax.set_title(f"{name}: G(jω) N(A, ω) = −1", fontsize=9)
            ax.set_xlim(-4, 1)
            ax.set_ylim(-3, 2)
        save_figure(fig, args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
