"""The three experiments as task lists, run through the pool into one results store.

Order: the scripted demonstrations first (they build the demonstration libraries that
``ours+demos``, Table II and Table III use), then the trials. Every task's seed depends on
(seed, experiment, trial) only, so all methods of a trial see the same scene.
"""

from __future__ import annotations

from pathlib import Path

from grasping.bench.config import ABLATION_INPUTS, BenchConfig
from grasping.bench.demonstrator import demo_dir, run_demonstration
from grasping.bench.pool import TrialTask, run_tasks
from grasping.bench.runners import kind_of, run_hard, run_normal
from grasping.bench.store import ResultsStore
from grasping.bench.world import library_for
from grasping.errors import InvalidInputError

MAX_DEMOS = 3


def _common(cfg: BenchConfig) -> dict:
    return {"objects_dir": None if cfg.objects is None else str(Path(cfg.objects).resolve()),
            "render_width": cfg.render_width}


def demo_root(cfg: BenchConfig) -> Path:
    return cfg.cache_dir / f"demos-seed{cfg.seed}"


def demo_kinds(cfg: BenchConfig) -> tuple[str, ...]:
    """The hard kinds of the size that the object library has (``--objects`` may lack some)."""
    lib = library_for(None if cfg.objects is None else str(Path(cfg.objects).resolve()))
    names = lib.names()
    return tuple(k for k in cfg.defaults.demo_kinds if any(kind_of(n) == k for n in names))


def demonstration_tasks(cfg: BenchConfig) -> list[TrialTask]:
    """``MAX_DEMOS`` demonstrations of every hard kind the run uses."""
    tasks = []
    for ki, kind in enumerate(demo_kinds(cfg)):
        for j in range(MAX_DEMOS):
            tasks.append(TrialTask("demonstrations", "operator", cfg.seed, ki * MAX_DEMOS + j,
                                   {**_common(cfg), "kind": kind, "index": j,
                                    "root": str(demo_root(cfg)),
                                    "placement_error": cfg.placement_error}))
    return tasks


def demo_dirs(cfg: BenchConfig, store: ResultsStore, k: int) -> list[str]:
    """Library folders of the first ``k`` successful demonstrations of every kind."""
    out = []
    for rec in store.select("demonstrations", "operator", cfg.seed):
        if rec.info.get("index", 99) < k and "error" not in rec.info:
            out.append(str(demo_dir(demo_root(cfg), rec.info["kind"], rec.info["index"])))
    return sorted(out)


def normal_tasks(cfg: BenchConfig, store: ResultsStore) -> list[TrialTask]:
    dirs = demo_dirs(cfg, store, MAX_DEMOS)
    tasks = []
    for t in range(cfg.normal_scenes):
        for m in cfg.methods:
            params = {**_common(cfg), "objects_per_scene": cfg.scene_objects,
                      "max_attempts": cfg.max_attempts}
            if m == "ours+demos":
                params["demo_dirs"] = dirs
            tasks.append(TrialTask("normal", m, cfg.seed, t, params))
    return tasks


def demos_tasks(cfg: BenchConfig, store: ResultsStore) -> list[TrialTask]:
    tasks = []
    kinds = demo_kinds(cfg)
    for k in cfg.defaults.demo_counts:
        dirs = demo_dirs(cfg, store, k)
        for ki, kind in enumerate(kinds):
            for t in range(cfg.demo_trials):
                tasks.append(TrialTask("demos", f"demos-{k}", cfg.seed, ki * 1000 + t,
                                       {**_common(cfg), "kind": kind, "num_demos": k,
                                        "demo_dirs": dirs}))
    return tasks


def ablation_tasks(cfg: BenchConfig, store: ResultsStore) -> list[TrialTask]:
    dirs = demo_dirs(cfg, store, MAX_DEMOS)
    tasks = []
    kinds = [k for k in demo_kinds(cfg) if k in cfg.defaults.ablation_kinds] or list(
        demo_kinds(cfg))
    for name in ABLATION_INPUTS:
        for ki, kind in enumerate(kinds):
            for t in range(cfg.ablation_trials):
                tasks.append(TrialTask("ablation", f"ablation-{name}", cfg.seed, ki * 1000 + t,
                                       {**_common(cfg), "kind": kind, "num_demos": MAX_DEMOS,
                                        "demo_dirs": dirs, "similarity": name,
                                        "cache": str(cfg.cache_dir)}))
    return tasks


def run(cfg: BenchConfig) -> ResultsStore:
    """Run what ``cfg.experiment`` asks for (resuming whatever ``cfg.out`` already holds)."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    store = ResultsStore(out / "results.jsonl")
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
        from grasping.bench.ablation import ensure_image_encoder

        ensure_image_encoder(cfg.cache_dir, cfg.objects, quiet=cfg.quiet)
    for e in exps:
        if e == "normal":
            run_tasks(normal_tasks(cfg, store), run_normal, store, cfg.workers, cfg.quiet)
        elif e == "demos":
            run_tasks(demos_tasks(cfg, store), run_hard, store, cfg.workers, cfg.quiet)
        elif e == "ablation":
            run_tasks(ablation_tasks(cfg, store), run_hard, store, cfg.workers, cfg.quiet)
    return store
