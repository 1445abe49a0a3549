"""The methods a trial compares: ``ours`` (the initial grasp), ``ours+demos`` (the grasp engine
over the demonstration library), and the baselines ``centroid`` (top-down at the mask centroid,
yaw 0) and ``oracle-topdown`` (the best top-down grasp from the true object pose: an upper
reference that reads ground truth, named as such)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from grasping.bench.oracle import MIN_TCP_Z, best_topdown
from grasping.bench.world import World
from grasping.frame import RGBDFrame
from grasping.grasp import Grasp
from grasping.perception.detect import detect
from grasping.transforms import make_T, topdown_R, transform_points
from robots.xarm6 import constants as C


@dataclass
class Proposal:
    """One object a method wants to grasp.

    Attributes:
        mask: (H, W) its detection mask (None for the oracle, which reads no image).
        grasp: the grasp to execute, or None (then ``rejection`` says why).
        target: ground-truth object index when the method knows it (oracle only), else -1.
    """

    mask: NDArray[np.bool_] | None
    grasp: Grasp | None
    rejection: str | None = None
    target: int = -1
    info: dict = field(default_factory=dict)


Proposer = Callable[[World, RGBDFrame], tuple[list[Proposal], dict[str, float]]]


def _detection_timings(t: dict[str, float]) -> dict[str, float]:
    return {"segmentation": t.get("segmentation", 0.0),
            "grasp": t.get("keypoints", 0.0) + t.get("pose", 0.0)}


def propose_ours(world: World, frame: RGBDFrame) -> tuple[list[Proposal], dict[str, float]]:
    """The paper's grasp pose control: segmentation, key points, initial 4-DoF grasp."""
    res = detect(frame)
    props = [Proposal(d.mask, d.initial_grasp, d.rejection) for d in res.detections]
    return props, _detection_timings(res.timings)


def propose_centroid(world: World, frame: RGBDFrame) -> tuple[list[Proposal], dict[str, float]]:
    """Same segmentation; a top-down grasp at the mask's 3-D centroid, yaw 0, the initial
    grasp's depth rule (top minus finger depth) and the full opening."""
    res = detect(frame)
    t0 = time.perf_counter()
    props = []
    for d in res.detections:
        if len(d.points_camera) < 10:
            props.append(Proposal(d.mask, None, "too few points"))
            continue
        pts = transform_points(frame.T_world_camera, d.points_camera)
        c = pts.mean(axis=0)
        top = float(np.percentile(pts[:, 2], 95))
        z = d.initial_grasp.position[2] if d.initial_grasp is not None else max(
            MIN_TCP_Z, top - 0.03)
        T = make_T(topdown_R(0.0), [c[0], c[1], z])
        props.append(Proposal(d.mask, Grasp(T, C.GRIPPER_STROKE, d.score, d.object_id,
                                            "centroid")))
    timings = _detection_timings(res.timings)
    timings["grasp"] = time.perf_counter() - t0
    return props, timings


def propose_oracle(world: World, frame: RGBDFrame) -> tuple[list[Proposal], dict[str, float]]:
    """Ground-truth pose and shape of every object still on the table: its best top-down
    grasp (an upper reference; reads the simulator's state)."""
    t0 = time.perf_counter()
    props = []
    for i in range(len(world.scene.object_names)):
        if not world.on_table(i):
            continue
        gg = best_topdown(world.surface_world(i))
        props.append(Proposal(None, None if gg is None else gg.grasp("oracle-topdown", i),
                              None if gg is not None else "no top-down grasp fits", target=i))
    return props, {"grasp": time.perf_counter() - t0}


class EngineProposer:
    """``ours+demos``: :class:`grasping.demos.engine.GraspEngine` over a demonstration library
    (built once per process and reused across trials)."""

    def __init__(self, engine) -> None:  # noqa: ANN001 - GraspEngine, imported lazily
        self.engine = engine

    def __call__(self, world: World, frame: RGBDFrame) -> tuple[list[Proposal], dict[str, float]]:
        res = self.engine.propose(frame, q_start=world.q_detection)
        t = res.timings
        timings = {"segmentation": t.get("detection_segmentation", 0.0),
                   "grasp": t.get("detection", 0.0) - t.get("detection_segmentation", 0.0)
                   + t.get("analysis", 0.0),
                   "encoder": t.get("embed", 0.0) + t.get("similarity", 0.0)
                   + t.get("library", 0.0)}
        props = [Proposal(o.detection.mask, o.grasp, None if o.grasp is not None else o.rule,
                          info={"rule": o.rule, "label": o.label, "similarity": o.similarity})
                 for o in res.objects]
        return props, timings


BASELINES: dict[str, Proposer] = {"ours": propose_ours, "centroid": propose_centroid,
                                  "oracle-topdown": propose_oracle}
