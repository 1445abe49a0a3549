"""Where on the table the wrist camera sees from the detection pose: the area object centres are
placed in, so that a scene the operator opens has every object in the first picture.

The footprint is computed from the camera (intrinsics, the eye-in-hand mount and the detection
pose: 0.45 m above the table, looking straight down), not written as numbers, so it follows a
change of any of them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import CameraIntrinsics, D435I_640x480
from teleograsp.core.transforms import make_T, topdown_R

Area = tuple[tuple[float, float], tuple[float, float]]
"""((x_min, x_max), (y_min, y_max)), world metres."""

VIEW_MARGIN = 0.05
"""Metres kept between an object's centre and the image's edge on the table: the half-size of
most library objects, so a placed object is seen whole."""


def detection_camera_pose(camera_xy: tuple[float, float] = C.DETECTION_CAMERA_XY,
                          height: float = C.DETECTION_HEIGHT,
                          table_z: float = C.TABLE_Z) -> NDArray[np.float64]:
    """``T_world_camera`` (4, 4) of the wrist camera at the detection pose (as
    :func:`robots.xarm6.twin.detection_pose_joints` places it: straight down, the gripper's
    closing axis along world y)."""
    T = C.T_world_camera_from_tcp(make_T(topdown_R(-np.pi / 2), [0.0, 0.0, 0.0]))
    T[:3, 3] = [camera_xy[0], camera_xy[1], table_z + height]
    return T


def detection_view_area(margin: float = VIEW_MARGIN,
                        intrinsics: CameraIntrinsics = D435I_640x480,
                        T_world_camera: NDArray | None = None,
                        table_z: float = C.TABLE_Z) -> Area:
    """The table area whose points are at least ``margin`` inside the wrist image's footprint on
    the table (the camera at ``T_world_camera``, default the detection pose).

    Raises:
        InvalidInputError: the margin leaves no area, or the camera does not look at the table.
    """
    T = detection_camera_pose(table_z=table_z) if T_world_camera is None \
        else np.asarray(T_world_camera, dtype=np.float64)
    K = intrinsics
    u = np.array([0.0, K.width, 0.0, K.width])
    v = np.array([0.0, 0.0, K.height, K.height])
    rays_world = (T[:3, :3] @ K.rays(u, v).T).T  # (4, 3) from the camera centre
    if np.any(rays_world[:, 2] >= -1e-9):
        raise InvalidInputError("the camera does not look down at the table")
    s = (table_z - T[2, 3]) / rays_world[:, 2]
    corners = T[:3, 3] + s[:, None] * rays_world
    xs, ys = np.sort(corners[:, 0]), np.sort(corners[:, 1])
    # the inner pair of each axis: an axis-aligned rectangle inside a (slightly turned) footprint
    x = (float(xs[1]) + margin, float(xs[2]) - margin)
    y = (float(ys[1]) + margin, float(ys[2]) - margin)
    if x[0] >= x[1] or y[0] >= y[1]:
        raise InvalidInputError(f"a margin of {margin} m leaves no table area in view")
    return x, y
