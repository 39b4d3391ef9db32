"""The benchmark's rows made into what a reader sees: the summary (mean ± 95 % CI per
controller × scenario × engine, :mod:`.stats`), the Markdown table, the heat map and a
"what wins where" section, all computed from the rows (compute, then plot)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from mjtraction.studies.benchmark.metrics import UNITS
from mjtraction.studies.benchmark.stats import Interval, mean_ci, rank, separated

__all__ = [
    "BASELINES",
    "HEADLINE",
    "cells",
    "markdown_table",
    "plot_benchmark",
    "rows_to_columns",
    "summarise",
    "what_wins_where",
]

HEADLINE = {"accelerate": "time_to", "brake": "stop_ratio"}
"""The headline metric per kind (lower is better in both)."""
BASELINES = {"accelerate": "torque (no TCS)", "brake": "brake (locked)"}
""""No control" per kind: the driver's request straight through."""
_NOMINAL = ("tcs", "smc", "mpc")  # tuned for the nominal (dry) road: es is compared with them


def rows_to_columns(rows: Iterable[dict[str, Any]]) -> dict[str, list[Any]]:
    """Rows as columns (every key of any row; missing values NaN), for a DataFrame/CSV."""
    rows = list(rows)
    keys: list[str] = []
    for r in rows:
        keys.extend(k for k in r if k not in keys)
    return {k: [r.get(k, math.nan) for r in rows] for k in keys}


def cells(rows: Sequence[dict[str, Any]], engine: str, metric: str | None = None):
    """{scenario: {controller: Interval}} of one engine's ``metric`` (default: each
    scenario's headline); a failed run counts as 'never'."""
    vals: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        if r["engine"] != engine:
            continue
        key = metric or HEADLINE[r["kind"]]
        v = r.get(key, math.nan) if r["status"] == "ok" else math.nan
        vals.setdefault(r["scenario"], {}).setdefault(r["controller"], []).append(float(v))
    return {s: {c: mean_ci(v) for c, v in d.items()} for s, d in vals.items()}


