"""Markdown tables laid out like the paper's Tables I, II and III, the failure and timing
tables, and the paper's own figures (the one place they are written down)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from teleograsp.bench.metrics import (
    NO_OBJECT,
    OVERALL,
    PAPER_RULES_SUFFIX,
    STAGES,
    MethodSummary,
    TimingSummary,
    demos_method,
    dominant_failure,
    parse_demos_method,
)
from teleograsp.bench.records import FAILURE_GROUPS, failure_group

# The paper's figures (real xArm6, about 200 objects in 78 categories), percent.
# Table I, per category and overall: method -> group -> (attempt-centric, object-centric).
PAPER_TABLE1: dict[str, dict[str, tuple[float, float]]] = {
    "ours": {"hardware": (78.0, 97.7), "ragdoll": (100.0, 100.0), "toy": (82.0, 100.0),
             "food": (85.8, 95.4), "household": (59.5, 95.0), OVERALL: (78.2, 98.2)},
    "ours+demos": {"hardware": (89.3, 100.0), "ragdoll": (100.0, 100.0), "toy": (84.3, 100.0),
                   "food": (86.3, 95.4), "household": (65.0, 100.0), OVERALL: (81.9, 98.7)},
}
# Table II (attempt-centric, 10 trials per cell): hard kind -> demonstrations -> success. Its
# "All" row (78.2 / 80.6 / 81.2 / 81.9) is over all objects, so it is no hard-object figure.
PAPER_TABLE2: dict[str, dict[int, float]] = {
    "plate": {0: 0.0, 1: 70.0, 2: 90.0, 3: 90.0},
    "bowl": {0: 20.0, 1: 70.0, 2: 90.0, 3: 90.0},
    "mustard_bottle": {0: 50.0, 1: 40.0, 2: 50.0, 3: 60.0},
    "screw": {0: 20.0, 1: 90.0, 2: 90.0, 3: 90.0},
    "screwdriver": {0: 50.0, 1: 90.0, 2: 90.0, 3: 90.0},
}
PAPER_TABLE2_ALL: dict[int, float] = {0: 78.2, 1: 80.6, 2: 81.2, 3: 81.9}  # all objects
# Table III (attempt-centric over all objects, 3 demonstrations): encoder input -> success.
PAPER_TABLE3: dict[str, float] = {"none": 78.2, "pointcloud": 81.9, "rgb": 79.6, "rgbd": 80.6}
PAPER_PLANNING_S = 2.9  # mean trajectory planning time per grasp, s

KIND_LABELS: dict[str, str] = {"plate": "plates", "bowl": "bowls",
                               "mustard_bottle": "mustard bottle", "screw": "small screws",
                               "screwdriver": "small screwdrivers"}
METHOD_LABELS: dict[str, str] = {
    "ours": "`ours` (initial 4-DoF grasp, no labels)",
    "ours+demos": "`ours+demos` (after the demonstrations of each hard kind)",
    "ours+demos/paper": "`ours+demos/paper` (the same, paper rules: no size/proportion gate)",
    "centroid": "`centroid` baseline (top-down at the mask centroid, yaw 0)",
    "oracle-topdown": "`oracle-topdown` (reads the true object pose: an upper reference)",
}
PAPER_RULES_HEADING = "paper rules (no size/proportion gate)"
SEEN_LABEL = "demonstrated instance"


def _pct(summary: MethodSummary | None, which: str, group: str) -> str:
    if summary is None:
        return "n/a"
    rates = summary.attempt if which == "attempt" else summary.object
    return rates[group].fmt() if group in rates else "n/a"


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _head(cells: Sequence[str]) -> list[str]:
    return [_row(cells), _row(["---"] * len(cells))]


def _demos_label(k: int) -> str:
    return f"{k} demo{'s' if k != 1 else ''}"


def _paper_pct(x: float) -> str:
    return f"{x:.1f}%"


def table_normal(summaries: dict[str, MethodSummary], categories: Sequence[str],
                 methods: Sequence[str], paper: bool = True) -> str:
    """Table I: attempt- and object-centric success per category and overall, per method,
    then (``paper``) the paper's figures for the methods it reports, below the twin's."""
    cols = [*categories, OVERALL]
    lines = _head(["method", "metric", *cols])
    for m in methods:
        s = summaries.get(m)
        for which, label in (("attempt", "attempt-centric"), ("object", "object-centric")):
            lines.append(_row([m, label, *(_pct(s, which, c) for c in cols)]))
    if paper:
        for m, groups in PAPER_TABLE1.items():
            if m not in methods:
                continue
            for i, label in enumerate(("attempt-centric", "object-centric")):
                lines.append(_row([f"paper (real arm): {m}", label,
                                   *(_paper_pct(groups[c][i]) if c in groups else "n/a"
                                     for c in cols)]))
    return "\n".join(lines)


def demos_columns(summaries: Iterable[str], paper: bool = False) -> list[tuple[str, str]]:
    """Table II's columns ``(header, method)``: 0/1/2/3/5 demos on never-demonstrated
    instances, then the counts tested on the demonstrated instance (of ``paper`` rules or not)."""
    parsed = [(m, p) for m in summaries if (p := parse_demos_method(m)) and p.paper == paper]
    transfer = sorted(p.num_demos for _, p in parsed if not p.seen)
    seen = sorted(p.num_demos for _, p in parsed if p.seen)
    return ([(_demos_label(k), demos_method(k, False, paper)) for k in transfer]
            + [(f"{_demos_label(k)}, {SEEN_LABEL}", demos_method(k, True, paper))
               for k in seen])


def table_demos(summaries: dict[str, MethodSummary], kinds: Sequence[str],
                counts: Sequence[int] | None = None, paper: bool = False) -> str:
    """Table II: success per hard kind (rows, then overall) for each number of
    demonstrations on never-demonstrated instances, then on the demonstrated instance.

    Args:
        summaries: per-trial summaries keyed by ``demos-{k}[-seen][/paper]``.
        kinds: the hard kinds (rows).
        counts: only these demonstration counts (default: every count present).
        paper: the ``/paper`` methods (``--rules paper``) instead of the default rules.
    """
    cols = [(h, m) for h, m in demos_columns(summaries, paper)
            if counts is None or (p := parse_demos_method(m)) is not None
            and p.num_demos in counts]
    lines = _head(["object", *(h for h, _ in cols)])
    for kind in [*kinds, OVERALL]:
        lines.append(_row([KIND_LABELS.get(kind, kind),
                           *(_pct(summaries.get(m), "attempt", kind) for _, m in cols)]))
    return "\n".join(lines)


def table_demos_paper(kinds: Sequence[str]) -> str:
    """The paper's Table II for the hard kinds present (real arm, 10 trials per cell)."""
    counts = sorted({k for v in PAPER_TABLE2.values() for k in v})
    lines = _head(["object (paper, real arm)", *(_demos_label(k) for k in counts)])
    for kind in kinds:
        if kind in PAPER_TABLE2:
            lines.append(_row([KIND_LABELS.get(kind, kind),
                               *(_paper_pct(PAPER_TABLE2[kind][k]) for k in counts)]))
    return "\n".join(lines)


