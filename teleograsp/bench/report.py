"""Reports of a results store, all computed from its trial records: ``results.json`` (summaries
and every trial), one Markdown file per experiment laid out like the paper's tables,
``README.md`` (setup, tables, failure analysis, timings, seeds, the commands that made it) and
PNG plots. :func:`write_reports_from` needs only the store, so ``grasping bench report``
regenerates everything without running a trial."""

from __future__ import annotations

import json
import math
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scenes.library import CATEGORIES
from teleograsp.bench.metrics import (
    OBJECT_CENTRIC_ATTEMPTS,
    OVERALL,
    MethodSummary,
    TimingSummary,
    dominant_failure,
    parse_demos_method,
    summarize,
    timing_summary,
)
from teleograsp.bench.plots import plot_categories, plot_demos
from teleograsp.bench.records import TrialRecord
from teleograsp.bench.store import ResultsStore, _jsonable
from teleograsp.bench.tables import (
    PAPER_PLANNING_S,
    PAPER_RULES_HEADING,
    PAPER_TABLE2_ALL,
    PAPER_TABLE3,
    failure_sentences,
    has_paper_rules,
    headline_demos,
    headline_normal,
    table_ablation,
    table_demos,
    table_demos_paper,
    table_failure_codes,
    table_failures,
    table_normal,
    table_timing,
)
from teleograsp.core.errors import InvalidInputError

TUNING_SEEDS: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 7)  # seeds the method was tuned or checked on
RUNS_FILE = "commands.jsonl"  # one line per `grasping bench` run into the folder (cli.py)
NORMAL_ORDER = ("ours", "ours+demos", "ours+demos/paper", "centroid", "oracle-topdown")
ABLATION_ORDER = ("pointcloud", "rgb", "rgbd")

# How the trials run, in words (the figures beside them come from the records).
SETUP_NORMAL = (
    "Random library objects at random resting poses and yaws on the table, inside the wrist "
    "camera's view. One picture from the detection pose (camera 0.45 m above the table); the "
    "method proposes its detections and grasps, ranked as the product ranks them, and every "
    "proposed grasp is executed in that order with the product's `execute_pick` (pre-grasp "
    "0.15 m back along the approach, descend, close, lift, 2 s hold). Only after an attempt "
    "does ground truth say which object, if any, the grasp was on and whether it was lifted "
    "and held; a grasp on a fragment of an object counts as an attempt on that object, a "
    "grasp on no object (a false detection, the table) as a failed attempt. Picked objects "
    "leave the scene; the arm re-captures and goes on with the objects left.")
SETUP_SCORING = (
    "Success: the object's lowest point at least 10 cm above the table after the lift and "
    "still there after the 2 s hold, with the fingers on it (contact physics, no weld). "
    "Attempt-centric success = successful attempts / executed attempts. Object-centric "
    f"success = objects picked within their first {OBJECT_CENTRIC_ATTEMPTS} attempts / objects "
    "placed (the paper's definition). Tables II and III score one attempt per trial: the "
    "product's top-ranked grasp (a trial with no grasp, or whose top grasp is on a fragment "
    "or on no object and fails, is a failure). Every rate is given as rate (hits/total, "
    "95% Wilson score interval).")
SETUP_DEMONSTRATOR = (
    "The scripted operator drives `TeleopSession` as a person would (Initialize, Search, "
    "select the object, gizmo waypoints with the gripper, Save with the kind as label). It "
    "reads ground truth in two places, as a person's eyes would: which detection is the "
    "object (the simulator's segmentation, to click on it) and the object's true surface "
    "(to choose a grasp on the rim of plates and bowls, across the narrow section otherwise), "
    "placed with a few millimetres of error. Everything the engine learns comes from what the "
    "session recorded: the frame, the selected mask's cloud, the waypoints, the label.")
