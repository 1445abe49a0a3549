"""Success metrics of the paper, per category and overall, plus timing summaries.

Attempt-centric success = successful attempts / attempts (executed grasps, both passes).
Object-centric success = objects picked within two attempts / objects placed.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from grasping.bench.records import FAILURE_GROUPS, TrialRecord, failure_group

OVERALL = "overall"
STAGES = ("capture", "segmentation", "grasp", "encoder", "planning", "execution")


@dataclass
class Rate:
    """``hits / total`` with the counts kept (``rate`` is NaN when total is 0)."""

    hits: int = 0
    total: int = 0

    @property
    def rate(self) -> float:
        return self.hits / self.total if self.total else float("nan")

    def add(self, hit: bool) -> None:
        self.hits += int(hit)
        self.total += 1

    def fmt(self) -> str:
        return "n/a" if not self.total else f"{100 * self.rate:.1f}% ({self.hits}/{self.total})"


@dataclass
class MethodSummary:
    """Success and failure counts of one method, per category and overall."""

    method: str
    attempt: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    object: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    failures: Counter = field(default_factory=Counter)
    failure_groups: Counter = field(default_factory=Counter)
    trials: int = 0


def summarize(records: Iterable[TrialRecord], key: str = "category",
              per_trial: bool = False) -> dict[str, MethodSummary]:
    """Summaries by method.

    Args:
        records: trial records (any experiments; usually one).
        key: attempt field to group by besides overall: ``category`` or ``object_name``, or
            ``kind`` (the trial's ``info["kind"]``, the hard-object kind of the demos experiment).
        per_trial: count every recorded attempt, also those where no grasp was executed (no
            detection, no grasp proposed: failures), so the rate is successes / trials. Used by
            Tables II and III (one attempt per trial).
    """
    out: dict[str, MethodSummary] = {}
    for rec in records:
        s = out.setdefault(rec.method, MethodSummary(rec.method))
        s.trials += 1
        picked: dict[str, tuple[bool, str]] = {}
        for a in rec.attempts:
            group = str(rec.info.get("kind", "")) if key == "kind" else str(getattr(a, key))
            if a.attempted or (per_trial and a.failure != "crashed"):
                s.attempt[OVERALL].add(a.success)
                s.attempt[group].add(a.success)
            if not a.success:
                s.failures[a.failure] += 1
                s.failure_groups[failure_group(a.failure)] += 1
            if a.object_name:
                prev = picked.get(a.object_name, (False, group))
                picked[a.object_name] = (prev[0] or a.success, group)
        for obj in rec.objects:
            name = obj["name"]
            group = str(rec.info.get("kind", "")) if key == "kind" else str(obj.get(key, ""))
            hit = picked.get(name, (False, group))[0]
            s.object[OVERALL].add(hit)
            s.object[group].add(hit)
    return out


def dominant_failure(summary: MethodSummary) -> str:
    """The failure group with the most counts ("none" when nothing failed)."""
    counts = {g: summary.failure_groups.get(g, 0) for g in FAILURE_GROUPS}
    best = max(counts, key=lambda g: counts[g])
    return best if counts[best] else "none"


@dataclass
class TimingSummary:
    """Mean wall seconds per stage per attempt, sim time and picks per hour."""

    stage_mean: dict[str, float]
    planning_mean: float
    sim_time_per_attempt: float
    picks_per_hour_sim: float
    attempts: int
    successes: int


def timing_summary(records: Sequence[TrialRecord]) -> TimingSummary:
    """Stage means over executed attempts; picks per hour = successes / simulated hours."""
    per_stage: dict[str, list[float]] = {s: [] for s in STAGES}
    sim, n, ok = 0.0, 0, 0
    for rec in records:
        for a in rec.attempts:
            if not a.attempted:
                continue
            n += 1
            ok += int(a.success)
            sim += a.sim_time
            for s in STAGES:
                if s in a.timings:
                    per_stage[s].append(float(a.timings[s]))
    means = {s: float(np.mean(v)) if v else float("nan") for s, v in per_stage.items()}
    pph = ok / (sim / 3600.0) if sim > 0 else float("nan")
    return TimingSummary(means, means["planning"], sim / n if n else float("nan"), pph, n, ok)
