"""Reports of a results store: ``results.json`` (every trial), one Markdown file per experiment
laid out like the paper's tables (plus failures and timings), and PNG plots."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from grasping.bench.config import ABLATION_INPUTS, BenchConfig
from grasping.bench.metrics import OVERALL, summarize, timing_summary
from grasping.bench.plots import plot_categories, plot_demos
from grasping.bench.store import ResultsStore, _jsonable
from grasping.bench.tables import (
    table_ablation,
    table_demos,
    table_failures,
    table_normal,
    table_timing,
)
from scenes.library import CATEGORIES

PAPER = {"normal": "paper (real xArm6): 78.2% attempt-centric without demonstrations, 81.9% "
                   "after three; AnyGrasp 93.3%.",
         "demos": "paper: plates 0 -> 90%, bowls 20 -> 90%, screws 20 -> 90%, screwdrivers "
                  "50 -> 90%, mustard 50 -> 60% (0 -> 3 demonstrations)."}


def _num(x: float) -> float | None:
    return None if math.isnan(x) else x  # NaN (no attempts) -> null


def _summary_dict(s: Any) -> dict[str, Any]:
    return {"trials": s.trials,
            "attempt": {k: {"hits": r.hits, "total": r.total, "rate": _num(r.rate)}
                        for k, r in s.attempt.items()},
            "object": {k: {"hits": r.hits, "total": r.total, "rate": _num(r.rate)}
                       for k, r in s.object.items()},
            "failures": dict(s.failures), "failure_groups": dict(s.failure_groups)}


def _kinds(records: list) -> list[str]:
    seen: list[str] = []
    for r in records:
        k = r.info.get("kind")
        if k and k not in seen:
            seen.append(k)
    return seen


def write_reports(cfg: BenchConfig, store: ResultsStore, command: str = "") -> dict[str, Path]:
    """Write every report for the experiments present in ``store`` (for ``cfg.seed``)."""
    out = Path(cfg.out)
    files: dict[str, Path] = {}
    summary: dict[str, Any] = {"command": command, "config": {
        k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()}}
    header = f"Command: `{command}`\n\n" if command else ""
    normal = store.select("normal", seed=cfg.seed)
    if normal:
        methods = [m for m in cfg.methods if any(r.method == m for r in normal)]
        cats = [c for c in CATEGORIES if any(a.category == c for r in normal for a in r.attempts)]
        sums = summarize(normal)
        times = {m: timing_summary([r for r in normal if r.method == m]) for m in methods}
        md = (f"# Table I: normal grasping (MuJoCo twin)\n\n{header}"
              f"{table_normal(sums, cats, methods)}\n\n{PAPER['normal']} `oracle-topdown` reads "
              "the true object pose: an upper reference, not a method.\n\n"
              f"## Failures\n\n{table_failures(sums)}\n\n"
              f"## Timings (mean per capture for perception stages, per attempt for planning "
              f"and execution)\n\n{_timing_table(normal, methods, times)}\n")
        files["normal_md"] = _write(out / "normal.md", md)
        files["normal_png"] = plot_categories(sums, cats, methods, out / "normal_categories.png",
                                              "Attempt-centric success per category (Table I)")
        summary["normal"] = {m: {**_summary_dict(sums[m]), "timing": _clean(asdict(times[m]))}
                             for m in methods}
    demos = store.select("demos", seed=cfg.seed)
    if demos:
        kinds = _kinds(demos)
        counts = sorted({int(r.info.get("num_demos", 0)) for r in demos})
        sums = summarize(demos, key="kind", per_trial=True)
        md = (f"# Table II: grasping after demonstrations (MuJoCo twin)\n\n{header}"
              f"Success per trial ({cfg.demo_trials} trial(s) per object and count; one attempt "
              "per trial; a trial where no grasp was proposed or the object was not detected "
              "counts as a failure).\n\n"
              f"{table_demos(sums, kinds, counts)}\n\n{PAPER['demos']}\n\n"
              f"## Failures\n\n{table_failures(sums)}\n")
        files["demos_md"] = _write(out / "demos.md", md)
        files["demos_png"] = plot_demos(sums, kinds, counts, out / "demos_vs_count.png")
        summary["demos"] = {m: _summary_dict(s) for m, s in sums.items()}
    abl = store.select("ablation", seed=cfg.seed)
    if abl:
        kinds = _kinds(abl)
        sums = summarize(abl, key="kind", per_trial=True)
        inputs = [i for i in ABLATION_INPUTS if f"ablation-{i}" in sums]
        md = (f"# Table III: contrastive-model input (3 demonstrations, MuJoCo twin)\n\n{header}"
              "Success per trial (one attempt each; no grasp = failure). `rgb`/`rgbd`: a small "
              "CNN over 64x64 crops trained with the same SimCLR recipe on crops rendered from "
              "the object library (`grasping/bench/ablation.py`).\n\n"
              f"{table_ablation(sums, kinds, inputs)}\n\n## Failures\n\n{table_failures(sums)}\n")
        files["ablation_md"] = _write(out / "ablation.md", md)
        files["ablation_png"] = plot_categories(
            sums, kinds, [f"ablation-{i}" for i in inputs], out / "ablation.png",
            "Attempt-centric success per encoder input (Table III)")
        summary["ablation"] = {m: _summary_dict(s) for m, s in sums.items()}
    dem = store.select("demonstrations", seed=cfg.seed)
    summary["demonstrations"] = [r.info for r in dem]
    summary["trials"] = [r.to_dict() for r in store if r.seed == cfg.seed]
    path = out / "results.json"
    path.write_text(json.dumps(_clean(summary), indent=1, default=_jsonable, allow_nan=False))
    files["json"] = path
    return files


def _clean(d: Any) -> Any:
    """NaN anywhere -> None (strict JSON)."""
    if isinstance(d, dict):
        return {k: _clean(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_clean(v) for v in d]
    return _num(d) if isinstance(d, float) else d


def _timing_table(records: list, methods: list[str], times: dict) -> str:
    """Stage means: perception stages per capture, planning and execution per attempt."""
    import numpy as np

    for m in methods:
        caps = [c for r in records if r.method == m for c in r.info.get("captures", [])]
        for s in ("capture", "segmentation", "grasp", "encoder"):
            vals = [c[s] for c in caps if s in c]
            times[m].stage_mean[s] = float(np.mean(vals)) if vals else float("nan")
    return table_timing(times) + (
        "\n\nSimulated time covers every motion at the xArm6's speed limits (detection pose -> "
        "pre-grasp -> grasp -> lift -> 2 s hold -> back); picks per hour = successes / "
        "simulated hours of those motions.")


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def print_summary(files: dict[str, Path]) -> None:
    for key in ("normal_md", "demos_md", "ablation_md"):
        if key in files:
            print(files[key].read_text(), file=sys.stdout)
    print(f"results: {files['json']}", file=sys.stdout)


__all__ = ["OVERALL", "print_summary", "write_reports"]
