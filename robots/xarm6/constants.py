"""Facts about the xArm6 + xArm Gripper shared by the twin, the real driver and the planners.

Frames: world = robot base (metres, z up). ``T_link6_tcp``: the TCP between the fingertips,
z = approach (along link6 z), x = closing axis (link6 y). ``T_link6_camera``: the wrist RealSense
D435i optical frame (OpenCV: x right, y down, z forward) in link6, the eye-in-hand calibration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.transforms import inv_T, make_T

JOINT_NAMES: tuple[str, ...] = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
# Joint limits (rad) as in pybullet_data/xarm/xarm6_with_gripper.urdf and the xArm6 manual.
JOINT_LOWER = np.array([-2 * np.pi, -2.059, -3.927, -2 * np.pi, -1.69297, -2 * np.pi])
JOINT_UPPER = np.array([2 * np.pi, 2.0944, 0.19198, 2 * np.pi, np.pi, 2 * np.pi])
JOINT_SPEED_LIMIT = np.pi  # rad/s, every joint
DEFAULT_TCP_SPEED = 0.25  # m/s
MAX_TCP_SPEED = 1.0  # m/s (xArm6 spec)
REACH = 0.7  # m

# Gripper: stroke 0-85 mm; URDF drive_joint 0 (open) .. 0.85 rad (closed).
GRIPPER_STROKE = 0.085
GRIPPER_DRIVE_OPEN = 0.0
GRIPPER_DRIVE_CLOSED = 0.85
GRIPPER_MAX_FORCE = 50.0  # N per the xArm Gripper's spec (grip force, continuous)
# The pick opens this much wider than a grasp's width before the descent (clipped to the
# stroke); the grasp check tests the gripper at that opening, as the planner does.
GRIPPER_OPEN_MARGIN = 0.02
# Least height of any gripper point above the table on a pick's path (the planner's check).
GRIPPER_TABLE_CLEARANCE = 0.002
# The pads as the MJCF's ``left_pad``/``right_pad`` collision boxes describe them (the whole
# gripper's geometry is :func:`robots.xarm6.gripper.gripper_geometry`, read from the MJCF; a test
# checks these numbers against it): 40 mm long along the approach, 29 mm wide across the closing
# axis; closed, their tips reach 2.5 mm beyond the TCP, so their centre is 17.5 mm behind it.
PAD_LENGTH = 0.040
PAD_WIDTH = 0.029
PAD_TIP_BEYOND_TCP = 0.0025
PAD_CENTRE_BEHIND_TCP = 0.5 * PAD_LENGTH - PAD_TIP_BEYOND_TCP

# TCP 172 mm along link6 z (UFACTORY's TCP offset for the xArm Gripper), between the pads.
TCP_OFFSET_Z = 0.172
R_LINK6_TCP = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
T_LINK6_TCP = make_T(R_LINK6_TCP, [0.0, 0.0, TCP_OFFSET_Z])

# Wrist camera: 75 mm off the flange axis along link6 x (away from the finger plane, so the
# fingers stay out of view), 30 mm along z, looking along the approach. Image x (right) runs along
# the closing axis (link6 y), image y (down) along link6 -x, optical z along link6 z.
T_LINK6_CAMERA = make_T(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                        [0.075, 0.0, 0.03])


def T_world_camera_from_tcp(T_world_tcp: NDArray, T_link6_camera: NDArray | None = None
                            ) -> NDArray[np.float64]:
    """The wrist camera's optical frame (4, 4) when the TCP is at ``T_world_tcp`` (4, 4):
    world <- link6 <- camera, through the eye-in-hand pose ``T_link6_camera`` (4, 4; default
    the nominal :data:`T_LINK6_CAMERA`, or a cell's calibrated one)."""
    X = T_LINK6_CAMERA if T_link6_camera is None else np.asarray(T_link6_camera, np.float64)
    return np.asarray(T_world_tcp, dtype=np.float64) @ inv_T(T_LINK6_TCP) @ X


def T_world_tcp_from_camera(T_world_camera: NDArray, T_link6_camera: NDArray | None = None
                            ) -> NDArray[np.float64]:
    """The TCP pose (4, 4) that puts the wrist camera at ``T_world_camera`` (4, 4); the inverse
    of :func:`T_world_camera_from_tcp`."""
    X = T_LINK6_CAMERA if T_link6_camera is None else np.asarray(T_link6_camera, np.float64)
    return np.asarray(T_world_camera, dtype=np.float64) @ inv_T(X) @ T_LINK6_TCP

# Detection pose: camera looking straight down, 0.45 m above the table (table top is z = 0).
DETECTION_HEIGHT = 0.45
# Where the wrist camera sits (world x, y, m) at the detection pose: over the middle of the table.
DETECTION_CAMERA_XY = (0.40, 0.0)
PREGRASP_DISTANCE = 0.15
TABLE_Z = 0.0


def pybullet_data_dir() -> Path:
    """The pybullet wheel's data folder (robot and object meshes are loaded from it)."""
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def xarm_mesh_dir() -> Path:
    return pybullet_data_dir() / "xarm"


HERE = Path(__file__).resolve().parent
URDF_PATH_RELATIVE = "xarm/xarm6_with_gripper.urdf"
