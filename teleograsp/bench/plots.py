"""PNG plots with 95% Wilson intervals as error bars: success per category (per method) and
success vs number of demonstrations."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from teleograsp.bench.metrics import (  # noqa: E402
    OVERALL,
    MethodSummary,
    demos_method,
    parse_demos_method,
)
from teleograsp.bench.tables import KIND_LABELS, PAPER_RULES_HEADING  # noqa: E402


def _rate_err(s: MethodSummary | None, group: str) -> tuple[float, float, float]:
    """(rate, rate - lo, hi - rate) in percent; NaN where there is no attempt."""
    if s is None or group not in s.attempt or not s.attempt[group].total:
        return float("nan"), 0.0, 0.0
    r = s.attempt[group]
    lo, hi = r.interval()
    return 100 * r.rate, 100 * max(0.0, r.rate - lo), 100 * max(0.0, hi - r.rate)


def plot_categories(summaries: dict[str, MethodSummary], categories: Sequence[str],
                    methods: Sequence[str], path: Path, title: str) -> Path:
    """Grouped bars: attempt-centric success per category (and overall), one bar per method,
    with the 95% Wilson interval as an error bar."""
    groups = [*categories, OVERALL]
    fig, ax = plt.subplots(figsize=(1.6 * len(groups) + 2, 3.8), dpi=110)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(groups))
    for i, m in enumerate(methods):
        vals = np.array([_rate_err(summaries.get(m), g) for g in groups]).reshape(-1, 3)
        ax.bar(x + (i - (len(methods) - 1) / 2) * width, vals[:, 0], width, label=m,
               yerr=vals[:, 1:].T, capsize=2, error_kw={"elinewidth": 0.8})
    ax.set_xticks(x, [KIND_LABELS.get(g, g) for g in groups])
    ax.set_ylim(0, 105)
    ax.set_ylabel("attempt-centric success (%)")
    ax.set_title(title + " (bars: 95% Wilson interval)", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _demos_panel(ax: plt.Axes, summaries: dict[str, MethodSummary], kinds: Sequence[str],
                 only: Sequence[int] | None, paper: bool, title: str) -> None:
    parsed = {m: p for m in summaries if (p := parse_demos_method(m)) and p.paper == paper
              and (only is None or p.num_demos in only)}
    counts = sorted({p.num_demos for p in parsed.values() if not p.seen})
    seen = sorted({p.num_demos for p in parsed.values() if p.seen})
    groups = [*kinds, OVERALL]
    step = 0.06
    for i, kind in enumerate(groups):
        dx = (i - (len(groups) - 1) / 2) * step
        vals = np.array([_rate_err(summaries.get(demos_method(k, False, paper)), kind)
                         for k in counts]).reshape(-1, 3)
        line = ax.errorbar(np.array(counts, float) + dx, vals[:, 0], yerr=vals[:, 1:].T,
                           marker="o", capsize=2, label=KIND_LABELS.get(kind, kind),
                           linewidth=2.5 if kind == OVERALL else 1.2)
        if seen:
            sv = np.array([_rate_err(summaries.get(demos_method(k, True, paper)), kind)
                           for k in seen]).reshape(-1, 3)
            ax.errorbar(np.array(seen, float) + dx + 0.4, sv[:, 0], yerr=sv[:, 1:].T,
                        marker="s", mfc="none", linestyle="none", capsize=2,
                        color=line[0].get_color())
    ax.set_xticks(counts)
    ax.set_xlabel("demonstrations per kind (hollow squares: tested on the demonstrated "
                  "instance)" if seen else "demonstrations per kind", fontsize=8)
    ax.set_ylabel("success per trial (%)")
    ax.set_ylim(-5, 105)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)


def plot_demos(summaries: dict[str, MethodSummary], kinds: Sequence[str],
               counts: Sequence[int] | None, path: Path) -> Path:
    """Lines: success vs number of demonstrations on never-demonstrated instances, one line
    per hard kind, with 95% Wilson intervals; the demonstrated-instance trials as hollow
    markers; a second panel for ``/paper`` methods when present.

    ``counts``: only these demonstration counts (None: every count present).
    """
    paper = any((p := parse_demos_method(m)) is not None and p.paper for m in summaries)
    panels = [(False, "Table II: success vs demonstrations")]
    if paper:
        panels.append((True, f"Table II, {PAPER_RULES_HEADING}"))
    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 3.9), dpi=110,
                             squeeze=False)
    for ax, (is_paper, title) in zip(axes[0], panels):
        _demos_panel(ax, summaries, kinds, counts, is_paper, title)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