def has_paper_rules(summaries: Iterable[str]) -> bool:
    return any(m.endswith(PAPER_RULES_SUFFIX) for m in summaries)


def table_ablation(summaries: dict[str, MethodSummary], kinds: Sequence[str],
                   inputs: Sequence[str]) -> str:
    """Table III: attempt-centric success per contrastive-model input (3 demonstrations)."""
    cols = [*kinds, OVERALL]
    lines = _head(["input", *(KIND_LABELS.get(c, c) for c in cols)])
    for name in inputs:
        s = summaries.get(f"ablation-{name}")
        lines.append(_row([name, *(_pct(s, "attempt", c) for c in cols)]))
    return "\n".join(lines)


def table_failures(summaries: dict[str, MethodSummary]) -> str:
    """Failure counts per group and the dominant one, per method."""
    lines = _head(["method", *FAILURE_GROUPS, "dominant", "codes"])
    for m, s in summaries.items():
        codes = ", ".join(f"{k}: {v}" for k, v in sorted(s.failures.items())) or "-"
        lines.append(_row([m, *(str(s.failure_groups.get(g, 0)) for g in FAILURE_GROUPS),
                           dominant_failure(s), codes]))
    return "\n".join(lines)


def _top(counts: dict[str, int], n: int, more: bool = True) -> str:
    """The ``n`` largest counts as ``name count, ...`` (``+k more`` for the rest)."""
    items = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    rest = len(items) - n
    text = ", ".join(f"{k} {v}" for k, v in items[:n])
    return text + (f", +{rest} more" if more and rest > 0 else "")


