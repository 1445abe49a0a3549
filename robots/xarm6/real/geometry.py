"""The xArm controller's geometry: its pose format and a closed-form flange FK.

The SDK speaks poses as ``[x, y, z, roll, pitch, yaw]`` in millimetres and radians (with
``is_radian=True``), fixed-axis roll-pitch-yaw: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``, of the
flange (link6) in the controller's base frame when the controller's TCP offset is zero (the
driver sets it so).

:func:`T_base_flange` is the forward kinematics of the xArm6 as UFACTORY's URDF gives it (the
``pybullet_data/xarm/xarm6_with_gripper.urdf`` joint origins, exact quarter turns). The driver
uses it to check every joint-space path against the workspace *before* a command reaches the
controller, without loading MuJoCo or mink.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import make_T, rot_x, rot_y, rot_z

Array = NDArray[np.float64]
_H = np.pi / 2

# (roll about x, xyz) of each joint origin in its parent link (metres, radians); every joint
# then turns about its local z.
_JOINT_ORIGINS: tuple[tuple[float, tuple[float, float, float]], ...] = (
    (0.0, (0.0, 0.0, 0.267)),
    (-_H, (0.0, 0.0, 0.0)),
    (0.0, (0.0535, -0.2845, 0.0)),
    (-_H, (0.0775, 0.3425, 0.0)),
    (_H, (0.0, 0.0, 0.0)),
    (-_H, (0.076, 0.097, 0.0)),
)
_ORIGIN_T = tuple(make_T(rot_x(r), t) for r, t in _JOINT_ORIGINS)


def T_base_flange(q: ArrayLike) -> Array:
    """Pose (4, 4) of the flange (link6) in the arm base frame for joint angles ``q`` (6,) rad."""
    q = np.asarray(q, dtype=np.float64).reshape(-1)
    if q.shape != (6,):
        raise InvalidInputError(f"q must have 6 joint angles, got shape {q.shape}")
    T = np.eye(4)
    for T_origin, qi in zip(_ORIGIN_T, q):
        T = T @ T_origin @ make_T(rot_z(float(qi)))
    return T


def xarm_pose_to_T(pose: Sequence[float] | ArrayLike) -> Array:
    """SDK pose ``[x mm, y mm, z mm, roll, pitch, yaw]`` (rad) -> transform (4, 4) in metres."""
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape != (6,) or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"xArm pose must be 6 finite numbers, got {p.tolist()}")
    R = rot_z(p[5]) @ rot_y(p[4]) @ rot_x(p[3])
    return make_T(R, p[:3] / 1000.0)


def T_to_xarm_pose(T: ArrayLike) -> list[float]:
    """Transform (4, 4) in metres -> SDK pose ``[x mm, y mm, z mm, roll, pitch, yaw]`` (rad)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[:3, :3]
    # Yaw first, then roll and pitch from the rotation with that yaw taken out:
    # Rz(-yaw) @ R = Ry(pitch) @ Rx(roll), whose row 1 is [0, cos roll, -sin roll]. Every angle
    # comes from an atan2 of well-scaled entries, so it stays exact near pitch = ±90° (an
    # arcsin of R[2, 0] loses roll there); at the lock itself yaw = atan2(0, 0) = 0 and roll
    # carries the whole turn.
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    R_rest = rot_z(-yaw) @ R
    roll = float(np.arctan2(-R_rest[1, 2], R_rest[1, 1]))
    pitch = float(np.arctan2(-R_rest[2, 0], R_rest[0, 0]))
    x, y, z = (T[:3, 3] * 1000.0).tolist()
    return [x, y, z, roll, pitch, yaw]