def summarise(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per engine × scenario × controller × metric: n, never (runs without a
    value), mean, the 95 % t-interval's lo and hi, the unit, and the cell's rank on the
    headline (ranks only where intervals separate: :func:`.stats.rank`)."""
    metrics = [k for k in UNITS if any(k in r for r in rows) and k not in ("mass", "mu_scale")]
    kinds = {r["scenario"]: r["kind"] for r in rows}
    out = []
    for engine in dict.fromkeys(r["engine"] for r in rows):
        ranks = {s: rank(d) for s, d in cells(rows, engine).items()}
        for m in metrics:
            for s, d in cells(rows, engine, m).items():
                if all(iv.never == iv.n for iv in d.values()) and m not in (HEADLINE[kinds[s]],):
                    continue  # a metric this scenario's kind does not have
                for c, iv in d.items():
                    out.append({
                        "engine": engine, "scenario": s, "kind": kinds[s], "controller": c,
                        "metric": m, "unit": UNITS[m], "n": iv.n, "never": iv.never,
                        "mean": iv.mean, "ci_lo": iv.lo, "ci_hi": iv.hi,
                        "headline": m == HEADLINE[kinds[s]], "rank": ranks[s][c],
                    })  # fmt: skip
    return out


def _fmt(iv: Interval, unit: str) -> str:
    if iv.never:
        return f"never ({iv.never}/{iv.n})"
    return f"{iv.mean:.3g} ± {iv.half:.2g}{unit}"


def markdown_table(rows: Sequence[dict[str, Any]], engine: str) -> str:
    """Controllers × scenarios of one engine: the headline's mean ± the 95 % CI's half
    width (time to the scenario's distance [s], or stopping distance / ideal [×]) and, in
    brackets, the rank where the CIs separate."""
    data = cells(rows, engine)
    names = sorted(data)
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    kinds = {r["scenario"]: r["kind"] for r in rows}
    ranks = {s: rank(d) for s, d in data.items()}
    lines = ["| controller | " + " | ".join(names) + " |", "|" + "---|" * (len(names) + 1)]
    for label in labels:
        out = []
        for n in names:
            iv = data[n].get(label)
            if iv is None:
                out.append("—")
                continue
            unit = " s" if HEADLINE[kinds[n]] == "time_to" else "×"
            out.append(f"{_fmt(iv, unit)} [{ranks[n][label]}]")
        lines.append(f"| {label} | " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"


def plot_benchmark(rows: Sequence[dict[str, Any]], engine: str, ax=None):
    """Heat map of the headline's mean per controller × scenario of one engine, over the
    scenario's best mean (1 = the best; grey: not applicable; dark: never), each cell
    labelled with its value and rank."""
    import matplotlib.pyplot as plt

    data = cells(rows, engine)
    names = sorted(data)
    labels = list(dict.fromkeys(r["controller"] for r in rows if r["engine"] == engine))
    grid = np.full((len(labels), len(names)), np.nan)
    ranks = {s: rank(d) for s, d in data.items()}
    for j, n in enumerate(names):
        for label, iv in data[n].items():
            grid[labels.index(label), j] = iv.mean
    finite = np.where(np.isfinite(grid), grid, np.nan)
    best = np.nanmin(finite, axis=0) if np.isfinite(finite).any() else np.ones(len(names))
    rel = grid / best
    if ax is None:
        fig, ax = plt.subplots(figsize=(1.1 * len(names) + 3, 0.45 * len(labels) + 2))
    else:
        fig = ax.figure
    shown = np.where(np.isinf(rel), np.nan, rel)
    im = ax.imshow(np.ma.masked_invalid(shown), cmap="YlOrRd", vmin=1.0, aspect="auto")
    ax.set_xticks(range(len(names)), names, rotation=35, ha="right", fontsize=8)
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    for i, label in enumerate(labels):
        for j, n in enumerate(names):
            if np.isinf(rel[i, j]):
                ax.text(j, i, "never", ha="center", va="center", fontsize=7)
            elif np.isfinite(rel[i, j]):
                ax.text(j, i, f"{rel[i, j]:.3g}\n[{ranks[n][label]}]", ha="center",
                        va="center", fontsize=6)  # fmt: skip
    fig.colorbar(im, ax=ax, label="× the best mean in its scenario")
    ax.set_title(f"{engine}: time to distance / stop ÷ ideal (mean of runs); [rank]", fontsize=9)
    fig.tight_layout()
    return fig


def _verdict(a: Interval, b: Interval) -> str:
    if not separated(a, b):
        return "CIs overlap"
    return "better" if a.mean < b.mean else "worse"


def what_wins_where(rows: Sequence[dict[str, Any]], engine: str) -> str:
    """The computed "what wins where" section of one engine: each scenario's rank-1
    controllers and, for the issue's claims, TCS vs no control on the launches, ABS vs the
    locked wheel on the braking runs, and es against the controllers tuned for the nominal
    road (separated CIs only count)."""
    data = cells(rows, engine)
    kinds = {r["scenario"]: r["kind"] for r in rows}
    lines = [f"#### {engine}", ""]
    for s in sorted(data):
        d = data[s]
        r = rank(d)
        best = sorted((c for c in d if r[c] == 1), key=lambda c: d[c].mean)
        lines.append(f"- **{s}**: rank 1: {', '.join(best)} ({_fmt(d[best[0]], '')})")
        claim, base = ("tcs", "accelerate") if kinds[s] == "accelerate" else ("abs", "brake")
        if claim in d and BASELINES[base] in d:
            lines.append(
                f"  - {claim} vs {BASELINES[base]}: {_fmt(d[claim], '')} vs "
                f"{_fmt(d[BASELINES[base]], '')}: {_verdict(d[claim], d[BASELINES[base]])}"
            )
        if "es" in d:
            for c in _NOMINAL:
                if c in d:
                    lines.append(f"  - es vs {c}: {_verdict(d['es'], d[c])}")
    return "\n".join(lines) + "\n"
