"""report.md and report.html of one reproduction.

The Markdown is one Jinja2 template (``templates/report.md.j2``) filled with the run's
numbers by :func:`report_context`; nothing in it is typed in by hand. The HTML is that
Markdown rendered by markdown-it-py (CommonMark and its table rule) with four additions:
heading anchors (GitHub's, so the index works in both), figures as ``<figure>`` with a
caption and the PNG embedded as a data URI (the page stands alone), videos as ``<video>``,
and the claims table's rows classed by verdict (``agree``, ``approx``, ``no``) for
``templates/report.css``.
"""

from __future__ import annotations

import base64
import functools
import html
import math
import os
import platform
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
from markdown_it import MarkdownIt
from markdown_it.rules_core import StateCore
from markdown_it.token import Token
from markupsafe import Markup

from mjtraction.analysis.describing import outcome
from mjtraction.files.atomic import write_text
from mjtraction.paper.cases import OBSERVER_OVER, OBSERVER_UNDER, STEP_ABOVE, U_MAX
from mjtraction.paper.errata import count_word, errata
from mjtraction.paper.figures import VIDEO_CASES
from mjtraction.paper.proved import figure_text as proved_figure_text
from mjtraction.paper.proved import proved_context
from mjtraction.paper.records import Reproduction, fmt
from mjtraction.paper.study import settling_time

__all__ = [
    "TITLES",
    "VERDICT_CLASS",
    "render_html",
    "render_markdown",
    "report_context",
    "slug",
    "write_report",
]

TEMPLATE_PACKAGE, TEMPLATE_DIR = "mjtraction.paper", "templates"
PAGE_TITLE = "mjtraction: reproduction of Friedland"
# The report's sections (level-2 headings), in order; the index at the top lists them.
TITLES = {
    "notes": "Notes on this run",
    "claims": "Claims of the paper",
    "honest": "Honest notes",
    "errata": "Errata",
    "figures": "Figures 5-9",
    "df": "Describing function vs simulation",
    "map": "Where the observer fails: step × observer friction level",
    "pd_maps": "Stability maps at scale: law (18) over step × G2",
    "proved": "Beyond the paper: proved, predicted and simulated stability boundaries",
    "bench": "Beyond the paper: traction and braking controllers × scenarios",
    "videos": "Videos",
    "timings": "Timings",
}
# CSS class of a claims-table row and its verdict cell, by the claim's verdict.
VERDICT_CLASS = {"yes": "agree", "approximately": "approx", "no": "no", "not run": "not-run"}
VERDICT_HEADER = "agree?"  # the header of the column VERDICT_CLASS applies to


