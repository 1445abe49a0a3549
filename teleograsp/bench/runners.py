"""Task runners (module-level, picklable): one trial task -> one :class:`TrialRecord`.

Each builds its own world from the trial's seed, so a record depends on (seed, experiment,
trial, method) only. Heavy state (the encoder, demonstration libraries) is cached per process.
"""

from __future__ import annotations

import time
import traceback
from functools import lru_cache
from pathlib import Path

from grasping.demos.engine import EngineConfig
from scenes.tabletop import TabletopConfig
from teleograsp.bench.methods import BASELINES, Method, SearchMethod, ours
from teleograsp.bench.pool import TrialTask
from teleograsp.bench.records import AttemptRecord, TrialRecord
from teleograsp.bench.scoring import object_truth
from teleograsp.bench.seeding import trial_rng, trial_seed
from teleograsp.bench.trial import SceneResult, run_scene
from teleograsp.bench.world import (
    HARD_AREA,
    SCENE_AREA,
    TRANSFER_SCALES,
    World,
    hard_library_for,
    kind_of,
    library_for,
)
from teleograsp.core.errors import UnknownObjectError

RULES = ("default", "paper")


@lru_cache(maxsize=16)
def _engine_method(demo_dirs: tuple[str, ...], similarity: str = "pointcloud",
                   weights_dir: str | None = None,
                   engine_config: EngineConfig | None = None) -> Method:
    """A method over the demonstrations stored in ``demo_dirs`` (loaded into memory), with
    the engine settings ``engine_config`` (the trial's, under its rules)."""
    from grasping.demos.engine import GraspEngine
    from grasping.demos.library import DemoLibrary
    from grasping.search import engine_searcher

    lib = DemoLibrary(None)
    for d in demo_dirs:
        for demo in DemoLibrary(Path(d)).list():
            lib.add(demo)
    cfg = engine_config or EngineConfig()
    encoder = None
    if similarity != "pointcloud":  # Table III's image rows: the same engine, another encoder
        from teleograsp.bench.ablation import encoder_path, load_image_encoder

        encoder = load_image_encoder(encoder_path(similarity, None if weights_dir is None
                                                  else Path(weights_dir)))
    engine = GraspEngine(lib, encoder=encoder, config=cfg)
    return SearchMethod(engine_searcher(engine), engine=True)


def method_for(task: TrialTask) -> Method:
    p = task.params
    base = task.method.split("/")[0]
    if base == "ours":  # detection alone, with the run's detection settings
        return ours(p.engine.detection)
    if base in BASELINES:
        return BASELINES[base]()
    own = p.objects_dir is not None  # the user's objects: encoders in the cache
    return _engine_method(p.demo_dirs, p.similarity, p.cache if own else None,
                          p.engine_config())


def _finish(task: TrialTask, ts: int, objects: list[dict], res: SceneResult, t0: float,
            info: dict) -> TrialRecord:
    timings: dict[str, float] = {}
    for c in res.captures:
        for k, v in c.items():
            timings[k] = timings.get(k, 0.0) + float(v)
    for a in res.attempts:
        for k, v in a.timings.items():
            timings[k] = timings.get(k, 0.0) + float(v)
    info = {**info, "captures": res.captures}
    return TrialRecord(task.experiment, task.method, task.seed, task.trial, ts, objects,
                       res.attempts, timings, sum(a.sim_time for a in res.attempts),
                       time.perf_counter() - t0, info)


def run_normal(task: TrialTask) -> TrialRecord:
    """Table I: a scene of random library objects; the method's grasps are executed."""
    t0 = time.perf_counter()
    p = task.params
    ts = trial_seed(task.seed, "normal", task.trial)
    n = int(p.objects_per_scene)
    cfg = TabletopConfig(n_objects=n, seed=ts, x_range=SCENE_AREA[0], y_range=SCENE_AREA[1])
    try:
        world = World.build(cfg, library_for(p.objects_dir), width=int(p.render_width))
    except Exception as e:  # a scene that cannot be built is a recorded outcome
        return _crashed(task, ts, None, t0, e, {"requested": n})
    objects = object_truth(world)  # the scene as placed (ground truth, for the record)
    info = {"rules": p.rules, "requested": n, "placed": len(objects)}
    try:
        res = run_scene(world, method_for(task), int(p.max_attempts))
        return _finish(task, ts, objects, res, t0, info)
    except Exception as e:  # a crash is a recorded outcome, not a lost trial
        return _crashed(task, ts, world, t0, e, info)
    finally:
        world.close()


def kind_names(kind: str, objects_dir: str | None) -> list[str]:
    """The library's types of a hard kind (sorted; scaled instances not included)."""
    names = sorted(n for n in library_for(objects_dir).names() if kind_of(n) == kind)
    if not names:
        raise UnknownObjectError(f"the object library has no {kind!r} objects")
    return names


def demo_instance(kind: str, objects_dir: str | None) -> str:
    """The instance every demonstration of ``kind`` is recorded on (its first type)."""
    return kind_names(kind, objects_dir)[0]


def transfer_instances(kind: str, objects_dir: str | None) -> list[str]:
    """Instances of ``kind`` never demonstrated: the kind's other types, and the demonstrated
    type scaled by each of ``TRANSFER_SCALES`` (at random resting poses and yaw, like all)."""
    names = kind_names(kind, objects_dir)
    scaled = [library_for(objects_dir).get(names[0]).scaled(f).name
              for f in TRANSFER_SCALES]
    return [*names[1:], *scaled]


def run_hard(task: TrialTask) -> TrialRecord:
    """Tables II and III: one hard object at a new random pose; the top-ranked grasp runs."""
    t0 = time.perf_counter()
    p = task.params
    kind = str(p.kind)
    test_set = str(p.test_set)
    stream = f"{task.experiment}/{kind}/{test_set}"
    ts = trial_seed(task.seed, stream, task.trial)
    rng = trial_rng(task.seed, stream, task.trial, "instance")
    od = p.objects_dir
    pool = transfer_instances(kind, od) if test_set == "transfer" else [demo_instance(kind, od)]
    name = pool[int(rng.integers(len(pool)))]
    cfg = TabletopConfig(objects=(name,), seed=ts, x_range=HARD_AREA[0], y_range=HARD_AREA[1])
    info = {"kind": kind, "instance": name, "num_demos": p.num_demos,
            "similarity": p.similarity, "test_set": test_set, "rules": p.rules}
    try:
        world = World.build(cfg, hard_library_for(od), width=int(p.render_width))
    except Exception as e:
        return _crashed(task, ts, None, t0, e, info)
    objects = object_truth(world)
    try:
        res = run_scene(world, method_for(task), 1, top_only=True)
        return _finish(task, ts, objects, res, t0, info)
    except Exception as e:
        return _crashed(task, ts, world, t0, e, info)
    finally:
        world.close()


def _crashed(task: TrialTask, ts: int, world: World | None, t0: float, e: Exception,
             info: dict | None = None) -> TrialRecord:
    objects = object_truth(world) if world is not None else []
    attempts = [AttemptRecord(o["name"], o["category"], 1, False, False, "crashed")
                for o in objects]
    return TrialRecord(task.experiment, task.method, task.seed, task.trial, ts, objects,
                       attempts, {}, 0.0, time.perf_counter() - t0,
                       {**(info or {}), "error": f"{type(e).__name__}: {e}",
                        "traceback": traceback.format_exc(limit=6)})