SETUP_DEMOS = (
    "One hard object per trial at a new random pose; the engine holds the first k "
    "demonstrations of every hard kind. The main columns test transfer: instances never "
    "demonstrated (another mesh of the kind, the demonstrated mesh scaled x0.8 or x1.25, "
    "other resting poses). The demonstrated-instance column tests the demonstrated mesh "
    "itself, so recall and transfer are both seen.")
SETUP_ABLATION = (
    "As Table II, with all demonstrations; the similarity comes from the point-cloud encoder "
    "(`grasping/encoder`, shipped weights) or from a small SimCLR CNN over 64x64 RGB or RGB-D "
    "crops (`teleograsp/bench/ablation.py`).")
PAPER_RULES_TEXT = (
    "`--rules paper` runs the method as the paper writes it: a demonstration applies to any "
    "object whose similarity passes the thresholds, with no size or proportion gate.")
BASELINES_TEXT = (
    "`centroid` is a naive baseline (a top-down grasp at the mask centroid, yaw 0); "
    "`oracle-topdown` reads the true object pose: an upper reference, not a method.")


@dataclass
class Section:
    """One experiment's report: its Markdown parts and its JSON summary."""

    title: str
    body: str
    failures: str
    summary: dict[str, Any]
    sums: dict[str, MethodSummary] = field(default_factory=dict)


def _num(x: float) -> float | None:
    return None if math.isnan(x) else x  # NaN (no attempts) -> null


def _summary_dict(s: MethodSummary) -> dict[str, Any]:
    return {"trials": s.trials,
            "attempt": {k: r.to_dict() for k, r in s.attempt.items()},
            "object": {k: r.to_dict() for k, r in s.object.items()},
            "failures": dict(s.failures), "failure_groups": dict(s.failure_groups),
            "failure_categories": {c: dict(v) for c, v in s.failure_categories.items()},
            "failure_types": {c: dict(v) for c, v in s.failure_types.items()}}


def _ordered(found: Sequence[str], order: Sequence[str]) -> list[str]:
    known = [m for m in order if m in found]
    return known + sorted(m for m in set(found) if m not in order)


def _kinds(records: Sequence[TrialRecord]) -> list[str]:
    seen: list[str] = []
    for r in records:
        k = r.info.get("kind")
        if k and k not in seen:
            seen.append(str(k))
    return seen


def _count_range(values: Sequence[int]) -> str:
    if not values:
        return "0"
    lo, hi = min(values), max(values)
    return str(lo) if lo == hi else f"{lo}–{hi}"


def _failures_md(sums: dict[str, MethodSummary]) -> str:
    return (f"{failure_sentences(sums)}\n\n{table_failures(sums)}\n\n"
            f"{table_failure_codes(sums)}")


def _normal_section(records: list[TrialRecord]) -> Section:
    methods = _ordered([r.method for r in records], NORMAL_ORDER)
    cats = _ordered([str(o.get("category", "")) for r in records for o in r.objects
                     if o.get("category")], CATEGORIES)
    sums = summarize(records)
    sums = {m: sums[m] for m in methods}
    times = {m: timing_summary([r for r in records if r.method == m]) for m in methods}
    first = [r for r in records if r.method == methods[0]]
    per_scene = [len(r.objects) for r in first]
    short = [r for r in first if int(r.info.get("placed", len(r.objects)))
             < int(r.info.get("requested", len(r.objects)))]
    types = {str(o.get("type", o["name"])) for r in first for o in r.objects}
    most = max((a.attempt for r in records for a in r.attempts if a.attempted), default=0)
    facts = (f"{len(first)} scenes × {_count_range(per_scene)} objects "
             f"({sum(per_scene)} objects of {len(types)} types) per method; up to {most} "
             "attempts on one object")
    per_method = Counter(r.method for r in records)
    if len(set(per_method.values())) > 1:
        facts += "; scenes per method: " + ", ".join(f"{m} {per_method[m]}" for m in methods)
    if short:
        facts += (f"; {len(short)} scene(s) could place fewer objects than asked ("
                  + ", ".join(f"trial {r.trial}: {r.info.get('placed')}/"
                              f"{r.info.get('requested')}" for r in short) + ")")
    body = (f"{facts}.\n\n{table_normal(sums, cats, methods)}\n\n"
            "The paper's rows are its Table I (real xArm6, about 200 objects), the same "
            f"all-object quantities. {BASELINES_TEXT}")
    timing = _timing_table(records, methods, times)
    summary = {m: {**_summary_dict(sums[m]), "timing": _clean(asdict(times[m]))}
               for m in methods}
    sec = Section("Table I: normal grasping", body, _failures_md(sums), summary, sums)
    sec.body += f"\n\n### Timings\n\n{timing}"
    return sec


