"""The methods a trial compares, each a function ``(world, frame) -> Proposals``: the grasps to
execute *in the order to execute them*, decided by the method alone.

- ``ours``: the operator app's Search without demonstrations (:func:`grasping.search.
  detect_searcher`: segmentation, key points, the initial 4-DoF grasp), ranked as Execute ranks
  them (:meth:`grasping.search.SearchResult.ranked`).
- ``ours+demos``: the app's Search with the grasp engine over the demonstration library
  (:func:`grasping.search.engine_searcher`), same ranking; a learned grasp carries its
  demonstrated approach, which the pick runs.
- ``ours+demos`` with ``similarity`` ``rgb`` / ``rgbd`` (Table III): the same engine, the same
  settings and second looks, with an image encoder
  (:class:`teleograsp.bench.ablation.ImageEncoder`) in place of the point-cloud one.
- ``centroid``: the same segmentation; top-down at each mask's 3-D centroid, yaw 0.
- ``oracle-topdown``: the best top-down grasp from each object's true pose and shape: an upper
  reference that reads ground truth, named as such.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from grasping.perception.detect import DetectionConfig, DetectionResult, detect
from grasping.search import (
    SECOND_LOOKS,
    Searcher,
    SearchResult,
    detect_searcher,
    rank_for_execution,
    search_with_second_looks,
)
from robots.xarm6 import constants as C
from teleograsp.bench.oracle import MIN_TCP_Z, best_topdown
from teleograsp.bench.world import World
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, topdown_R, transform_points


@dataclass
class Proposal:
    """One grasp a method wants executed.

    Attributes:
        grasp: the grasp (its ``object_id`` indexes the method's detections).
        mask: (H, W) the detection's mask (None for the oracle, which reads no image).
        target: the true object index when the method knows it (the oracle only), else -1.
        stamp: the stamp of the frame the mask belongs to (a second look's own picture), or
            None for the trial's current picture.
    """

    grasp: Grasp
    mask: NDArray[np.bool_] | None
    target: int = -1
    stamp: float | None = None


@dataclass
class Proposals:
    """A method's answer for one frame: grasps in execution order, the masks of detections it
    proposed nothing for (with why: for the record), and stage timings (s)."""

    ranked: list[Proposal]
    without_grasp: list[tuple[NDArray[np.bool_] | None, str]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


Method = Callable[[World, RGBDFrame], Proposals]


def _detection_timings(t: dict[str, float]) -> dict[str, float]:
    return {"segmentation": t.get("segmentation", 0.0),
            "grasp": t.get("keypoints", 0.0) + t.get("pose", 0.0)}


def _engine_timings(t: dict[str, float]) -> dict[str, float]:
    """The grasp engine's stage timings (``EngineResult.timings``) as the tables report them."""
    return {"segmentation": t.get("detection_segmentation", 0.0),
            "grasp": t.get("detection", 0.0) - t.get("detection_segmentation", 0.0)
            + t.get("analysis", 0.0),
            "encoder": t.get("embed", 0.0) + t.get("similarity", 0.0) + t.get("library", 0.0)}


def from_search(res: SearchResult, timings: dict[str, float]) -> Proposals:
    """The product's Search result as the benchmark executes it: :meth:`SearchResult.ranked`."""
    dets = res.detections

    def stamp(i: int) -> float | None:
        f = res.frame_of(i)
        return None if f is None else float(f.stamp)

    ranked = [Proposal(g, np.asarray(dets[g.object_id].mask, bool), -1, stamp(g.object_id))
              for g in res.ranked() if 0 <= g.object_id < len(dets)]
    with_grasp = {p.grasp.object_id for p in ranked}
    rest: list[tuple[NDArray[np.bool_] | None, str]] = [
        (np.asarray(d.mask, bool), str(getattr(d, "rejection", None) or "no grasp"))
            for i, d in enumerate(dets) if i not in with_grasp]
    return Proposals(ranked, rest, timings)


class SearchMethod:
    """A method that is one of the app's searchers (``ours``, ``ours+demos``)."""

    def __init__(self, searcher: Searcher, engine: bool = False,
                 second_looks: int = SECOND_LOOKS) -> None:
        self.searcher = searcher
        self.engine = engine
        self.second_looks = second_looks

    def __call__(self, world: World, frame: RGBDFrame) -> Proposals:
        q0 = world.arm.get_state().q
        res = search_with_second_looks(frame, q0, self.searcher, world.look_over,
                                       self.second_looks)
        if len(res.frames) > 1:  # the camera moved for a second look: back for the pick
            world.arm.move_to_joints(world.q_detection)
        t = res.timings
        if not self.engine:
            return from_search(res, _detection_timings(t))
        return from_search(res, _engine_timings(t))


def propose_centroid(world: World, frame: RGBDFrame) -> Proposals:
    """Same segmentation; a top-down grasp at the mask's 3-D centroid, yaw 0, the initial
    grasp's depth rule (top minus finger depth) and the full opening; ranked by mask score."""
    res = detect(frame)
    t0 = time.perf_counter()
    grasps, masks, rest = [], {}, []
    for i, d in enumerate(res.detections):
        if len(d.points_camera) < 10:
            rest.append((np.asarray(d.mask, bool), "too few points"))
            continue
        pts = transform_points(frame.T_world_camera, d.points_camera)
        c = pts.mean(axis=0)
        top = float(np.percentile(pts[:, 2], 95))
        z = d.initial_grasp.position[2] if d.initial_grasp is not None else max(
            MIN_TCP_Z, top - 0.03)
        T = make_T(topdown_R(0.0), [c[0], c[1], z])
        grasps.append(Grasp(T, C.GRIPPER_STROKE, d.score, i, "centroid"))
        masks[i] = np.asarray(d.mask, bool)
    ranked = [Proposal(g, masks[g.object_id]) for g in rank_for_execution(grasps)]
    timings = _detection_timings(res.timings)
    timings["grasp"] = time.perf_counter() - t0
    return Proposals(ranked, rest, timings)


def propose_oracle(world: World, frame: RGBDFrame) -> Proposals:
    """Ground-truth pose and shape of every object still on the table: its best top-down
    grasp (an upper reference; reads the simulator's state)."""
    from teleograsp.bench.scoring import on_table, surface_world

    t0 = time.perf_counter()
    ranked = []
    for i in range(len(world.scene.object_names)):
        if not on_table(world, i):
            continue
        gg = best_topdown(surface_world(world, i))
        if gg is not None:
            ranked.append(Proposal(gg.grasp("oracle-topdown", i), None, target=i))
    return Proposals(ranked, [], {"grasp": time.perf_counter() - t0})


def ours(detection: DetectionConfig | None = None) -> Method:
    """``ours``: detection alone (``detection``: its settings, default ``DetectionConfig()``)."""
    if detection is None:
        return SearchMethod(detect_searcher())
    settings = detection

    def detect_with(frame: RGBDFrame) -> DetectionResult:
        return detect(frame, None, settings)

    return SearchMethod(detect_searcher(detect_with))


BASELINES: dict[str, Callable[[], Method]] = {
    "ours": ours, "centroid": lambda: propose_centroid, "oracle-topdown": lambda: propose_oracle}
