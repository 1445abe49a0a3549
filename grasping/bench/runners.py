"""Task runners (module-level, picklable): one trial task -> one :class:`TrialRecord`.

Each builds its own world from the trial's seed, so a record depends on (seed, experiment,
trial, method) only. Heavy state (the encoder, demonstration libraries) is cached per process.
"""

from __future__ import annotations

import time
import traceback
from functools import lru_cache
from pathlib import Path

from grasping.bench.methods import BASELINES, EngineProposer, Proposer
from grasping.bench.pool import TrialTask
from grasping.bench.records import AttemptRecord, TrialRecord
from grasping.bench.seeding import trial_rng, trial_seed
from grasping.bench.trial import SceneResult, run_scene
from grasping.bench.world import HARD_AREA, SCENE_AREA, World, library_for
from scenes.tabletop import TabletopConfig


@lru_cache(maxsize=16)
def _engine_proposer(demo_dirs: tuple[str, ...], similarity: str = "pointcloud",
                     weights_dir: str | None = None) -> Proposer:
    """A proposer over the demonstrations stored in ``demo_dirs`` (loaded into memory)."""
    from grasping.demos.engine import GraspEngine
    from grasping.demos.library import DemoLibrary

    lib = DemoLibrary(None)
    for d in demo_dirs:
        for demo in DemoLibrary(Path(d)).list():
            lib.add(demo)
    if similarity == "pointcloud":
        return EngineProposer(GraspEngine(lib))
    from grasping.bench.image_engine import ImageEngineProposer

    return ImageEngineProposer(lib, similarity, None if weights_dir is None else Path(weights_dir))


def proposer_for(task: TrialTask) -> Proposer:
    method = task.method
    if method in BASELINES:
        return BASELINES[method]
    dirs = tuple(task.params.get("demo_dirs", ()))
    own = task.params.get("objects_dir") is not None  # the user's objects: encoders in the cache
    return _engine_proposer(dirs, str(task.params.get("similarity", "pointcloud")),
                            task.params.get("cache") if own else None)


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
    """Table I: a scene of random library objects; every detected object is grasped."""
    t0 = time.perf_counter()
    p = task.params
    ts = trial_seed(task.seed, "normal", task.trial)
    cfg = TabletopConfig(n_objects=int(p["objects_per_scene"]), seed=ts,
                         x_range=SCENE_AREA[0], y_range=SCENE_AREA[1])
    world = World.build(cfg, p.get("objects_dir"), width=int(p.get("render_width", 640)))
    objects = world.object_truth()  # the scene as placed (ground truth, for the record)
    try:
        res = run_scene(world, proposer_for(task), int(p.get("max_attempts", 2)))
        return _finish(task, ts, objects, res, t0, {})
    except Exception as e:  # a crash is a recorded outcome, not a lost trial
        return _crashed(task, ts, world, t0, e)
    finally:
        world.close()


def hard_instance(kind: str, objects_dir: str | None, rng) -> str:  # noqa: ANN001
    """A random library type of a hard kind (``screw`` never matches ``screwdriver``)."""
    names = kind_names(kind, objects_dir)
    return names[int(rng.integers(len(names)))]


def kind_of(name: str) -> str | None:
    """The hard kind of an object type name, or None."""
    for k in ("screwdriver", "mustard_bottle", "plate", "bowl", "screw"):
        if k in name:
            return k
    return None


def kind_names(kind: str, objects_dir: str | None) -> list[str]:
    from grasping.errors import UnknownObjectError

    names = [n for n in library_for(objects_dir).names() if kind_of(n) == kind]
    if not names:
        raise UnknownObjectError(f"the object library has no {kind!r} objects")
    return names


def run_hard(task: TrialTask) -> TrialRecord:
    """Tables II and III: one hard object at a new random pose; one attempt."""
    t0 = time.perf_counter()
    p = task.params
    kind = str(p["kind"])
    ts = trial_seed(task.seed, f"{task.experiment}/{kind}", task.trial)
    rng = trial_rng(task.seed, f"{task.experiment}/{kind}", task.trial, "instance")
    name = hard_instance(kind, p.get("objects_dir"), rng)
    cfg = TabletopConfig(objects=(name,), seed=ts, x_range=HARD_AREA[0], y_range=HARD_AREA[1])
    world = World.build(cfg, p.get("objects_dir"), width=int(p.get("render_width", 640)))
    info = {"kind": kind, "instance": name, "num_demos": p.get("num_demos"),
            "similarity": p.get("similarity", "pointcloud")}
    objects = world.object_truth()
    try:
        res = run_scene(world, proposer_for(task), 1, only={0})
        return _finish(task, ts, objects, res, t0, info)
    except Exception as e:
        return _crashed(task, ts, world, t0, e, info)
    finally:
        world.close()


def _crashed(task: TrialTask, ts: int, world: World | None, t0: float, e: Exception,
             info: dict | None = None) -> TrialRecord:
    objects = world.object_truth() if world is not None else []
    attempts = [AttemptRecord(o["name"], o["category"], 1, False, False, "crashed")
                for o in objects]
    return TrialRecord(task.experiment, task.method, task.seed, task.trial, ts, objects,
                       attempts, {}, 0.0, time.perf_counter() - t0,
                       {**(info or {}), "error": f"{type(e).__name__}: {e}",
                        "traceback": traceback.format_exc(limit=6)})
