"""Capture the detection frame in the MuJoCo twin: build a :class:`scenes.tabletop.TabletopScene`,
drive the arm (real physics, :class:`robots.xarm6.twin.MujocoArm`) to the detection pose and take
the wrist camera's RGB-D frame. Used by ``grasping detect --scene-seed`` and the scene tests.

Only the frame goes to perception; the scene (with its ground truth) is returned for scoring.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from scenes.view import detection_view_area
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp

# Where objects are placed: centres 3 cm inside the wrist image's footprint on the table at the
# detection pose (objects near the edge may be partly out of view: the perception tests and
# benchmark want those too; the app's scenes keep 5 cm, scenes.config.VIEW_AREA).
CAPTURE_AREA = detection_view_area(0.03)


@dataclass
class DetectionCapture:
    """A scene at the detection pose.

    Attributes:
        scene: the :class:`scenes.tabletop.TabletopScene` (ground truth for scoring only).
        arm: the connected :class:`robots.xarm6.twin.MujocoArm` driving it.
        camera: the :class:`scenes.cameras.WristCamera` (close it when done).
        frame: the captured frame.
    """

    scene: object
    arm: object
    camera: object
    frame: RGBDFrame

    def close(self) -> None:
        """Free the camera's renderer."""
        self.camera.close()  # type: ignore[attr-defined]


def capture_at_detection_pose(seed: int, num_objects: int, *, noise: bool = True,
                              objects: tuple[str, ...] | None = None,
                              categories: tuple[str, ...] | None = None,
                              graspable_only: bool = False,
                              x_range: tuple[float, float] = CAPTURE_AREA[0],
                              y_range: tuple[float, float] = CAPTURE_AREA[1]) -> DetectionCapture:
    """Build a seeded tabletop, move the arm to the detection pose and capture.

    Args:
        seed: the scene's seed (objects, poses, camera noise).
        num_objects: how many objects (ignored when ``objects`` is given).
        noise: the D435i depth-noise model (False = exact depth).
        objects: explicit object type names, or None = random from the library.
        categories: restrict the random choice to these categories.
        graspable_only: only objects that fit the gripper.
        x_range, y_range: where the objects' centres are placed (default:
            :data:`CAPTURE_AREA`).

    Raises:
        TeleograspError: the scene cannot be built or the pose not reached.
        ArmError: the arm stopped short of the detection pose (an object in its way).
    """
    from scenes.config import TabletopConfig
    from scenes.rig import TwinCell

    cell = TwinCell.build(TabletopConfig(n_objects=num_objects, seed=seed, objects=objects,
                                         categories=categories, graspable_only=graspable_only,
                                         x_range=x_range, y_range=y_range))
    cell.go_to_detection_pose()
    scene, arm = cell.scene, cell.arm
    camera = cell.wrist_camera(noise=noise)
    return DetectionCapture(scene, arm, camera, camera.capture())


def capture_detection_frame(seed: int, num_objects: int, *, noise: bool = True) -> RGBDFrame:
    """Just the frame of :func:`capture_at_detection_pose`."""
    cap = capture_at_detection_pose(seed, num_objects, noise=noise)
    try:
        return cap.frame
    finally:
        cap.close()


def execute_topdown(cap: DetectionCapture, grasp: Grasp,
                    object_index: int | None = None) -> float:
    """Execute ``grasp`` on the twin through the product's pick
    (:func:`grasping.planning.pick.execute_pick`: pre-grasp, descend, close, lift, 2 s hold,
    retreat to the detection pose) with real contact physics.

    Args:
        cap: the scene at the detection pose.
        grasp: the grasp to execute.
        object_index: the object to measure (ground truth, for scoring); None = the highest.

    Returns:
        How far the object had risen (m) at the end of the hold (for scoring only: ground truth
        object positions).

    Raises:
        TeleograspError: the pick could not be planned (unreachable, outside the workspace).
    """
    from grasping.planning.pick import execute_pick
    from grasping.planning.planner import GraspPlanner

    arm: Any = cap.arm
    scene: Any = cap.scene
    z0 = scene.object_positions()[:, 2].copy()
    plan = GraspPlanner(arm.kin).plan_pick(grasp, arm.get_state().q)
    rise = {"m": np.zeros_like(z0)}

    def at_stage(stage: str) -> None:
        if stage == "held":
            rise["m"] = scene.object_positions()[:, 2] - z0

    execute_pick(arm, plan, on_stage=at_stage)
    r = rise["m"]
    return float(r.max() if object_index is None else r[object_index])
