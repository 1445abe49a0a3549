"""Markdown tables laid out like the paper's Tables I, II and III, plus the timing table."""

from __future__ import annotations

from collections.abc import Sequence

from grasping.bench.metrics import OVERALL, STAGES, MethodSummary, TimingSummary, dominant_failure
from grasping.bench.records import FAILURE_GROUPS


def _pct(summary: MethodSummary | None, which: str, group: str) -> str:
    if summary is None:
        return "n/a"
    rates = summary.attempt if which == "attempt" else summary.object
    return rates[group].fmt() if group in rates else "n/a"


def _row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def table_normal(summaries: dict[str, MethodSummary], categories: Sequence[str],
                 methods: Sequence[str]) -> str:
    """Table I: attempt- and object-centric success per category and overall, per method."""
    cols = [*categories, OVERALL]
    lines = [_row(["method", "metric", *cols]), _row(["---"] * (len(cols) + 2))]
    for m in methods:
        s = summaries.get(m)
        for which, label in (("attempt", "attempt-centric"), ("object", "object-centric")):
            lines.append(_row([m, label, *(_pct(s, which, c) for c in cols)]))
    return "\n".join(lines)


def table_demos(summaries: dict[str, MethodSummary], kinds: Sequence[str],
                counts: Sequence[int]) -> str:
    """Table II: attempt-centric success per hard object (rows) after 0..3 demos (columns)."""
    head = [f"{k} demo{'s' if k != 1 else ''}" for k in counts]
    lines = [_row(["object", *head]), _row(["---"] * (len(head) + 1))]
    for kind in [*kinds, OVERALL]:
        lines.append(_row([kind, *(_pct(summaries.get(f"demos-{k}"), "attempt", kind)
                                   for k in counts)]))
    return "\n".join(lines)


def table_ablation(summaries: dict[str, MethodSummary], kinds: Sequence[str],
                   inputs: Sequence[str]) -> str:
    """Table III: attempt-centric success per contrastive-model input (3 demonstrations)."""
    cols = [*kinds, OVERALL]
    lines = [_row(["input", *cols]), _row(["---"] * (len(cols) + 1))]
    for name in inputs:
        s = summaries.get(f"ablation-{name}")
        lines.append(_row([name, *(_pct(s, "attempt", c) for c in cols)]))
    return "\n".join(lines)


def table_failures(summaries: dict[str, MethodSummary]) -> str:
    """Failure counts per group and the dominant one, per method."""
    lines = [_row(["method", *FAILURE_GROUPS, "dominant", "codes"]),
             _row(["---"] * (len(FAILURE_GROUPS) + 3))]
    for m, s in summaries.items():
        codes = ", ".join(f"{k}: {v}" for k, v in sorted(s.failures.items())) or "-"
        lines.append(_row([m, *(str(s.failure_groups.get(g, 0)) for g in FAILURE_GROUPS),
                           dominant_failure(s), codes]))
    return "\n".join(lines)


def table_timing(timings: dict[str, TimingSummary]) -> str:
    """Mean wall milliseconds per stage per attempt, sim seconds and picks per hour."""
    lines = [_row(["method", *(f"{s} (ms)" for s in STAGES), "sim s / attempt",
                   "picks / h (sim)"]), _row(["---"] * (len(STAGES) + 3))]
    for m, t in timings.items():
        ms = [("n/a" if t.stage_mean[s] != t.stage_mean[s] else f"{1000 * t.stage_mean[s]:.1f}")
              for s in STAGES]
        lines.append(_row([m, *ms, f"{t.sim_time_per_attempt:.2f}", f"{t.picks_per_hour_sim:.0f}"]))
    return "\n".join(lines)
