"""PNG plots: success per category (per method) and success vs number of demonstrations."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from grasping.bench.metrics import OVERALL, MethodSummary  # noqa: E402


def _rate(s: MethodSummary | None, group: str) -> float:
    if s is None or group not in s.attempt:
        return float("nan")
    return s.attempt[group].rate


def plot_categories(summaries: dict[str, MethodSummary], categories: Sequence[str],
                    methods: Sequence[str], path: Path, title: str) -> Path:
    """Grouped bars: attempt-centric success per category (and overall), one bar per method."""
    groups = [*categories, OVERALL]
    fig, ax = plt.subplots(figsize=(1.4 * len(groups) + 2, 3.6), dpi=110)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(groups))
    for i, m in enumerate(methods):
        vals = [100 * _rate(summaries.get(m), g) for g in groups]
        ax.bar(x + (i - (len(methods) - 1) / 2) * width, vals, width, label=m)
    ax.set_xticks(x, groups)
    ax.set_ylim(0, 105)
    ax.set_ylabel("attempt-centric success (%)")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_demos(summaries: dict[str, MethodSummary], kinds: Sequence[str], counts: Sequence[int],
               path: Path) -> Path:
    """Lines: attempt-centric success vs number of demonstrations, one line per hard object."""
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=110)
    for kind in [*kinds, OVERALL]:
        vals = [100 * _rate(summaries.get(f"demos-{k}"), kind) for k in counts]
        ax.plot(list(counts), vals, marker="o", label=kind,
                linewidth=2.5 if kind == OVERALL else 1.2)
    ax.set_xticks(list(counts))
    ax.set_xlabel("demonstrations per object")
    ax.set_ylabel("attempt-centric success (%)")
    ax.set_ylim(-5, 105)
    ax.set_title("Success vs number of demonstrations (Table II)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
