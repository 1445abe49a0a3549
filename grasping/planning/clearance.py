"""Table clearance of the gripper: its collision geometry checked against the table.

The gripper's parts (pads, fingers, knuckles, palm and the wrist camera's housing) are the boxes
of :func:`robots.xarm6.gripper.gripper_geometry`, read from the robot's MJCF and posed for the
opening; a TCP pose clears the table when every corner of every box lies ``clearance`` above it.
The same geometry is what the candidate check tests against the observed cloud.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from robots.xarm6.gripper import gripper_geometry

Array = NDArray[np.float64]


def gripper_points_tcp(width: float = C.GRIPPER_STROKE) -> Array:
    """(K, 3) the corners of the gripper's collision boxes in the TCP frame for an opening
    ``width`` (m, clipped to the stroke)."""
    return _corners(float(width)).copy()


@lru_cache(maxsize=256)
def _corners(width: float) -> Array:
    """:func:`gripper_points_tcp`, read-only and cached per opening (the engine and the
    planner check many poses at the few openings of the demonstrations and grasps)."""
    c = gripper_geometry().corners_at(width)
    c.setflags(write=False)
    return c


def gripper_points_world(T_world_tcp: NDArray, width: float = C.GRIPPER_STROKE) -> Array:
    """(K, 3) the gripper points of :func:`gripper_points_tcp` in the world frame."""
    T = np.asarray(T_world_tcp, dtype=np.float64)
    return _corners(float(width)) @ T[:3, :3].T + T[:3, 3]


def table_margin(T_world_tcp: NDArray, width: float = C.GRIPPER_STROKE,
                 table_z: float = C.TABLE_Z) -> float:
    """Height (m) of the gripper's lowest point above the table (negative: through it)."""
    T = np.asarray(T_world_tcp, dtype=np.float64)
    z = _corners(float(width)) @ T[2, :3] + T[2, 3]
    return float(z.min() - table_z)


def clears_table(T_world_tcp: NDArray, width: float = C.GRIPPER_STROKE,
                 table_z: float = C.TABLE_Z, clearance: float = 0.002) -> bool:
    """Whether every gripper point is at least ``clearance`` (m) above the table."""
    return table_margin(T_world_tcp, width, table_z) >= clearance
