"""Build the real parts behind a session with no hardware: a seeded tabletop scene on the MuJoCo
twin, mink IK, the wrist and user cameras, the grasp engine over a demonstration library."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robots.arm import Arm
from robots.camera import Camera
from webteleop.demo_store import LibraryDemoStore
from webteleop.ports import Searcher
from webteleop.session import SessionConfig, TeleopSession

if TYPE_CHECKING:
    from grasping.demos.engine import EngineConfig
    from scenes.cameras import RenderThread


@dataclass
class TwinRig:
    """Everything a session over the twin needs (the scene is kept for its lifetime).

    Attributes:
        scene: the ``scenes.tabletop.TabletopScene``.
        arm: the connected ``MujocoArm``.
        kinematics: IK for the preview arm (its own instance: mink is not thread-safe).
        wrist_camera / user_camera: the simulated D435i on link6 and the ZED-like view.
        searcher: Search (detection + grasp engine).
        demos: the demonstration store (``--demos DIR``, or in memory).
        render: the thread that owns the cameras' GL contexts.
    """

    scene: Any
    arm: Arm
    kinematics: Any
    wrist_camera: Camera
    user_camera: Camera
    searcher: Searcher
    demos: LibraryDemoStore
    render: RenderThread

    def close(self) -> None:
        """Stop the arm, free the cameras' GL contexts, end the render thread."""
        try:
            self.arm.stop()
            self.arm.disconnect()
        finally:
            for cam in (self.wrist_camera, self.user_camera):
                cam.close()
            self.render.close()


def build_twin_rig(seed: int = 0, num_objects: int = 5, demos_dir: Path | None = None,
                   realtime: bool = False, noise: bool = True,
                   engine: EngineConfig | None = None) -> TwinRig:
    """A settled tabletop with ``num_objects`` random objects (seeded) and the twin on it.

    Args:
        seed: scene seed (object choice and placement).
        num_objects: objects on the table.
        demos_dir: demonstration library folder (None: in memory, lost at exit).
        realtime: run the twin's physics no faster than wall-clock time.
        noise: simulate the RealSense depth noise in the wrist camera.
        engine: the grasp engine's settings (``webteleop --engine.*``; None: the defaults).
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from grasping.demos import DemoLibrary
    from grasping.demos.engine import GraspEngine
    from robots.xarm6.kinematics import XArm6Kinematics
    from robots.xarm6.twin import TwinConfig
    from scenes.cameras import RenderThread
    from scenes.config import TabletopConfig
    from scenes.rig import TwinCell
    from webteleop.search import engine_searcher

    cell = TwinCell.build(TabletopConfig(n_objects=num_objects, seed=seed),
                          twin=TwinConfig(realtime=realtime))
    render = RenderThread()  # owns both cameras' GL contexts
    wrist, user = cell.snapshot_cameras(noise=noise, render=render)
    library = DemoLibrary(demos_dir)
    grasp_engine = GraspEngine(library, kinematics=XArm6Kinematics(), config=engine)
    return TwinRig(cell.scene, cell.arm, XArm6Kinematics(), wrist, user,
                   engine_searcher(grasp_engine),
                   LibraryDemoStore(library), render)


def session_for(rig: TwinRig, token: str | None = None,
                config: SessionConfig | None = None) -> TeleopSession:
    """The operator session over a rig (the twin's own detection pose)."""
    from robots.xarm6.kinematics import XArm6Kinematics
    from robots.xarm6.twin import detection_pose_joints

    q_detect = detection_pose_joints(XArm6Kinematics())  # solved once, on its own solver
    return TeleopSession(rig.arm, rig.kinematics, wrist_camera=rig.wrist_camera,
                         searcher=rig.searcher, demos=rig.demos, config=config, token=token,
                         detection_joints=q_detect.copy)
