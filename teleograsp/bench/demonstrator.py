"""The scripted demonstrator: gives a hard object's demonstration the way an operator would,
through :class:`webteleop.session.TeleopSession` (Initialize, Search, select the object, move the
gizmo through a few waypoints with the gripper, Save with a label).

It looks at the object as a person's eyes would, and this is all the ground truth it reads
(through :mod:`teleograsp.bench.scoring`): which detection in the Search result is the object
(the true segmentation of the view: the person clicks the object they mean), and the object's
true surface to choose where to grasp it (rim or across the narrow section); it then places the
gizmo with a few millimetres of error. Everything the engine later learns comes from what the
session recorded: the frame, the selected mask's cloud, the waypoints, the label. Every
demonstration of a kind is recorded on the kind's demonstration instance
(:func:`teleograsp.bench.runners.demo_instance`) at its own seeded pose.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from scenes.tabletop import TabletopConfig
from teleograsp.bench.oracle import MIN_TCP_Z, GeometricGrasp, centre_grasp, rim_grasp
from teleograsp.bench.pool import TrialTask
from teleograsp.bench.records import TrialRecord
from teleograsp.bench.runners import demo_instance
from teleograsp.bench.scoring import match_masks, object_truth, surface_world
from teleograsp.bench.seeding import trial_rng, trial_seed
from teleograsp.bench.world import HARD_AREA, World, library_for
from teleograsp.core.transforms import interp_pose, make_T, topdown_R

WIDE_KINDS = ("plate", "bowl")  # grasped on the rim
YAW_ERROR = np.deg2rad(2.0)  # rad, std of the operator's yaw error


def choose_grasp(kind: str, surface_world: NDArray) -> GeometricGrasp | None:
    """Where a person would grasp an object of ``kind`` (from its visible true geometry)."""
    if kind in WIDE_KINDS:
        return rim_grasp(surface_world) or centre_grasp(surface_world)
    return centre_grasp(surface_world) or rim_grasp(surface_world)


def demo_waypoints(T_start: NDArray, T_grasp: NDArray,
                   pregrasp: float = C.PREGRASP_DISTANCE) -> list[tuple[NDArray, bool]]:
    """The operator's trajectory: start, half-way, above the object, grasp (open), grasp
    (closed): 5 waypoints (``(T_world_tcp, gripper_closed)``), fewer than 10."""
    T_pre = T_grasp.copy()
    T_pre[:3, 3] -= pregrasp * T_grasp[:3, 2]
    return [(T_start, False), (interp_pose(T_start, T_pre, 0.5), False), (T_pre, False),
            (T_grasp, False), (T_grasp, True)]


def demo_dir(root: Path, kind: str, index: int) -> Path:
    return Path(root) / f"{kind}-{index}"


def run_demonstration(task: TrialTask) -> TrialRecord:
    """Record demonstration ``task.trial`` of ``task.params.kind`` into its own library
    folder ``params.root/<kind>-<index>``. The record says what the operator did."""
    from grasping.demos.library import DemoLibrary
    from robots.xarm6.kinematics import XArm6Kinematics
    from webteleop.demo_store import LibraryDemoStore
    from webteleop.search import detect_searcher
    from webteleop.session import TeleopSession

    t0 = time.perf_counter()
    p = task.params
    kind, index = str(p.kind), int(p.index)
    stream = f"demonstration/{kind}"
    ts = trial_seed(task.seed, stream, index)
    rng = trial_rng(task.seed, stream, index, "operator")
    name = demo_instance(kind, p.objects_dir)
    folder = demo_dir(Path(p.root), kind, index)
    if folder.exists():
        shutil.rmtree(folder)  # a half-written demo of an interrupted run
    cfg = TabletopConfig(objects=(name,), seed=ts, x_range=HARD_AREA[0], y_range=HARD_AREA[1])
    world = World.build(cfg, library_for(p.objects_dir), width=int(p.render_width))
    info: dict = {"kind": kind, "instance": name, "index": index, "folder": str(folder)}
    try:
        store = LibraryDemoStore(DemoLibrary(folder))
        session = TeleopSession(world.arm, XArm6Kinematics(), wrist_camera=world.camera,
                                searcher=detect_searcher(), demos=store,
                                detection_joints=world.q_detection.copy)
        session.initialize(wait=True)
        session.search(wait=True)
        dets = session.detections
        if not dets:
            raise RuntimeError(f"search found nothing: {session.status}")
        # The operator clicks the object they mean (their eyes tell them which one it is).
        targets, fracs, _ = match_masks(world, [np.asarray(d.mask, bool) for d in dets])
        mine = [k for k, t in enumerate(targets) if t == 0]
        if not mine:
            raise RuntimeError("the object was not among the detections")
        sel = max(mine, key=lambda k: fracs[k])
        session.select(sel)
        gg = choose_grasp(kind, surface_world(world, 0))
        if gg is None:
            raise RuntimeError("no grasp fits the gripper")
        sigma = float(p.placement_error)
        err = rng.normal(0.0, 1.0, 3) * np.array([sigma, sigma, 0.5 * sigma])  # z: sees the table
        pos = gg.position + err
        pos[2] = max(pos[2], MIN_TCP_Z)
        yaw = gg.yaw + float(rng.normal(0.0, YAW_ERROR))
        T_grasp = make_T(topdown_R(yaw), pos)
        session.set_follow_mode("pose")
        for T, closed in demo_waypoints(session.T_target, T_grasp):
            session.set_gripper(closed)
            upd = session.set_target(T)
            if not upd.accepted:
                raise RuntimeError(f"gizmo target refused: {upd.reason}")
            if session.record_waypoint() is None:
                raise RuntimeError(f"waypoint refused: {session.status}")
        recorded = len(session.waypoints)  # Save ends the recording (clears them)
        saved = session.save_demonstration(kind)
        if saved is None:
            raise RuntimeError(f"save refused: {session.status}")
        info.update(demo_id=saved, waypoints=recorded, grasp_kind=gg.kind,
                    placement_error_mm=np.round(1000 * err, 2).tolist(),
                    grasp_position=np.round(pos, 4).tolist(), grasp_yaw=yaw)
    except Exception as e:  # recorded; the experiments then run without this demonstration
        info["error"] = f"{type(e).__name__}: {e}"
    finally:
        world.close()
    return TrialRecord(task.experiment, task.method, task.seed, task.trial, ts,
                       object_truth(world), [], {}, 0.0, time.perf_counter() - t0, info)