def _demos_order(method: str) -> tuple:
    """Table II's method order: default rules first, transfer before seen, by count."""
    p = parse_demos_method(method)
    return (1, 0, 0, 0, method) if p is None else (0, p.paper, p.seen, p.num_demos, method)


def _demos_section(records: list[TrialRecord]) -> Section:
    kinds = _kinds(records)
    sums = summarize(records, key="kind", per_trial=True)
    methods = sorted(sums, key=_demos_order)
    sums = {m: sums[m] for m in methods}
    per_cell = Counter((r.method, r.info.get("kind")) for r in records)
    instances: dict[str, set[str]] = {}
    for r in records:
        p = parse_demos_method(r.method)
        test = str(r.info.get("test_set", "seen" if p and p.seen else "transfer"))
        instances.setdefault(test, set()).add(str(r.info.get("instance", "?")))
    facts = (f"{_count_range(list(per_cell.values()))} trials per kind and column; "
             + "; ".join(f"{len(v)} {k} instance(s) tested" for k, v in sorted(instances.items())))
    body = (f"{SETUP_DEMOS} {facts}.\n\n{table_demos(sums, kinds)}")
    if has_paper_rules(sums):
        body += (f"\n\n#### {PAPER_RULES_HEADING}\n\n{PAPER_RULES_TEXT}\n\n"
                 f"{table_demos(sums, kinds, paper=True)}")
    paper_all = " / ".join(f"{PAPER_TABLE2_ALL[k]:.1f}" for k in sorted(PAPER_TABLE2_ALL))
    body += ("\n\nThe paper's Table II for the same hard kinds (real arm, 10 trials per cell; "
             "its text does not separate demonstrated from new instances). Its \"All\" row "
             f"({paper_all}%) is over all objects and belongs with Table I, not here."
             f"\n\n{table_demos_paper(kinds)}")
    summary = {m: _summary_dict(s) for m, s in sums.items()}
    return Section("Table II: grasping after demonstrations", body, _failures_md(sums), summary,
                   sums)


def _ablation_section(records: list[TrialRecord]) -> Section:
    kinds = _kinds(records)
    sums = summarize(records, key="kind", per_trial=True)
    inputs = _ordered([m.removeprefix("ablation-") for m in sums], ABLATION_ORDER)
    sums = {f"ablation-{i}": sums[f"ablation-{i}"] for i in inputs}
    per_cell = Counter((r.method, r.info.get("kind")) for r in records)
    paper = " / ".join(f"{PAPER_TABLE3[k]:.1f}" for k in ("none", "pointcloud", "rgb", "rgbd"))
    body = (f"{SETUP_ABLATION} {_count_range(list(per_cell.values()))} trials per kind "
            f"and input.\n\n{table_ablation(sums, kinds, inputs)}\n\nThe paper's Table III "
            f"(no demonstrations / point cloud / RGB / RGB-D: {paper}%) is over all objects, so "
            "it is not set beside these hard-object figures.")
    summary = {m: _summary_dict(s) for m, s in sums.items()}
    return Section("Table III: contrastive-model input", body, _failures_md(sums), summary, sums)


