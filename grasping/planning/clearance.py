"""Table clearance of the gripper: a few points along the xArm gripper checked against the table.

The TCP frame (z = approach, x = closing axis) carries the gripper: the fingertips at the TCP
either side of the closing axis, the finger pads above them, the gripper body and the flange
behind. A pose clears the table when every one of these points lies ``clearance`` above it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C

Array = NDArray[np.float64]

FINGER_THICKNESS = 0.008  # m, outer face of a finger beyond the opening
PAD_LENGTH = 0.045  # m, fingertip to the finger root along -approach
BODY_HALF_X = 0.045  # m, gripper body half width along the closing axis
BODY_HALF_Y = 0.03  # m, half depth across it


def gripper_points_tcp(width: float = C.GRIPPER_STROKE) -> Array:
    """(K, 3) points on the gripper in the TCP frame for an opening ``width`` (m)."""
    hx = 0.5 * min(max(width, 0.0), C.GRIPPER_STROKE) + FINGER_THICKNESS
    pts = [[0.0, 0.0, 0.0]]
    for sx in (-1.0, 1.0):
        pts += [[sx * hx, 0.0, 0.0], [sx * hx, 0.0, -PAD_LENGTH]]
        for sy in (-1.0, 1.0):
            for z in (-0.07, -0.12):
                pts.append([sx * BODY_HALF_X, sy * BODY_HALF_Y, z])
    pts.append([0.0, 0.0, -C.TCP_OFFSET_Z])  # the flange
    return np.asarray(pts, dtype=np.float64)


def gripper_points_world(T_world_tcp: NDArray, width: float = C.GRIPPER_STROKE) -> Array:
    """(K, 3) the gripper points of :func:`gripper_points_tcp` in the world frame."""
    T = np.asarray(T_world_tcp, dtype=np.float64)
    return gripper_points_tcp(width) @ T[:3, :3].T + T[:3, 3]


def table_margin(T_world_tcp: NDArray, width: float = C.GRIPPER_STROKE,
                 table_z: float = C.TABLE_Z) -> float:
    """Height (m) of the gripper's lowest point above the table (negative: through it)."""
    return float(gripper_points_world(T_world_tcp, width)[:, 2].min() - table_z)


def clears_table(T_world_tcp: NDArray, width: float = C.GRIPPER_STROKE,
                 table_z: float = C.TABLE_Z, clearance: float = 0.002) -> bool:
    """Whether every gripper point is at least ``clearance`` (m) above the table."""
    return table_margin(T_world_tcp, width, table_z) >= clearance
