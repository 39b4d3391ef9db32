"""The paper's claims beside what one run measured, and the verdicts.

Each :class:`Claim` row is computed from the run's trajectories and studies; the threshold
for each verdict is written into the row's note.
"""

from __future__ import annotations

import math

import numpy as np

from mjtraction.analysis.describing import is_stable, outcome, printed_slip_criterion
from mjtraction.case import Trajectory
from mjtraction.control.laws import SlipController
from mjtraction.paper.cases import U_MAX, PaperCase
from mjtraction.paper.records import Claim, Reproduction, fmt
from mjtraction.paper.study import minimum_time, settling_time

__all__ = ["judge_claims"]


def _final_error(traj: Trajectory) -> float:
    n = max(1, len(traj.t) // 5)
    return float(np.max(np.abs(traj.x[-n:] - traj.case.x_r)))


def _outcomes(rep: Reproduction, key: str) -> dict[str, str]:
    return {e: outcome(t) for e, t in rep.runs.get(key, {}).items()}


def _describe(rep: Reproduction, key: str) -> str:
    parts = []
    for engine in rep.settings.engines:
        traj = rep.runs.get(key, {}).get(engine)
        if traj is None:
            parts.append(f"{engine}: not run ({rep.errors.get(f'{key}-{engine}', '?')[:80]})")
        else:
            parts.append(
                f"{engine}: {outcome(traj)} (max |x − x_r| over the last 20 %: "
                f"{fmt(_final_error(traj), 3)} m)"
            )
    return "; ".join(parts)


def _agree_outcome(rep: Reproduction, pc: PaperCase) -> str:
    got = _outcomes(rep, pc.key)
    if not got:
        return "not run"
    return "yes" if all(o == pc.paper_outcome for o in got.values()) else "no"


def judge_claims(rep: Reproduction) -> list[Claim]:
    """The paper's claims beside what this run measured."""
    claims: list[Claim] = []
    an = "analytic"

    # Figures 5-9: outcomes.
    notes = {
        "fig6a": "Our critical step of (18) is {xc} (Coulomb): the paper's 3.1 lies "
        "slightly inside the boundary, so it converges here. Figure 6b shows the divergence "
        "at a step just above our boundary.",
        "fig7": "",
    }
    xc = rep.df["coulomb"].critical.get(an, math.nan)
    for pc in rep.cases:
        note = notes.get(pc.key, "").format(xc=fmt(xc))
        if pc.choice:
            note = (note + " " if note else "") + f"Our choice: {pc.choice}."
        claims.append(
            Claim(
                pc.figure,
                f"{pc.claim} → {pc.paper_outcome}",
                _describe(rep, pc.key),
                _agree_outcome(rep, pc),
                note,
            )
        )

    # Figure 7: close to time optimal, torque saturates.
    t7 = rep.runs["fig7"].get(an)
    if t7 is not None:
        ts = settling_time(t7)
        tmin = minimum_time(t7.case.x_r, t7.case.plant.g_mu_max)
        sat = float(np.sum(np.abs(t7.u) >= U_MAX * (1 - 1e-9)) * (t7.t[1] - t7.t[0]))
        ratio = ts / tmin
        claims.append(
            Claim(
                "Figure 7",
                "'close to time optimal'",
                f"2 % settling time {fmt(ts)} s vs the friction-limited minimum time "
                f"2√(x_r/gμmax) = {fmt(tmin)} s: ratio {ratio:.2f}",
                "yes" if ratio <= 1.5 else "no",
                "We call it close when the ratio is at most 1.5. The minimum time assumes "
                "the full traction g·μmax for acceleration and braking with no slip "
                "transients, which no feedback law reaches.",
            )
        )
        claims.append(
            Claim(
                "Figure 7",
                "'the control torque saturates'",
                f"|u| at u_max = {U_MAX:g} m/s² for {fmt(sat, 3)} s (at the start, "
                "before the slip feedback takes over)",
                "yes" if sat > 0 else "no",
                "With G3 = 25 the slip term cuts the drive within a fraction of a second.",
            )
        )

    # Section 3.3: matched observer ≈ measured slip.
    a, b = rep.extra["measured_slip"], rep.extra["matched_observer"]
    dev = float(np.max(np.abs(a.x - b.x)) / a.case.x_r)
    claims.append(
        Claim(
            "Section 3.3",
            "with the observer's friction matched to the plant's, using v̂_s for v_s 'is "
            "scarcely noticeable'",
            f"max |x_observer − x_measured| = {100 * dev:.2g} % of the step (soft Coulomb, "
            f"step 50); outcomes {outcome(a)} / {outcome(b)}",
            "yes" if dev < 0.02 else "no",
            "Scarcely noticeable: below 2 % of the step, under a line width in the plots.",
        )
    )

    # Figure 9 vs Figure 8: mismatched model scarcely noticeable.
    t8, t9 = rep.runs["fig8a"].get(an), rep.runs["fig9"].get(an)
    if t8 is not None and t9 is not None:
        n = min(len(t8.t), len(t9.t))
        dev = float(np.max(np.abs(t8.x[:n] - t9.x[:n])) / t8.case.x_r)
        ts8, ts9 = settling_time(t8), settling_time(t9)
        claims.append(
            Claim(
                "Figure 9",
                "hysteresis plant vs soft-Coulomb plant (same observer): 'scarcely noticeable'",
                f"max |x_fig9 − x_fig8| = {100 * dev:.2g} % of the step; 2 % settling "
                f"{fmt(ts9)} s vs {fmt(ts8)} s",
                "yes" if dev < 0.02 else "approximately" if dev < 0.1 else "no",
                "Below 2 % of the step counts as scarcely noticeable, below 10 % as close.",
            )
        )

    # Observer map: underestimate safe, overestimate fails for large steps.
    m = rep.obs_map
    under = m.scales < 1.0
    over = m.scales > 1.0
    conv = m.outcomes == "converged"
    fail_over = []
    bisected = len(m.boundary) == len(m.scales)
    for i in np.nonzero(over)[0]:
        bad = np.nonzero(~conv[i])[0]
        if len(bad):
            first = m.boundary[i] if bisected and np.isfinite(m.boundary[i]) else m.steps[bad[0]]
            fail_over.append((m.scales[i], first, bool(conv[i, : bad[0]].all())))
    under_ok = bool(conv[under].all()) if under.any() else False
    under_txt = (
        "every underestimated level converged at every step"
        if under_ok
        else "underestimated levels not converging: "
        + ", ".join(
            f"{m.scales[i]:g}× at step {m.steps[j]:g} ({m.outcomes[i, j]})"
            for i, j in zip(*np.nonzero(under[:, None] & ~conv), strict=True)
        )
    )
    over_txt = (
        "; ".join(f"{s:g}× fails from step {x:.3g}" for s, x, _ in fail_over)
        or "no overestimated level failed"
    )
    if fail_over and bisected:
        over_txt += f" (each boundary bisected to {100 * m.rtol:g} % between grid steps)"
    small_ok = all(ok for *_, ok in fail_over)
    claims.append(
        Claim(
            "Section 3.3",
            "underestimated observer friction: good; overestimated: unstable for "
            "sufficiently large steps",
            f"map of {m.outcomes.size} runs (steps {', '.join(f'{s:g}' for s in m.steps)}; "
            f"levels {', '.join(f'{s:g}' for s in m.scales)}): {under_txt}; {over_txt}",
            "yes" if under_ok and fail_over and small_ok else "no",
            "'Failing' is diverged or undecided (still oscillating at the end). Every "
            "overestimated level that fails converges for the smaller steps: the failure "
            "needs a large step, as the paper says.",
        )
    )
    claims.extend(_df_claims(rep))
    return claims


def _df_claims(rep: Reproduction) -> list[Claim]:
    claims: list[Claim] = []
    engines = rep.settings.engines
    for fr, study in rep.df.items():
        name = {"coulomb": "Coulomb", "soft-coulomb": "soft Coulomb (sharpness 100 s/m)"}[fr]
        if not study.critical:
            continue
        crit = "; ".join(f"{e}: {fmt(v)}" for e, v in study.critical.items())
        claims.append(
            Claim(
                "Eq. (20)",
                f"{name}: stable iff N(A) > G1/(c G2) = {fmt(study.n_star)} 1/s, so the "
                f"unstable limit cycle has slip amplitude A* = {fmt(study.a_star)} m/s",
                "periodic orbit shadowed at the critical step: slip amplitude "
                + "; ".join(f"{e}: {fmt(v)} m/s" for e, v in study.amplitude.items())
                + f" (critical step {crit} m)",
                _approx(study.a_star, study.amplitude.values(), 0.3),
                "The describing function keeps only the first harmonic of a square-ish "
                "slip wave; agreement within 30 % is what it can give.",
            )
        )
        claims.append(
            Claim(
                "Eq. (21)",
                f"{name}: the limit cycle's frequency Ω = √(G1/c) = {fmt(study.omega)} rad/s",
                "periodic orbit: "
                + "; ".join(
                    f"{e}: {fmt(2 * math.pi / p)} rad/s (period {fmt(p)} s)"
                    for e, p in study.period.items()
                ),
                _approx(study.omega, [2 * math.pi / p for p in study.period.values()], 0.15),
                "Within 15 % counts as agreement for a first-harmonic prediction.",
            )
        )
        ok = []
        for e in engines:
            if e in study.near:
                lo, hi = study.near[e]
                ok.append(f"{e}: 0.97·x_c {outcome(lo)}, 1.03·x_c {outcome(hi)}")
        good = all(
            outcome(lo) == "converged" and outcome(hi) != "converged"
            for lo, hi in study.near.values()
        )
        claims.append(
            Claim(
                "Section 3.2",
                f"{name}: the limit cycle is unstable (smaller errors decay, larger grow)",
                "; ".join(ok) or "not run",
                "yes" if good and ok else "no",
            )
        )
    xc = rep.df["coulomb"].critical.get("analytic", math.nan)
    big = [k for k in rep.extra if k.startswith("pd_")]
    outs = {k: outcome(rep.extra[k]) for k in big}
    claims.append(
        Claim(
            "Section 3.2",
            "law (18): for a sufficiently large step command no gains avoid slip and instability",
            "; ".join(f"step {rep.extra[k].case.x_r:.3g} ({k[3:]}): {o}" for k, o in outs.items()),
            "yes" if outs and all(o == "diverged" for o in outs.values()) else "no",
            f"Steps at multiples of the measured critical step x_c = {fmt(xc)} m.",
        )
    )
    ctrl = SlipController()
    plant = rep.cases[3].case.plant
    n_grid = np.logspace(-6, 2, 200)
    derived = bool(np.all(is_stable(n_grid, plant, ctrl)))
    printed = bool(np.all(printed_slip_criterion(n_grid, plant, ctrl)))
    big = sorted((k for k in rep.extra if k.startswith("slip_")), key=lambda k: float(k[5:]))
    by_step = {float(k[5:]): outcome(rep.extra[k]) for k in big}
    claims.append(
        Claim(
            "Eq. (23)",
            "law (22) with G3 > G1/c is stable for any describing-function gain N → 0: "
            "any step converges",
            f"criterion for N in [1e-6, 100] 1/s: printed (23) {'holds' if printed else 'fails'}"
            f", derived (c N + G3) G2 > G1 {'holds' if derived else 'fails'}; simulated "
            + ", ".join(f"step {x:g}: {o}" for x, o in by_step.items())
            + f" (u_max = {U_MAX:g})",
            "yes"
            if derived and printed and by_step and all(o == "converged" for o in by_step.values())
            else "no",
            "Erratum E3: the printed polynomial puts G3 in the s coefficient; at the paper's "
            "gains both forms hold.",
        )
    )
    return claims


def _approx(predicted: float, measured, rel: float) -> str:
    vals = [v for v in measured if math.isfinite(v)]
    if not vals or not math.isfinite(predicted):
        return "not run"
    worst = max(abs(v - predicted) / abs(predicted) for v in vals)
    return "approximately" if worst <= rel else "no"
