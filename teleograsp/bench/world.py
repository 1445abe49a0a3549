"""One benchmark world: a seeded tabletop scene, the twin arm at the detection pose, the wrist
camera and the pick planner. Ground truth about the scene is read only by
:mod:`teleograsp.bench.scoring` (and the oracle and the scripted demonstrator)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from grasping.planning.planner import GraspPlanner
from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.twin import MujocoArm, detection_pose_joints
from scenes.cameras import WristCamera
from scenes.library import ObjectLibrary
from scenes.rig import TwinCell
from scenes.tabletop import TabletopConfig, TabletopScene
from scenes.view import detection_view_area
from teleograsp.core.frame import RGBDFrame

# Where objects are placed (world x, y ranges, m): inside the wrist camera's footprint on the
# table from the detection pose, 6 cm in from its edges so "one picture" sees all five whole.
SCENE_AREA = detection_view_area(0.06)
HARD_AREA = detection_view_area(0.11)  # one (possibly wide) object: plates stay in view
HARD_KINDS = ("screwdriver", "mustard_bottle", "plate", "bowl", "screw")
TRANSFER_SCALES = (0.8, 1.25)  # Table II's scaled instances of a demonstrated mesh


def kind_of(name: str) -> str | None:
    """The hard kind of an object type name, or None (``screw`` never matches ``screwdriver``)."""
    for k in HARD_KINDS:
        if k in name:
            return k
    return None


@lru_cache(maxsize=4)
def library_for(objects_dir: str | None) -> ObjectLibrary:
    """The built-in object library, or the user's (``--objects DIR``), once per process."""
    if objects_dir is None:
        return ObjectLibrary.default()
    return ObjectLibrary.from_folder(Path(objects_dir))


@lru_cache(maxsize=4)
def hard_library_for(objects_dir: str | None) -> ObjectLibrary:
    """:func:`library_for` plus scaled instances (x0.8, x1.25) of every hard-kind type, for
    Table II's never-demonstrated instances."""
    base = library_for(objects_dir)
    extra = [base.get(n).scaled(f) for n in base.names() if kind_of(n) for f in TRANSFER_SCALES]
    return base.merged(ObjectLibrary(extra))


@lru_cache(maxsize=1)
def _kinematics() -> XArm6Kinematics:
    return XArm6Kinematics()


@lru_cache(maxsize=1)
def detection_joints() -> NDArray[np.float64]:
    return detection_pose_joints(XArm6Kinematics())


@dataclass
class World:
    """A built scene with its arm (connected, at the detection pose), camera and planner."""

    scene: TabletopScene
    arm: MujocoArm
    camera: WristCamera
    planner: GraspPlanner
    q_detection: NDArray[np.float64]
    capture_hooks: list[Callable[[RGBDFrame], None]] = field(default_factory=list)

    @classmethod
    def build(cls, config: TabletopConfig, library: ObjectLibrary, noise: bool = True,
              width: int = 640) -> World:
        os.environ.setdefault("MUJOCO_GL", "egl")
        kin = _kinematics()
        cell = TwinCell.build(config, library, kinematics=kin)
        q = detection_joints()
        cell.go_to_detection_pose(q, check=False)  # a blocked arm shows in the trial's outcome
        cell.arm.open_gripper()
        from teleograsp.core.frame import D435I_640x480

        K = D435I_640x480
        if width != K.width:
            K = K.scaled(width / K.width, width)
        cam = cell.wrist_camera(noise=noise, seed=config.seed, intrinsics=K)
        scene, arm = cell.scene, cell.arm
        return cls(scene, arm, cam, GraspPlanner(kin), q)

    def capture(self) -> tuple[RGBDFrame, float]:
        """A wrist-camera frame at the current (detection) pose and the seconds it took."""
        t0 = time.perf_counter()
        frame = self.camera.capture()
        dt = time.perf_counter() - t0
        for hook in self.capture_hooks:  # the scorer's bookkeeping (see teleograsp.bench.scoring)
            hook(frame)
        return frame, dt

    def look_over(self, point: NDArray[np.float64]) -> tuple[RGBDFrame, NDArray] | None:
        """Move the wrist camera to the detection height straight over ``point`` (world) and
        take a picture; None when the arm cannot look from there."""
        from teleograsp.core.errors import TeleograspError

        try:
            q = detection_pose_joints(_kinematics(), (float(point[0]), float(point[1])))
            self.arm.move_to_joints(q)
        except TeleograspError:
            return None
        return self.capture()[0], q

    def close(self) -> None:
        self.camera.close()