def _demonstrations_md(records: list[TrialRecord]) -> str:
    lines = ["| kind | # | instance | waypoints | grasp | placement error (mm) | outcome |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted(records, key=lambda r: (str(r.info.get("kind")), r.info.get("index", 0))):
        i = r.info
        err = i.get("placement_error_mm")
        lines.append("| " + " | ".join([
            str(i.get("kind", "?")), str(i.get("index", "?")), str(i.get("instance", "?")),
            str(i.get("waypoints", "-")), str(i.get("grasp_kind", "-")),
            "-" if err is None else ", ".join(f"{float(e):.1f}" for e in err),
            f"failed: {i['error']}" if "error" in i else "saved"]) + " |")
    return "\n".join(lines)


def seed_sentence(seed: int) -> str:
    """Which seeds tuned the method, and whether this run's seed is held out."""
    seeds = [str(s) for s in TUNING_SEEDS]
    tuned = seeds[0] if len(seeds) == 1 else ", ".join(seeds[:-1]) + " and " + seeds[-1]
    text = (f"Thresholds were tuned, and changes checked, on seeds {tuned}; this run uses "
            f"seed {seed}.")
    if seed in TUNING_SEEDS:
        text += " That seed was used for tuning, so these figures are not held out."
    return text


def load_runs(out: Path) -> list[dict[str, Any]]:
    """The runs recorded in ``out/commands.jsonl`` (unreadable lines are skipped)."""
    path = Path(out) / RUNS_FILE
    runs: list[dict[str, Any]] = []
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(d, dict) and "command" in d:
                runs.append(d)
    return runs


def _runs_md(runs: list[dict[str, Any]], command: str, seed: int) -> str:
    mine = [r for r in runs if r.get("seed", seed) == seed]
    if not mine:
        return f"    {command}" if command else "    (command not recorded)"
    lines = []
    for r in mine:
        wall = r.get("wall_s")
        note = [] if wall is None else [f"{float(wall) / 60:.1f} min wall"]
        if r.get("cpus"):
            note.append(f"{r['cpus']} CPUs")
        if r.get("finished"):
            note.append(f"finished {r['finished']}")
        lines.append(f"    {r['command']}" + (f"    # {', '.join(note)}" if note else ""))
    return "\n".join(lines)


def _readme(seed: int, records: list[TrialRecord], sections: dict[str, Section],
            command: str, runs: list[dict[str, Any]], out: Path) -> str:
    trials = [r for r in records if r.experiment != "demonstrations"]
    n_dem = len(records) - len(trials)
    wall = sum(r.wall_time for r in records)
    per_exp = Counter(r.experiment for r in trials)
    parts = [
        "# Simulated benchmark results",
        "<!-- Generated by teleograsp/bench/report.py from results.jsonl; regenerate with "
        f"`grasping bench report --out {out}`, do not edit by hand. -->",
        "The paper's three tables on the MuJoCo twin (contact physics, no welds), by "
        "`grasping bench` (`teleograsp/bench/`). Produced by\n\n" + _runs_md(runs, command, seed),
        f"{seed_sentence(seed)} {len(trials)} trials ("
        + ", ".join(f"{k}: {v}" for k, v in sorted(per_exp.items()))
        + f") and {n_dem} recorded demonstrations; their wall times add up to "
        f"{wall / 60:.1f} min. Each trial's scene comes "
        "from (seed, experiment, trial) only, so the records do not depend on `--workers` or "
        "on resuming. Files: `results.jsonl` (the records), `commands.jsonl` (the runs), "
        "`results.json` (summaries with "
        "intervals, and every trial), `normal.md`, `demos.md`, `ablation.md`, the PNG plots. "
        "The repository README's benchmark block is written from `results.json` by "
        "`python scripts/update_readme_bench.py OUT/results.json`.",
        f"## Setup\n\n- Table I: {SETUP_NORMAL}\n- Scoring: {SETUP_SCORING}\n"
        f"- Demonstrations: {SETUP_DEMONSTRATOR}"
        + (f"\n- {PAPER_RULES_TEXT}" if has_paper_rules({r.method for r in trials}) else ""),
    ]
    for key, sec in sections.items():
        plot = {"normal": "normal_categories.png", "demos": "demos_vs_count.png",
                "ablation": "ablation.png"}[key]
        parts.append(f"## {sec.title}\n\n{sec.body}\n\n![{sec.title}]({plot})")
    if sections:
        parts.append("## Failure analysis (computed from the records)\n\n"
                     "Per method: every failure code with its count, the categories it hit "
                     "(`no object`: the grasp was on no object) and the object types it hit "
                     "most; the dominant group is the one with the most failures.\n\n"
                     + "\n\n".join(f"### {sec.title}\n\n{sec.failures}"
                                   for sec in sections.values()))
    dem = [r for r in records if r.experiment == "demonstrations"]
    if dem:
        per_kind = Counter(str(r.info.get("kind", "?")) for r in dem)
        failed = sum("error" in r.info for r in dem)
        parts.append(f"## Demonstrations\n\n{len(dem)} given by the scripted operator ("
                     + ", ".join(f"{k} {n}" for k, n in sorted(per_kind.items()))
                     + f"); {failed} failed and were left out.\n\n" + _demonstrations_md(dem))
    return "\n\n".join(parts) + "\n"


def config_dict(cfg: Any) -> dict[str, Any]:
    """A settings dataclass (``BenchConfig``) as JSON-ready values."""
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()}


