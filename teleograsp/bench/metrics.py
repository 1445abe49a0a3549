"""Success metrics of the paper, per category and overall, with 95% Wilson intervals, plus
timing summaries.

Attempt-centric success = successful attempts / executed attempts (every executed grasp,
including grasps on no object: a false detection or the table).
Object-centric success = objects picked within their first two attempts / objects placed (the
paper's definition; an object never attempted counts as not picked).
"""

from __future__ import annotations

import math
import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from teleograsp.bench.records import FAILURE_GROUPS, AttemptRecord, TrialRecord, failure_group

OVERALL = "overall"
NO_OBJECT = "no object"  # failure-table label of attempts whose grasp was on no object
STAGES = ("capture", "segmentation", "grasp", "encoder", "planning", "execution")
Z95 = 1.96  # normal quantile of a two-sided 95% interval
OBJECT_CENTRIC_ATTEMPTS = 2  # an object counts as picked if picked within this many attempts
PAPER_RULES_SUFFIX = "/paper"  # method-name suffix of a `--rules paper` run
SEEN_SUFFIX = "-seen"  # Table II method-name suffix: tested on the demonstrated instance


def wilson_interval(hits: int, total: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``hits / total``.

    Args:
        hits: successes, 0 <= hits <= total.
        total: trials; 0 gives ``(nan, nan)``.
        z: normal quantile (1.96: 95%).

    Returns:
        ``(lo, hi)`` as fractions in [0, 1].
    """
    if total <= 0:
        return float("nan"), float("nan")
    p = hits / total
    z2n = z * z / total
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / total + z2n / (4.0 * total))
    # the bounds hold p exactly at 0 and 1 (rounding would put p a hair outside)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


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

    def interval(self, z: float = Z95) -> tuple[float, float]:
        """The 95% Wilson score interval ``(lo, hi)`` (fractions; NaN when total is 0)."""
        return wilson_interval(self.hits, self.total, z)

    def fmt(self) -> str:
        """``74.0% (74/100, 64.6–81.6)``: rate, counts and 95% interval in percent."""
        if not self.total:
            return "n/a"
        lo, hi = self.interval()
        return (f"{100 * self.rate:.1f}% ({self.hits}/{self.total}, "
                f"{100 * lo:.1f}–{100 * hi:.1f})")

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON form: hits, total, rate, lo, hi (None where there is no attempt)."""
        lo, hi = self.interval()
        return {"hits": self.hits, "total": self.total, "rate": _num(self.rate),
                "lo": _num(lo), "hi": _num(hi)}


def _num(x: float) -> float | None:
    return None if math.isnan(x) else x


@dataclass
class MethodSummary:
    """Success and failure counts of one method, per group and overall.

    Attributes:
        failures: failure code -> count (every failed attempt and every object never
            attempted; per trial in Tables II/III).
        failure_categories: failure code -> counts of the categories it hit (``NO_OBJECT``
            for grasps on no object).
        failure_types: failure code -> counts of the object types it hit.
    """

    method: str
    attempt: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    object: dict[str, Rate] = field(default_factory=lambda: defaultdict(Rate))
    failures: Counter = field(default_factory=Counter)
    failure_groups: Counter = field(default_factory=Counter)
    failure_categories: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    failure_types: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    trials: int = 0

    def count_failure(self, a: AttemptRecord, object_type: str) -> None:
        self.failures[a.failure] += 1
        self.failure_groups[failure_group(a.failure)] += 1
        self.failure_categories[a.failure][a.category or NO_OBJECT] += 1
        self.failure_types[a.failure][object_type or NO_OBJECT] += 1


def _trial_outcome(rec: TrialRecord) -> AttemptRecord | None:
    """The one attempt a per-trial table scores: the first executed grasp (the product's
    top-ranked one), else the first reason no grasp ran; None when the trial crashed."""
    counted = [a for a in rec.attempts if a.failure != "crashed"]
    executed = [a for a in counted if a.attempted]
    if executed:
        return executed[0]
    return counted[0] if counted else None


def _group(rec: TrialRecord, key: str, a: AttemptRecord | None = None,
           obj: dict | None = None) -> str:
    """The group an attempt (or a placed object) counts in besides overall ("" for none)."""
    if key == "kind":
        return str(rec.info.get("kind", ""))
    if a is not None:
        return str(getattr(a, key))
    obj = obj or {}
    return str(obj.get("name" if key == "object_name" else key, ""))


def summarize(records: Iterable[TrialRecord], key: str = "category",
              per_trial: bool = False) -> dict[str, MethodSummary]:
    """Summaries by method.

    Args:
        records: trial records (any experiments; usually one).
        key: attempt field to group by besides overall: ``category`` or ``object_name``, or
            ``kind`` (the trial's ``info["kind"]``, the hard-object kind of Tables II/III).
            Attempts on no object count in overall only (and in ``kind``, their trial's kind).
        per_trial: one outcome per trial (Tables II and III): the first executed grasp, or, if
            none ran (no detection, no grasp proposed), a failure; so the rate is successes /
            trials. A crashed trial counts as a ``crashed`` failure but in no rate.
    """
    out: dict[str, MethodSummary] = {}
    for rec in records:
        s = out.setdefault(rec.method, MethodSummary(rec.method))
        s.trials += 1
        types = {str(o["name"]): str(o.get("type", o["name"])) for o in rec.objects}

        if per_trial:
            a = _trial_outcome(rec)
            if a is None:
                for c in rec.attempts[:1]:
                    s.count_failure(c, types.get(c.object_name, ""))
            else:
                s.attempt[OVERALL].add(a.success)
                if g := _group(rec, key, a):
                    s.attempt[g].add(a.success)
                if not a.success:
                    s.count_failure(a, types.get(a.object_name, ""))
        else:
            for a in rec.attempts:
                if a.attempted:
                    s.attempt[OVERALL].add(a.success)
                    if g := _group(rec, key, a):
                        s.attempt[g].add(a.success)
                if not a.success:
                    s.count_failure(a, types.get(a.object_name, ""))
        picked = {a.object_name for a in rec.attempts if a.success and a.object_name
                  and a.attempt <= OBJECT_CENTRIC_ATTEMPTS}
        for obj in rec.objects:
            hit = obj["name"] in picked
            s.object[OVERALL].add(hit)
            if g := _group(rec, key, obj=obj):
                s.object[g].add(hit)
    return out


def dominant_failure(summary: MethodSummary) -> str:
    """The failure group with the most counts ("none" when nothing failed)."""
    counts = {g: summary.failure_groups.get(g, 0) for g in FAILURE_GROUPS}
    best = max(counts, key=lambda g: counts[g])
    return best if counts[best] else "none"


@dataclass(frozen=True)
class DemosMethod:
    """What a Table II method name means: ``demos-{k}[-seen][/paper]``.

    Attributes:
        num_demos: demonstrations per hard kind.
        seen: tested on the demonstrated instance (else on never-demonstrated ones).
        paper: run with ``--rules paper`` (no size/proportion gate).
    """

    num_demos: int
    seen: bool
    paper: bool


_DEMOS_RE = re.compile(r"^demos-(\d+)(-seen)?(/paper)?$")


def parse_demos_method(method: str) -> DemosMethod | None:
    """``demos-3-seen/paper`` -> ``DemosMethod(3, True, True)``; None if not a Table II name."""
    m = _DEMOS_RE.match(method)
    if m is None:
        return None
    return DemosMethod(int(m.group(1)), m.group(2) is not None, m.group(3) is not None)


def demos_method(num_demos: int, seen: bool = False, paper: bool = False) -> str:
    """The inverse of :func:`parse_demos_method`."""
    return (f"demos-{num_demos}{SEEN_SUFFIX if seen else ''}"
            f"{PAPER_RULES_SUFFIX if paper else ''}")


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