def table_failure_codes(summaries: dict[str, MethodSummary], top: int = 3) -> str:
    """Per method and failure code: its group, count, the categories it hit (``no object``
    for grasps on no object) and the object types it hit most."""
    lines = _head(["method", "failure", "group", "count", "categories", "top object types"])
    for m, s in summaries.items():
        codes = sorted(s.failures.items(), key=lambda kv: (-kv[1], kv[0]))
        if not codes:
            lines.append(_row([m, "-", "-", "0", "-", "-"]))
        for code, n in codes:
            lines.append(_row([m, code, failure_group(code), str(n),
                               _top(s.failure_categories.get(code, {}), 6),
                               _top(s.failure_types.get(code, {}), top)]))
    return "\n".join(lines)


def failure_sentences(summaries: dict[str, MethodSummary]) -> str:
    """One line per method: failed attempts, the dominant group and its largest code."""
    out = []
    for m, s in summaries.items():
        total = sum(s.failures.values())
        dom = dominant_failure(s)
        if dom == "none":
            out.append(f"- `{m}`: no failures.")
            continue
        codes = {c: n for c, n in s.failures.items() if failure_group(c) == dom}
        code = max(codes, key=lambda c: (codes[c], c))
        cats = s.failure_categories.get(code, {})
        where = f" (mostly {_top(cats, 2, more=False)})" if cats else ""
        no_obj = sum(c.get(NO_OBJECT, 0) for c in s.failure_categories.values())
        extra = f"; {no_obj} on no object" if no_obj else ""
        out.append(f"- `{m}`: {total} failure{'s' if total != 1 else ''}; dominant group **{dom}** "
                   f"({s.failure_groups[dom]}), largest code `{code}` {codes[code]}{where}"
                   f"{extra}.")
    return "\n".join(out)


def _fmt_num(x: float, spec: str) -> str:
    return "n/a" if math.isnan(x) else format(x, spec)


def table_timing(timings: dict[str, TimingSummary]) -> str:
    """Mean wall milliseconds per stage per attempt, sim seconds and picks per hour."""
    lines = _head(["method", *(f"{s} (ms)" for s in STAGES), "sim s / attempt",
                   "picks / h (sim)"])
    for m, t in timings.items():
        ms = [_fmt_num(1000 * t.stage_mean[s], ".1f") for s in STAGES]
        lines.append(_row([m, *ms, _fmt_num(t.sim_time_per_attempt, ".2f"),
                           _fmt_num(t.picks_per_hour_sim, ".0f")]))
    return "\n".join(lines)


def headline_normal(summaries: dict[str, MethodSummary], methods: Sequence[str],
                    title: str) -> str:
    """README's Table I: overall attempt- and object-centric success per method, with the
    paper's all-object figures beside the methods it reports."""
    lines = _head([title, "attempt-centric", "object-centric", "paper (real arm)"])
    for m in methods:
        s = summaries.get(m)
        paper = PAPER_TABLE1.get(m.removesuffix(PAPER_RULES_SUFFIX), {}).get(OVERALL)
        lines.append(_row([METHOD_LABELS.get(m, f"`{m}`"), _pct(s, "attempt", OVERALL),
                           _pct(s, "object", OVERALL),
                           "" if paper is None else f"{paper[0]:.1f}% / {paper[1]:.1f}%"]))
    return "\n".join(lines)


def headline_demos(summaries: dict[str, MethodSummary], kinds: Sequence[str], title: str,
                   paper_rules: bool = False) -> str:
    """README's Table II: :func:`table_demos` with the paper's 0 -> 3 figures per kind."""
    cols = demos_columns(summaries, paper_rules)
    lines = _head([title, *(h for h, _ in cols), "paper 0 → 3"])
    for kind in [*kinds, OVERALL]:
        p = PAPER_TABLE2.get(kind)
        lines.append(_row([KIND_LABELS.get(kind, kind),
                           *(_pct(summaries.get(m), "attempt", kind) for _, m in cols),
                           "" if p is None else f"{p[0]:.0f} → {p[3]:.0f}%"]))
    return "\n".join(lines)