def slug(text: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _alt(text: str) -> str:
    """One line of image alt text: no brackets, and * kept literal."""
    return _caption(str(text).replace("[", "(").replace("]", ")"))


def _caption(text: str) -> str:
    """One line to go between *...* (its own * kept literal)."""
    return " ".join(str(text).replace("*", "\\*").split())


@functools.cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader(TEMPLATE_PACKAGE, TEMPLATE_DIR),
        autoescape=jinja2.select_autoescape(enabled_extensions=("html.j2",)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters.update(
        fmt=fmt, g=lambda x: f"{x:g}", cell=_cell, alt=_alt, caption=_caption, slug=slug
    )
    return env


# --------------------------------------------------------------------------- content
def _df_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    engines = rep.settings.engines
    header = ["quantity", "describing function", *[f"simulation: {e}" for e in engines]]
    rows = []
    for fr, st in rep.df.items():
        rows.append(
            [f"{fr}: critical step of (18) [m]", "— (gives amplitude, not step)"]
            + [fmt(st.critical.get(e, math.nan)) for e in engines]
        )
        rows.append(
            [f"{fr}: slip amplitude of the unstable orbit [m/s]", fmt(st.a_star)]
            + [fmt(st.amplitude.get(e, math.nan)) for e in engines]
        )
        rows.append(
            [f"{fr}: orbit frequency [rad/s]", f"{fmt(st.omega)} (eq. 21)"]
            + [fmt(2 * math.pi / st.period[e]) if e in st.period else "n/a" for e in engines]
        )
    return header, rows


def _pd_map_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    from mjtraction.studies.sweep import critical_boundary

    bounds = {e: critical_boundary(ds) for e, ds in rep.pd_maps.items()}
    header = ["G2 [1/s]", *[f"critical step, {e} [m]" for e in bounds]]
    g2 = next(iter(bounds.values()))["controller.G2"].values
    rows = []
    for i, g in enumerate(g2):
        cells = []
        for b in bounds.values():
            lo, hi = float(b["lower"].values[i]), float(b["upper"].values[i])
            cells.append(f"{fmt(lo)} to {fmt(hi)}" if math.isfinite(hi) else f"> {fmt(lo)}")
        rows.append([f"{g:g}", *cells])
    return header, rows


def _pd_map_agreement(rep: Reproduction) -> str:
    if not {"analytic", "mujoco"} <= set(rep.pd_maps):
        return ""
    from mjtraction.studies.sweep import compare_boundaries

    a, b = (rep.pd_maps[e].sortby("x_r") for e in ("analytic", "mujoco"))
    cmp = compare_boundaries(a, b)
    same = int(cmp["overlap"].values.sum())
    conv_a = (a["outcome"] == "converged").transpose("controller.G2", "x_r").values
    conv_b = (b["outcome"] == "converged").transpose("controller.G2", "x_r").values
    diff = conv_a != conv_b
    # A differing cell is "at the boundary" if the converged/failed switch of either engine
    # lies within one cell of it along the step axis.
    edge = np.zeros_like(diff)
    for conv in (conv_a, conv_b):
        switch = np.diff(conv.astype(int), axis=1) != 0
        edge[:, :-1] |= switch
        edge[:, 1:] |= switch
    at_edge = int((diff & edge).sum())
    return (
        f"The two engines' boundaries agree to the grid's resolution in {same} of "
        f"{cmp['overlap'].size} rows; {int(diff.sum())} of {diff.size} converged/failed "
        f"outcomes differ, {at_edge} of them next to a boundary. Larger maps: "
        "`mjtraction sweep` (docs/sweeps.md)."
    )


def _df_summary(rep: Reproduction) -> str:
    st = rep.df["coulomb"]
    a, p = st.amplitude.get("analytic", math.nan), st.period.get("analytic", math.nan)
    if not (math.isfinite(a) and math.isfinite(p)):
        return "no orbit was measured in this run"
    w = 2 * math.pi / p
    return (
        f"the simulated Coulomb orbit (analytic) is {abs(w / st.omega - 1):.0%} "
        f"{'slower' if w < st.omega else 'faster'} than Ω = √(G1/c) and its slip amplitude "
        f"{abs(a / st.a_star - 1):.0%} {'larger' if a > st.a_star else 'smaller'} than A*"
    )


def _errata_link(out: Path) -> str:
    errata = Path(__file__).resolve().parents[2] / "docs" / "errata.md"
    if errata.is_file():
        rel = os.path.relpath(errata, out.resolve())
        return f"[docs/errata.md]({Path(rel).as_posix()})"
    return "docs/errata.md of the mjtraction repository"


def _mujoco_c(rep: Reproduction) -> str:
    try:
        from mjtraction.engines.cartmodel import C_ONE
    except Exception:  # MuJoCo not importable: the note is moot
        return "n/a (MuJoCo did not run)"
    return f"{C_ONE:g} (J = m r²/(c − 1))"


def _outcome_text(rep: Reproduction, key: str) -> str:
    runs = rep.runs.get(key, {})
    return ", ".join(f"{e} {outcome(t)}" for e, t in runs.items()) or "not run"


def _figures(rep: Reproduction, out: Path) -> dict[str, Any]:
    """Alt text and caption of every figure this run made: {key: {src, alt, caption}}."""
    panels = (
        "five stacked time plots: position x against the command x_r, velocity v, slip "
        "velocity v_s, drive u and traction g·μ"
    )
    text: dict[str, tuple[str, str]] = {}
    for pc in rep.cases:
        got = _outcome_text(rep, pc.key)
        text[pc.key] = (
            f"{pc.figure}, {pc.title}: {panels}; outcome {got}",
            f"{pc.figure}: {pc.title}. The paper: {pc.paper_outcome}; this run: {got}.",
        )
    for fr, st in rep.df.items():
        text[f"df_{fr}"] = (
            f"Left: describing function N(A) of {fr} friction falling with slip amplitude A "
            "and crossing the stability boundary N* at A*; right: the position error of runs "
            "3 % below and above the critical step, and the slip velocity at the critical step",
            f"Describing function vs simulation, law (18), {fr}: N(A) against N* = "
            f"{fmt(st.n_star)} 1/s (crossing at A* = {fmt(st.a_star)} m/s, vertical lines: "
            "the simulated orbits' amplitudes); runs at 0.97 and 1.03 × the critical step; "
            "the slip at the critical step with ±A* dotted.",
        )
    m = rep.obs_map
    text["observer_map"] = (
        f"Grid of {m.outcomes.size} runs of law (22) with the observer, step command on the "
        "x axis and observer friction level on the y axis, each cell coloured by outcome "
        "(converged, undecided, diverged), a dashed line at the true level",
        f"Converge/diverge map of law (22) over step command × observer friction level "
        f"({m.outcomes.size} runs); the dashed line is the true friction level.",
    )
    text["pd_map"] = (
        f"Law (18) outcome over step (x axis) × G2 (y axis), one panel per engine "
        f"({', '.join(rep.pd_maps)}), with the critical-step boundary drawn in black",
        "Law (18) stability maps over step × G2, one panel per engine; the black line is "
        "the boundary along the step axis.",
    )
    text["bench"] = (
        "Heat map of the controller benchmark: controllers as rows, scenarios as columns, "
        "each cell the time to the scenario's distance or the stopping distance over the "
        "scenario's best run, lighter is better",
        "Controllers × scenarios on the MuJoCo cart: the headline metric over the best run "
        "of each scenario (1 = best; blank: the controller does not apply).",
    )
    if rep.proved:
        text["proved_map"] = proved_figure_text(rep.proved)
    return {
        key: {"src": rep.files[key].relative_to(out).as_posix(), "alt": alt, "caption": cap}
        for key, (alt, cap) in text.items()
        if key in rep.files
    }


def report_context(rep: Reproduction, out: Path, final: Path | None = None) -> dict[str, Any]:
    """The template's variables: every number and sentence the report shows.

    out: the folder the report and figures are in; final: where that folder will end up
    (for links out of it; default ``out``).
    """
    s = rep.settings
    shown = [
        k
        for k in TITLES
        if (k != "notes" or rep.notes)
        and (k != "pd_maps" or rep.pd_maps)
        and (k != "bench" or rep.bench)
        and (k != "proved" or rep.proved)
    ]
    xc = rep.df["coulomb"].critical.get("analytic", math.nan)
    t6 = rep.runs["fig6a"].get("analytic")
    fate = (
        f"{outcome(t6)} (2 % settling after {fmt(settling_time(t6), 3)} s)"
        if t6 is not None
        else "not run"
    )
    figs = _figures(rep, out)
    df_header, df_rows = _df_table(rep)
    pd_header, pd_rows = _pd_map_table(rep) if rep.pd_maps else ([], [])
    videos = []
    for k, path in rep.files.items():
        if k.startswith("video_"):
            key = k[len("video_") :]
            what = dict(VIDEO_CASES).get(key, "")
            caption = f"{key}: {what} (red gate: the command; red wheel: slip)"
            videos.append({"src": path.relative_to(out).as_posix(), "caption": caption})
    errata_list = errata()
    return {
        "titles": TITLES,
        "shown": shown,
        # the run's wall time; the phases' sum counts the background videos twice
        "total_time": rep.wall_time if math.isfinite(rep.wall_time) else None,
        "quick": s.quick,
        "engines": s.engines,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "notes": rep.notes,
        "claims": rep.claims,
        "counts": {k: sum(c.agree == k for c in rep.claims) for k in VERDICT_CLASS},
        "claim_rows": [[c.section, c.claim, c.reproduced, c.agree, c.note] for c in rep.claims],
        "xc": xc,
        "fig6_fate": fate,
        "step_above": STEP_ABOVE,
        "u_max": U_MAX,
        "observer_under": OBSERVER_UNDER,
        "observer_over": OBSERVER_OVER,
        "df_summary": _df_summary(rep),
        "mujoco_c": _mujoco_c(rep),
        "errata_link": _errata_link(final or out),
        "errata": errata_list,
        "errata_count": count_word(len(errata_list)),
        "case_figures": [figs[pc.key] for pc in rep.cases if pc.key in figs],
        "df_header": df_header,
        "df_rows": df_rows,
        "df_figures": [figs[f"df_{fr}"] for fr in rep.df if f"df_{fr}" in figs],
        "map_size": rep.obs_map.outcomes.size,
        "map_figure": figs.get("observer_map"),
        "pd_map_shape": (len(s.pd_map_steps), len(s.pd_map_G2)),
        "pd_map_figure": figs.get("pd_map"),
        "pd_header": pd_header,
        "pd_rows": pd_rows,
        "pd_summary": _pd_map_agreement(rep),
        "videos": videos,
        "timing_rows": [[k, f"{v:.1f}"] for k, v in rep.timings.items()],
        "bench_table": _bench_table(rep),
        "bench_figure": figs.get("bench"),
        "bench_runs": len(rep.bench),
        **proved_context(rep, figs, xc),
    }


def _bench_table(rep: Reproduction) -> str:
    if not rep.bench:
        return ""
    from mjtraction.studies.benchmark import markdown_table

    return markdown_table(rep.bench, "mujoco").strip()


def render_markdown(rep: Reproduction, out: Path, final: Path | None = None) -> str:
    """report.md's text (see :func:`report_context` for ``out`` and ``final``)."""
    template = _environment().get_template("report.md.j2")
    return template.render(**report_context(rep, Path(out), final and Path(final)))


# --------------------------------------------------------------------------- HTML
def _anchors(state: StateCore) -> None:
    """Give every heading the id its GitHub anchor has (the index links to them)."""
    for tok, nxt in zip(state.tokens, state.tokens[1:], strict=False):
        if tok.type == "heading_open":
            tok.attrSet("id", slug(nxt.content))


def _media(children: Sequence[Token]) -> tuple[list[Token], list[Token]] | None:
    """(media, caption) of a paragraph that starts with an image or a link to an MP4."""
    if not children:
        return None
    first = children[0]
    if first.type == "image":
        media, rest = [first], list(children[1:])
    elif first.type == "link_open" and str(first.attrGet("href") or "").endswith(".mp4"):
        src = html.escape(str(first.attrGet("href")))
        video = Token("html_inline", "", 0, content=f'<video controls src="{src}"></video>')
        media, rest = [video], list(children)  # the caption keeps the link to the file
    else:
        return None
    while rest and rest[0].type == "softbreak":
        rest.pop(0)
    return media, rest


def _figures_rule(state: StateCore) -> None:
    """A paragraph that starts with an image or video becomes <figure> + <figcaption>."""
    toks, new, i = state.tokens, [], 0
    while i < len(toks):
        tok = toks[i]
        split = None
        if tok.type == "paragraph_open" and i + 2 < len(toks) and toks[i + 1].type == "inline":
            split = _media(toks[i + 1].children or [])
        if split is None:
            new.append(tok)
            i += 1
            continue
        media, caption = split
        new += [
            Token("figure_open", "figure", 1, block=True),
            Token("inline", "", 0, children=media, block=True),
        ]
        if caption:
            new += [
                Token("figcaption_open", "figcaption", 1, block=True),
                Token("inline", "", 0, children=caption, block=True),
                Token("figcaption_close", "figcaption", -1, block=True),
            ]
        new.append(Token("figure_close", "figure", -1, block=True))
        i += 3  # paragraph_open, inline, paragraph_close
    state.tokens = new


def _verdicts_rule(state: StateCore) -> None:
    """Class the rows and verdict cells of a table with an 'agree?' column."""
    col = None
    row: Token | None = None
    j = 0
    toks = state.tokens
    for k, tok in enumerate(toks):
        if tok.type == "table_open":
            col = None
        elif tok.type == "tr_open":
            row, j = tok, 0
        elif tok.type == "th_open":
            if toks[k + 1].content.strip() == VERDICT_HEADER:
                col = j
            j += 1
        elif tok.type == "td_open":
            cls = VERDICT_CLASS.get(toks[k + 1].content.strip())
            if j == col and cls and row is not None:
                tok.attrSet("class", cls)
                row.attrSet("class", cls)
            j += 1


def _image(self, tokens: Sequence[Token], idx: int, options, env) -> str:
    """An image whose src is a file in env['root'], embedded as a data URI."""
    tok = tokens[idx]
    src = str(tok.attrGet("src") or "")
    if not re.match(r"[a-z][a-z0-9+.-]*:", src):  # a relative path, not a URL
        mime = {".png": "image/png", ".svg": "image/svg+xml"}[Path(src).suffix.lower()]
        data = base64.b64encode((Path(env["root"]) / src).read_bytes()).decode("ascii")
        tok.attrSet("src", f"data:{mime};base64,{data}")
    tok.attrSet("alt", self.renderInlineAsText(tok.children or [], options, env))
    return self.renderToken(tokens, idx, options, env)


@functools.cache
def _markdown_it() -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    md.core.ruler.push("report_anchors", _anchors)
    md.core.ruler.push("report_figures", _figures_rule)
    md.core.ruler.push("report_verdicts", _verdicts_rule)
    md.add_render_rule("image", _image)
    return md


def render_html(markdown: str, root: Path, title: str = PAGE_TITLE) -> str:
    """A standalone HTML page of the report's Markdown; images are read from ``root``."""
    body = _markdown_it().render(markdown, {"root": str(root)})
    env = _environment()
    css = env.loader.get_source(env, "report.css")[0]  # type: ignore[union-attr]
    return env.get_template("report.html.j2").render(
        title=title,
        css=Markup(css),
        body=Markup(body),
    )


def write_report(rep: Reproduction, out: Path, final: Path | None = None) -> tuple[Path, Path]:
    """report.md and report.html (figures embedded as data URIs) in ``out``.

    final: the folder ``out`` becomes once complete (links out of it are relative to it).
    """
    out = Path(out)
    text = render_markdown(rep, out, final)
    md = write_text(out / "report.md", text)
    page = write_text(out / "report.html", render_html(text, out))
    return md, page