def write_reports(cfg: Any, store: ResultsStore, command: str = "") -> dict[str, Path]:
    """Write every report for ``cfg.seed`` into ``cfg.out`` (``cfg``: a ``BenchConfig``)."""
    return write_reports_from(store, Path(cfg.out), int(cfg.seed), command, config_dict(cfg))


def records_from_results(path: Path) -> list[TrialRecord]:
    """The trials kept in a ``results.json`` (for a folder whose ``results.jsonl`` is not
    shipped, e.g. ``docs/bench``).

    Raises:
        InvalidInputError: the file is unreadable or holds no trial list (naming the file).
    """
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        return [TrialRecord.from_dict(t) for t in data["trials"]]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise InvalidInputError(f"{path}: no trial records to report ({e})") from e


def write_reports_from(store: ResultsStore | Sequence[TrialRecord], out: Path, seed: int,
                       command: str = "", config: dict[str, Any] | None = None,
                       runs: list[dict[str, Any]] | None = None) -> dict[str, Path]:
    """Write every report of the experiments in ``store`` for ``seed`` into ``out``.

    Args:
        store: the trial records (a store, or records read by :func:`records_from_results`).
        out: output folder (``results.json``, ``README.md``, tables, plots).
        seed: the run's base seed; only its records are reported.
        command: the command line that produced the records (else from ``out/commands.jsonl``).
        config: the run's settings, kept in ``results.json``.
        runs: the runs that made the records (default: ``out/commands.jsonl``).

    Returns:
        The written files by key (``json``, ``readme``, ``normal_md``, ``normal_png``, ...).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records = [r for r in store if r.seed == seed]
    if not records:
        seeds = sorted({r.seed for r in store})
        where = getattr(store, "path", "the records")
        raise InvalidInputError(f"{where} holds no trial of seed {seed} (seeds: {seeds})")
    runs = load_runs(out) if runs is None else runs
    mine = [r for r in runs if r.get("seed", seed) == seed]
    command = command or (str(mine[-1]["command"]) if mine else "")
    header = f"Command: `{command}`\n\n" if command else ""
    files: dict[str, Path] = {}
    sections: dict[str, Section] = {}
    normal = [r for r in records if r.experiment == "normal"]
    if normal:
        sec = sections["normal"] = _normal_section(normal)
        cats = _ordered([str(o.get("category", "")) for r in normal for o in r.objects
                         if o.get("category")], CATEGORIES)
        files["normal_png"] = plot_categories(sec.sums, cats, list(sec.sums),
                                              out / "normal_categories.png",
                                              "Attempt-centric success per category (Table I)")
    demos = [r for r in records if r.experiment == "demos"]
    if demos:
        sec = sections["demos"] = _demos_section(demos)
        files["demos_png"] = plot_demos(sec.sums, _kinds(demos), None,
                                        out / "demos_vs_count.png")
    abl = [r for r in records if r.experiment == "ablation"]
    if abl:
        sec = sections["ablation"] = _ablation_section(abl)
        files["ablation_png"] = plot_categories(
            sec.sums, _kinds(abl), list(sec.sums), out / "ablation.png",
            "Success per encoder input (Table III)")
    names = {"normal": "normal.md", "demos": "demos.md", "ablation": "ablation.md"}
    for key, sec in sections.items():
        md = (f"# {sec.title} (MuJoCo twin)\n\n{header}{seed_sentence(seed)}\n\n{sec.body}\n\n"
              f"## Failures\n\n{sec.failures}\n")
        files[f"{key}_md"] = _write(out / names[key], md)
    files["readme"] = _write(out / "README.md",
                             _readme(seed, records, sections, command, runs, out))
    summary: dict[str, Any] = {
        "command": command, "config": config or {},
        "seed": seed, "tuning_seeds": list(TUNING_SEEDS), "runs": runs,
        **{k: sec.summary for k, sec in sections.items()},
        "demonstrations": [r.info for r in records if r.experiment == "demonstrations"],
        "trials": [r.to_dict() for r in records]}
    path = out / "results.json"
    path.write_text(json.dumps(_clean(summary), separators=(",", ":"), default=_jsonable,
                               allow_nan=False))  # compact: the full run's records stay < 5 MB
    files["json"] = path
    return files


def headline_tables(records: Sequence[TrialRecord]) -> str:
    """README's benchmark tables: Table I and Table II (and its paper-rules twin) with counts
    and intervals, Table III in one line, from the records of one seed."""
    parts = []
    normal = [r for r in records if r.experiment == "normal"]
    if normal:
        methods = _ordered([r.method for r in normal], NORMAL_ORDER)
        first = [r for r in normal if r.method == methods[0]]
        n_obj = _count_range([len(r.objects) for r in first])
        parts.append(headline_normal(summarize(normal), methods,
                                     f"Table I, normal grasping ({len(first)} scenes × "
                                     f"{n_obj} objects)"))
    demos = [r for r in records if r.experiment == "demos"]
    if demos:
        kinds = _kinds(demos)
        sums = summarize(demos, key="kind", per_trial=True)
        cell = _count_range(list(Counter((r.method, r.info.get("kind"))
                                         for r in demos).values()))
        parts.append(headline_demos(sums, kinds, f"Table II, hard objects ({cell} trials each)"))
        if has_paper_rules(sums):
            parts.append(headline_demos(sums, kinds, f"Table II, {PAPER_RULES_HEADING}",
                                        paper_rules=True))
    abl = [r for r in records if r.experiment == "ablation"]
    if abl:
        sums = summarize(abl, key="kind", per_trial=True)
        inputs = _ordered([m.removeprefix("ablation-") for m in sums], ABLATION_ORDER)
        parts.append("Table III (hard objects, similarity from " + " / ".join(inputs) + "): "
                     + " / ".join(sums[f"ablation-{i}"].attempt[OVERALL].fmt() for i in inputs)
                     + ". The paper's Table III is over all objects, so it is not set beside it.")
    return "\n\n".join(parts)


def _dominant_text(method: str, s: MethodSummary) -> str:
    group = dominant_failure(s)
    return (f"`{method}` {group} ({s.failure_groups.get(group, 0)} of "
            f"{sum(s.failures.values())} failures)")


def readme_block(results: dict[str, Any], details: str = "docs/bench/README.md") -> str:
    """The README's benchmark block from a ``results.json``: the commands, the seeds, the
    headline tables, picks per hour and the dominant failure group per method.

    Args:
        results: the parsed ``results.json`` of :func:`write_reports_from`.
        details: link to the full report, relative to the README.
    """
    try:
        records = [TrialRecord.from_dict(t) for t in results["trials"]]
        seed = int(results["seed"]) if "seed" in results else records[0].seed
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise InvalidInputError(f"results.json has no trials to report ({e})") from e
    runs = [r for r in results.get("runs", []) if r.get("seed", seed) == seed]
    commands = [str(r["command"]) for r in runs] or [str(results.get("command", ""))]
    n = sum(1 for r in records if r.experiment != "demonstrations")
    wall = sum(float(r.get("wall_s") or 0.0) for r in runs)
    when = f", {wall / 60:.0f} min wall" if wall else ""
    lines = [" then ".join(f"`MUJOCO_GL=egl {c}`" for c in commands if c)
             + f" (seed {seed}, {n} trials{when}; setup, failure analysis and plots in "
             f"[{details}]({details})). {seed_sentence(seed)}",
             "Success = lifted ≥ 10 cm and still held 2 s later, by contact physics. Every rate "
             "is given as rate (hits/total, 95% Wilson interval).",
             headline_tables(records)]
    normal = [r for r in records if r.experiment == "normal"]
    if normal:
        methods = _ordered([r.method for r in normal], NORMAL_ORDER)
        times = {m: timing_summary([r for r in normal if r.method == m]) for m in methods}
        pph = ", ".join(f"{t.picks_per_hour_sim:.0f} (`{m}`)" for m, t in times.items()
                        if not math.isnan(t.picks_per_hour_sim))
        plan = [1000 * t.planning_mean for t in times.values() if not math.isnan(t.planning_mean)]
        text = f"Picks per hour in simulated time at the xArm6's speed limits: {pph}"
        if plan:
            text += (f"; planning {min(plan):.0f}–{max(plan):.0f} ms per grasp (paper: "
                     f"{PAPER_PLANNING_S} s)")
        sums = summarize(normal)
        dom = "; ".join(_dominant_text(m, sums[m]) for m in methods)
        lines.append(f"{text}. Dominant failure group in Table I: {dom}.")
    return "\n\n".join(lines)


def _clean(d: Any) -> Any:
    """NaN anywhere -> None (strict JSON)."""
    if isinstance(d, dict):
        return {k: _clean(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_clean(v) for v in d]
    return _num(d) if isinstance(d, float) else d


def _timing_table(records: Sequence[TrialRecord], methods: Sequence[str],
                  times: dict[str, TimingSummary]) -> str:
    """Stage means: perception stages per capture, planning and execution per attempt."""
    for m in methods:
        caps = [c for r in records if r.method == m for c in r.info.get("captures", [])]
        for s in ("capture", "segmentation", "grasp", "encoder"):
            vals = [c[s] for c in caps if s in c]
            times[m].stage_mean[s] = float(np.mean(vals)) if vals else float("nan")
    return ("Mean wall milliseconds: perception stages per capture, planning and execution "
            "per attempt (the machine may have been shared).\n\n" + table_timing(times)
            + "\n\nSimulated time covers every motion at the xArm6's speed limits; picks per "
            "hour = successes / simulated hours of those motions.")


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def print_summary(files: dict[str, Path]) -> None:
    for key in ("normal_md", "demos_md", "ablation_md"):
        if key in files:
            print(files[key].read_text(), file=sys.stdout)
    print(f"results: {files['json']}", file=sys.stdout)


__all__ = ["OVERALL", "TUNING_SEEDS", "headline_tables", "print_summary", "readme_block",
           "records_from_results", "seed_sentence", "write_reports", "write_reports_from"]
