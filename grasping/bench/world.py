"""One benchmark world: a seeded tabletop scene, the twin arm at the detection pose, the wrist
camera, the planner; plus ground-truth helpers for scoring (detection <-> object matching)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from grasping.frame import RGBDFrame
from grasping.planning.planner import GraspPlanner
from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.twin import MujocoArm, detection_pose_joints
from scenes.cameras import WristCamera
from scenes.library import ObjectLibrary
from scenes.tabletop import TabletopConfig, TabletopScene

MATCH_MIN_FRACTION = 0.5  # a detection belongs to the object covering most of its mask ...
MIN_VISIBLE_PIXELS = 30  # ... and an object counts as visible with this many pixels
# Where objects are placed (world x, y ranges, m): inside the wrist camera's view from the
# detection pose (x 0.22..0.58, y -0.23..0.23 on the table), so "one picture" sees them all.
SCENE_AREA = ((0.28, 0.52), (-0.17, 0.17))
HARD_AREA = ((0.33, 0.47), (-0.12, 0.12))  # one (possibly wide) object: plates stay in view


@lru_cache(maxsize=4)
def library_for(objects_dir: str | None) -> ObjectLibrary:
    """The built-in object library, or the user's (``--objects DIR``), once per process."""
    if objects_dir is None:
        return ObjectLibrary.default()
    return ObjectLibrary.from_folder(Path(objects_dir))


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

    @classmethod
    def build(cls, config: TabletopConfig, objects_dir: str | None = None, noise: bool = True,
              width: int = 640) -> World:
        os.environ.setdefault("MUJOCO_GL", "egl")
        scene = TabletopScene.build(config, library_for(objects_dir))
        kin = _kinematics()
        arm = MujocoArm(scene.model, scene.data, kinematics=kin)
        arm.connect()
        q = detection_joints()
        arm.move_to_joints(q)
        arm.open_gripper()
        from grasping.frame import D435I_640x480

        K = D435I_640x480
        if width != K.width:
            from grasping.frame import CameraIntrinsics

            s = width / K.width
            K = CameraIntrinsics(width, int(round(K.height * s)), K.fx * s, K.fy * s, K.cx * s,
                                 K.cy * s)
        cam = WristCamera(scene.model, scene.data, noise=noise, seed=config.seed,
                          geom_object=scene.geom_object, intrinsics=K)
        return cls(scene, arm, cam, GraspPlanner(kin), q)

    def capture(self) -> tuple[RGBDFrame, float]:
        """A wrist-camera frame at the current (detection) pose and the seconds it took."""
        t0 = time.perf_counter()
        frame = self.camera.capture()
        return frame, time.perf_counter() - t0

    def close(self) -> None:
        self.camera.close()

    # --- ground truth: scoring only ----------------------------------------------------
    def object_truth(self) -> list[dict]:
        """Name, type, category, position and orientation of every object (for the record)."""
        poses = self.scene.object_poses()
        lib = self.scene.library
        out = []
        for name, typ in zip(self.scene.object_names, self.scene.object_types):
            T = poses[name]
            from grasping.transforms import R_to_quat_wxyz

            out.append({"name": name, "type": typ, "category": lib.get(typ).category,
                        "position": np.round(T[:3, 3], 4).tolist(),
                        "quat_wxyz": np.round(R_to_quat_wxyz(T[:3, :3]), 4).tolist()})
        return out

    def match(self, masks: list[NDArray[np.bool_]]) -> tuple[list[int], list[float], set[int]]:
        """Ground-truth object of each detection mask (-1: none), the fraction of the mask it
        covers, and the set of objects visible in the current view. Scoring only."""
        seg = self.camera.segmentation()
        n = len(self.scene.object_names)
        visible = {i for i in range(n) if int((seg == i).sum()) >= MIN_VISIBLE_PIXELS}
        out, frac = [], []
        for m in masks:
            ids = seg[m]
            ids = ids[ids >= 0]
            if len(ids) == 0:
                out.append(-1)
                frac.append(0.0)
                continue
            counts = np.bincount(ids, minlength=n)
            best = int(counts.argmax())
            out.append(best)
            frac.append(float(counts[best] / max(int(m.sum()), 1)))
        return out, frac, visible

    def surface_world(self, index: int, n: int = 3000) -> NDArray[np.float64]:
        """(n, 3) points on object ``index``'s surface at its true pose. Scoring / oracle only."""
        name = self.scene.object_names[index]
        T = self.scene.object_poses()[name]
        pts = self.scene.library.get(self.scene.object_types[index]).sample_surface(n)
        return pts @ T[:3, :3].T + T[:3, 3]

    def on_table(self, index: int) -> bool:
        """Whether object ``index`` is still on the table (not picked and parked, not fallen
        off): within the table's footprint, not below its top."""
        p = self.scene.object_positions()[index]
        hx, hy = self.scene.config.table_half
        return bool(abs(p[0] - 0.35) <= hx and abs(p[1]) <= hy and -0.05 < p[2] < 0.6)
