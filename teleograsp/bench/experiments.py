"""The three experiments as task lists, run through the pool into one results store.

Order: the scripted demonstrations first (they build the demonstration libraries that
``ours+demos``, Table II and Table III use), then the trials. Every task's seed depends on
(seed, experiment, trial) only, so all methods of a trial see the same scene.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from teleograsp.bench.config import ABLATION_INPUTS, BenchConfig
from teleograsp.bench.demonstrator import demo_dir, run_demonstration
from teleograsp.bench.params import TrialParams
from teleograsp.bench.pool import TrialTask, run_tasks
from teleograsp.bench.runners import run_hard, run_normal
from teleograsp.bench.store import ResultsStore
from teleograsp.bench.world import kind_of, library_for
from teleograsp.core.errors import InvalidInputError

TABLE3_DEMOS = 3  # Table III (and ``ours+demos`` in Table I) use this many per kind
SEEN_DEMOS = 3  # Table II's "tested on the demonstrated instance" column
PAPER_RULE_COUNTS = (1, 3, 5)  # Table II's counts also run with the paper's rules (--rules)


def _common(cfg: BenchConfig) -> TrialParams:
    objects = None if cfg.objects is None else str(Path(cfg.objects).resolve())
    return TrialParams(objects_dir=objects, render_width=cfg.render_width, engine=cfg.engine)


def demo_root(cfg: BenchConfig) -> Path:
    return cfg.cache_dir / f"demos-seed{cfg.seed}"


def demo_kinds(cfg: BenchConfig) -> tuple[str, ...]:
    """The hard kinds of the size that the object library has (``--objects`` may lack some)."""
    lib = library_for(None if cfg.objects is None else str(Path(cfg.objects).resolve()))
    names = lib.names()
    return tuple(k for k in cfg.defaults.demo_kinds if any(kind_of(n) == k for n in names))


def table_kinds(cfg: BenchConfig) -> list[tuple[int, str]]:
    """(index, kind) of the hard kinds Tables II and III run: ``--kinds`` of
    :func:`demo_kinds`, each with its index there (its trials' scenes)."""
    return [(i, k) for i, k in enumerate(demo_kinds(cfg)) if cfg.kinds is None or k in cfg.kinds]


def max_demos(cfg: BenchConfig) -> int:
    return max([TABLE3_DEMOS, *cfg.defaults.demo_counts])


def rule_variants(cfg: BenchConfig, method: str) -> list[tuple[str, str]]:
    """(method name, rules) for an engine method under ``cfg.rules``: the default rules keep
    the plain name, the paper's get ``/paper``."""
    rules = ("default", "paper") if cfg.rules == "both" else (cfg.rules,)
    return [(method if r == "default" else f"{method}/paper", r) for r in rules]


def demonstration_tasks(cfg: BenchConfig) -> list[TrialTask]:
    """``max_demos`` demonstrations of every hard kind the run uses, all on that kind's
    demonstration instance (:func:`teleograsp.bench.runners.demo_instance`)."""
    tasks = []
    n = max_demos(cfg)
    for ki, kind in enumerate(demo_kinds(cfg)):
        for j in range(n):
            tasks.append(TrialTask("demonstrations", "operator", cfg.seed, ki * 100 + j,
                                   replace(_common(cfg), kind=kind, index=j,
                                           root=str(demo_root(cfg)),
                                           placement_error=cfg.placement_error)))
    return tasks


def demo_dirs(cfg: BenchConfig, store: ResultsStore, k: int) -> list[str]:
    """Library folders of the first ``k`` successful demonstrations of every kind."""
    out = []
    for rec in store.select("demonstrations", "operator", cfg.seed):
        if rec.info.get("index", 99) < k and "error" not in rec.info:
            out.append(str(demo_dir(demo_root(cfg), rec.info["kind"], rec.info["index"])))
    return sorted(out)


def normal_tasks(cfg: BenchConfig, store: ResultsStore) -> list[TrialTask]:
    dirs = demo_dirs(cfg, store, TABLE3_DEMOS)
    tasks = []
    for t in range(cfg.normal_scenes):
        for m in cfg.methods:
            params = replace(_common(cfg), objects_per_scene=cfg.scene_objects,
                             max_attempts=cfg.max_attempts)
            if m != "ours+demos":
                tasks.append(TrialTask("normal", m, cfg.seed, t, params))
                continue
            for name, rules in rule_variants(cfg, m):
                tasks.append(TrialTask("normal", name, cfg.seed, t,
                                       replace(params, demo_dirs=tuple(dirs), rules=rules)))
    return tasks


def demos_tasks(cfg: BenchConfig, store: ResultsStore) -> list[TrialTask]:
    tasks = []
    kinds = table_kinds(cfg)
    cells = [(k, "transfer") for k in cfg.defaults.demo_counts]
    if SEEN_DEMOS in cfg.defaults.demo_counts:
        cells.append((SEEN_DEMOS, "seen"))
    for k, test_set in cells:
        dirs = demo_dirs(cfg, store, k)
        base = f"demos-{k}" + ("-seen" if test_set == "seen" else "")
        # The paper's rules beside the default on never-demonstrated instances (0 demos: no
        # rule applies; the seen column: the default rules only).
        paper_too = k in PAPER_RULE_COUNTS and test_set == "transfer"
        variants = rule_variants(cfg, base) if paper_too else [(base, "default")]
        for name, rules in variants:
            for ki, kind in kinds:
                for t in range(cfg.demo_trials):
                    tasks.append(TrialTask("demos", name, cfg.seed, ki * 1000 + t,
                                           replace(_common(cfg), kind=kind, num_demos=k,
                                                   demo_dirs=tuple(dirs), test_set=test_set,
                                                   rules=rules)))
    return tasks


def ablation_tasks(cfg: BenchConfig, store: ResultsStore) -> list[TrialTask]:
    dirs = demo_dirs(cfg, store, TABLE3_DEMOS)
    tasks = []
    kinds = [k for k in demo_kinds(cfg) if k in cfg.defaults.ablation_kinds] or list(
        demo_kinds(cfg))
    chosen = [(ki, k) for ki, k in enumerate(kinds) if cfg.kinds is None or k in cfg.kinds]
    for name in ABLATION_INPUTS:
        for ki, kind in chosen:
            for t in range(cfg.ablation_trials):
                tasks.append(TrialTask("ablation", f"ablation-{name}", cfg.seed, ki * 1000 + t,
                                       replace(_common(cfg), kind=kind, num_demos=TABLE3_DEMOS,
                                               demo_dirs=tuple(dirs), similarity=name,
                                               cache=str(cfg.cache_dir))))
    return tasks


def run(cfg: BenchConfig) -> ResultsStore:
    """Run what ``cfg.experiment`` asks for (resuming whatever ``cfg.out`` already holds)."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    store = ResultsStore(out / "results.jsonl")
    # The object library loads once here, so a broken --objects folder stops the run at once
    # with the file named instead of crashing every trial.
    library_for(None if cfg.objects is None else str(Path(cfg.objects).resolve()))
    exps = ("demos", "normal", "ablation") if cfg.experiment == "all" else (cfg.experiment,)
    needs_demos = any(e in ("demos", "ablation") for e in exps) or (
        "normal" in exps and "ours+demos" in cfg.methods)
    if needs_demos and not demo_kinds(cfg):
        raise InvalidInputError(
            f"the object library has none of the hard kinds {list(cfg.defaults.demo_kinds)} "
            "(names containing plate, bowl, mustard_bottle, screw, screwdriver): the demos and "
            "ablation experiments and ours+demos need them; run `normal --methods ours "
            "centroid oracle-topdown` instead")
    if needs_demos:
        run_tasks(demonstration_tasks(cfg), run_demonstration, store, cfg.workers, cfg.quiet)
    if "ablation" in exps:
        from teleograsp.bench.ablation import ensure_image_encoder

        ensure_image_encoder(cfg.cache_dir, cfg.objects, quiet=cfg.quiet)
    for e in exps:
        if e == "normal":
            run_tasks(normal_tasks(cfg, store), run_normal, store, cfg.workers, cfg.quiet)
        elif e == "demos":
            run_tasks(demos_tasks(cfg, store), run_hard, store, cfg.workers, cfg.quiet)
        elif e == "ablation":
            run_tasks(ablation_tasks(cfg, store), run_hard, store, cfg.workers, cfg.quiet)
    return store
