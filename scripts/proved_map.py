"""Proved / predicted / simulated stability boundaries of law (18) over (step × G2).

The simulated map is mjtraction.sweep.pd_step_map on the analytic engine; the proved
region is mjtraction.provedmap.proved_steps (Popov LMI certificates), the predicted one
mjtraction.provedmap.predicted_steps (describing function). Prints a Markdown table of
the three per G2 and writes the figure.

    python scripts/proved_map.py --figure docs/img/proved_map.png --out table.md
"""

from __future__ import annotations

import argparse

import numpy as np

from mjtraction import Case
from mjtraction.atomic import save_figure, write_text
from mjtraction.provedmap import plot_proved_region, predicted_steps, proved_steps
from mjtraction.sweep import critical_boundary, pd_step_map


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--friction", default="coulomb")
    p.add_argument("--steps", type=int, default=48, help="step values, 0.25..8 m")
    p.add_argument("--gains", type=int, default=15, help="G2 values, 0.5..4 1/s")
    p.add_argument("--figure", default=None)
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    steps = np.linspace(0.25, 8.0, a.steps)
    gains = np.linspace(0.5, 4.0, a.gains)
    ds = pd_step_map("analytic", steps=steps, G2=gains, friction=a.friction)
    base = Case.from_specs(friction=a.friction, controller="pd")
    proved = proved_steps(base, "controller.G2", gains)
    pred = predicted_steps(base, "controller.G2", gains)
    sim = critical_boundary(ds, along="x_r")["estimate"]
    rows = [
        "| G2 [1/s] | proved x_r [m] | q [s] | slip range V [m/s] | predicted [m] "
        "| simulated [m] |",
        "|---|---|---|---|---|---|",
    ]
    for i, g in enumerate(gains):
        rows.append(
            f"| {g:.3g} | {proved['x_r_max'].values[i]:.3f} | {proved['q'].values[i]:.3f} | "
            f"{proved['v_range'].values[i]:.3f} | {pred.values[i]:.3f} | "
            f"{float(sim.sel({'controller.G2': g})):.3f} |"
        )
    table = "\n".join(rows) + "\n"
    print(table)
    if a.out:
        write_text(a.out, table)
    if a.figure:
        fig = plot_proved_region(
            ds,
            proved,
            pred,
            labels={"x_r": "step command x_r [m]", "controller.G2": "velocity gain G2 [1/s]"},
            title=f"law (18), {a.friction}: proved / predicted / simulated",
        )
        save_figure(fig, a.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
