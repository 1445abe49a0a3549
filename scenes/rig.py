"""The twin cell: a seeded tabletop with the xArm6 on it, the arm's MuJoCo driver and its cameras.

The one place the twin world is put together: the operator app (:mod:`webteleop.wiring`), the
robot server's ``--twin``, the benchmark (:class:`teleograsp.bench.world.World`) and the
perception tools (:mod:`grasping.perception.scene_capture`) each build theirs with
:meth:`TwinCell.build`, and place objects where the wrist camera sees them from the detection
pose (the default of :class:`scenes.config.TabletopConfig`, computed from the camera by
:mod:`scenes.view`).

    cell = TwinCell.build(TabletopConfig(n_objects=5, seed=3))
    cell.go_to_detection_pose()          # raises if something stopped the arm
    camera = cell.wrist_camera()
    frame = camera.capture()
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.twin import MujocoArm, TwinConfig, detection_pose_joints
from scenes.cameras import RenderThread, SnapshotCamera, UserCamera, WristCamera
from scenes.config import TabletopConfig
from scenes.depth_noise import DepthNoiseConfig
from scenes.library import ObjectLibrary
from scenes.tabletop import TabletopScene
from teleograsp.core.errors import ArmError
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480

POSE_JOINT_TOL = 0.02
"""rad per joint: the arm must end this close to a pose it was sent to, or something stopped it
(an object wedged against the gripper) and the wrist camera's frame would be wrong."""
POSE_POSITION_TOL = 0.005
"""m of TCP position, likewise."""


@dataclass
class TwinCell:
    """A built tabletop scene and the connected twin arm that stands in it.

    Attributes:
        scene: the scene (its ground truth is for scoring and oracles only).
        arm: the connected :class:`robots.xarm6.twin.MujocoArm` driving ``scene``'s arm.
    """

    scene: TabletopScene
    arm: MujocoArm

    @classmethod
    def build(cls, config: TabletopConfig | None = None, library: ObjectLibrary | None = None,
              twin: TwinConfig | None = None,
              kinematics: XArm6Kinematics | None = None) -> TwinCell:
        """Build and settle the scene, then connect the twin arm in it.

        Args:
            config: the scene (default: five random objects in the wrist camera's view).
            library: the objects to draw from (default: the built-in library).
            twin: the arm driver's settings (real time, safety workspace).
            kinematics: the IK the arm plans with (default: a new one).

        Raises:
            TeleograspError: the scene cannot be built (unknown object, nothing fits).
        """
        scene = TabletopScene.build(config, library)
        arm = MujocoArm(scene.model, scene.data, twin, kinematics=kinematics)
        arm.connect()
        return cls(scene, arm)

    def go_to_detection_pose(self, q: NDArray[np.float64] | None = None,
                             check: bool = True) -> NDArray[np.float64]:
        """Move the arm to the detection pose (or to ``q``) and return its joints (6,).

        Args:
            q: the joints to go to (default: :func:`robots.xarm6.twin.detection_pose_joints`).
            check: raise unless the arm got there untouched (:meth:`check_reached`).

        Raises:
            ArmError: ``check`` and the arm stopped short or an object touches it.
        """
        q_goal = detection_pose_joints(self.arm.kin) if q is None else np.asarray(q, float)
        self.arm.move_to_joints(q_goal)
        if check:
            self.check_reached(q_goal, "the detection pose "
                               f"(scene seed {self.scene.config.seed})")
        return q_goal

    def check_reached(self, q_goal: NDArray[np.float64], what: str) -> None:
        """Raise unless the arm stands at ``q_goal`` (6,) rad within :data:`POSE_JOINT_TOL` per
        joint and :data:`POSE_POSITION_TOL` of TCP position, with no object touching it (an
        object wedged on the gripper rides along and blinds the wrist camera).

        Raises:
            ArmError: it does not; the message names the pose and the error or the objects.
        """
        state = self.arm.get_state()
        joint_err = float(np.max(np.abs(state.q - q_goal)))
        T_goal = self.arm.T_world_base @ self.arm.kin.fk(q_goal)
        tcp_err = float(np.linalg.norm(state.T_world_tcp[:3, 3] - T_goal[:3, 3]))
        if joint_err > POSE_JOINT_TOL or tcp_err > POSE_POSITION_TOL:
            raise ArmError(f"the arm did not reach {what}: joints off by up to {joint_err:.3f} "
                           f"rad, TCP {1000 * tcp_err:.1f} mm away (something is in its way?)")
        touching = sorted({self.scene.object_names[i] for i in self.arm_contacts()})
        if touching:
            raise ArmError(f"at {what} the arm touches {', '.join(touching)}: the object is in "
                           "the arm's way and the wrist camera's view would be wrong")

    def arm_contacts(self) -> list[int]:
        """Indices of the scene's objects in contact with the arm (gripper included) now."""
        m, d = self.scene.model, self.scene.data
        obj = self.scene.geom_object
        is_arm = (m.geom_bodyid != 0) & (obj < 0)
        out = []
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if is_arm[g1] and obj[g2] >= 0:
                out.append(int(obj[g2]))
            elif is_arm[g2] and obj[g1] >= 0:
                out.append(int(obj[g1]))
        return out

    def wrist_camera(self, noise: bool | DepthNoiseConfig = True, seed: int | None = None,
                     intrinsics: CameraIntrinsics = D435I_640x480) -> WristCamera:
        """The wrist D435i, rendered on the caller's thread.

        Args:
            noise: the depth-noise model (False = exact depth).
            seed: the noise's seed (default: the scene's).
            intrinsics: the image size and intrinsics.
        """
        s = self.scene.config.seed if seed is None else seed
        return WristCamera(self.scene.model, self.scene.data, noise=noise, seed=s,
                           geom_object=self.scene.geom_object, intrinsics=intrinsics)

    def snapshot_cameras(self, noise: bool | DepthNoiseConfig = True,
                         render: RenderThread | None = None
                         ) -> tuple[SnapshotCamera, SnapshotCamera]:
        """The wrist and the user camera for use from several threads while physics runs
        (:class:`scenes.cameras.SnapshotCamera`: each capture renders a snapshot of the state).

        Args:
            noise: the depth-noise model of both.
            render: the render thread both use (None: each starts its own).

        The noise seeds are the scene's (wrist) and the scene's plus one (user).
        """
        seed, go = self.scene.config.seed, self.scene.geom_object
        wrist = SnapshotCamera(lambda m, d: WristCamera(m, d, noise=noise, seed=seed,
                                                        geom_object=go),
                               self.scene.model, self.scene.data, self.arm.lock, render)
        user = SnapshotCamera(lambda m, d: UserCamera(m, d, noise=noise, seed=seed + 1,
                                                      geom_object=go),
                              self.scene.model, self.scene.data, self.arm.lock, render)
        return wrist, user

    def close(self) -> None:
        """Stop and disconnect the arm (cameras are closed by whoever took them)."""
        try:
            self.arm.stop()
        finally:
            self.arm.disconnect()
