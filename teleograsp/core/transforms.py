"""Rigid transforms as 4x4 homogeneous matrices and ``wxyz`` quaternions.

Naming: ``T_a_b`` is the pose of frame b in frame a (it maps points in b into a).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from teleograsp.core.errors import InvalidInputError

Array = NDArray[np.float64]

R_MJCAM_CV = np.diag([1.0, -1.0, -1.0])
"""The OpenCV optical frame in an MJCF camera frame (MuJoCo cameras look along their -z with y
up): ``R_world_cv = R_world_mjcam @ R_MJCAM_CV`` (its own inverse)."""


def make_T(R: ArrayLike | None = None, t: ArrayLike | None = None) -> Array:
    """Homogeneous transform from a rotation matrix ``R`` (3, 3) and translation ``t`` (3,)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=np.float64)
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def inv_T(T: ArrayLike) -> Array:
    """Inverse of a rigid transform (4, 4), without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def transform_points(T_a_b: ArrayLike, points_b: ArrayLike) -> Array:
    """Map points (N, 3) given in frame b into frame a."""
    T = np.asarray(T_a_b, dtype=np.float64)
    p = np.asarray(points_b, dtype=np.float64).reshape(-1, 3)
    out = p @ T[:3, :3].T
    for k in range(3):  # = + T[:3, 3], column by column (numpy's broadcast over 3 is slower)
        out[:, k] += T[k, 3]
    return out


def quat_wxyz_to_R(q: ArrayLike) -> Array:
    """Rotation matrix (3, 3) from a ``wxyz`` quaternion (normalised here)."""
    w, x, y, z = np.asarray(q, dtype=np.float64).reshape(4) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def R_to_quat_wxyz(R: ArrayLike) -> Array:
    """``wxyz`` quaternion (w >= 0) from a rotation matrix (3, 3)."""
    m = np.asarray(R, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s,
                      (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s,
                      (m[1, 2] + m[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s,
                      (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rot_x(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=np.float64)


def rot_y(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=np.float64)


def rot_z(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64)


def rotation_angle(R_a: ArrayLike, R_b: ArrayLike) -> float:
    """Geodesic angle (rad) between two rotations."""
    R = np.asarray(R_a, dtype=np.float64).T @ np.asarray(R_b, dtype=np.float64)
    # np.trace and np.clip on Python floats (np.trace adds the diagonal in order; IK calls this
    # every iteration, where numpy's per-call overhead was most of the cost)
    d = R.ravel().tolist()
    x = (d[0] + d[4] + d[8] - 1.0) / 2.0
    x = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)  # NaN stays NaN, as np.clip keeps it
    return float(np.arccos(x))


def topdown_R(yaw: float) -> Array:
    """TCP orientation of a 4-DoF grasp: approach z straight down, closing axis x at ``yaw``
    (rad, about world z, from world x)."""
    c, s = math.cos(yaw), math.sin(yaw)
    # y = z x x for z = (0, 0, -1), x = (c, s, 0), written out (the same products as np.cross).
    y = (0.0 * 0.0 - (-1.0) * s, (-1.0) * c - 0.0 * 0.0, 0.0 * s - 0.0 * c)
    return np.array([[c, y[0], 0.0], [s, y[1], 0.0], [0.0, y[2], -1.0]])


def check_transform(T: ArrayLike, name: str = "transform", tol: float = 1e-4) -> Array:
    """Validate a 4x4 rigid transform: finite, orthonormal rotation with det +1, last row 0 0 0 1.

    Raises:
        InvalidInputError: naming ``name`` and what was wrong.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InvalidInputError(f"{name} must be a 4x4 matrix, got shape {T.shape}")
    # On Python floats: a grasp search validates many poses, and numpy's per-call overhead
    # on a 4x4 is most of the cost.
    v = T.ravel().tolist()
    if not all(map(math.isfinite, v)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    a, b, c, _, d, e, f, _, g, h, i, _, l0, l1, l2, l3 = v
    # R^T R - I, entry by entry (columns (a, d, g), (b, e, h), (c, f, i)).
    ortho = max(abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0),
                abs(c * c + f * f + i * i - 1.0), abs(a * b + d * e + g * h),
                abs(a * c + d * f + g * i), abs(b * c + e * f + h * i))
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if ortho > tol or abs(det - 1.0) > tol:
        raise InvalidInputError(
            f"{name} has a rotation that is not orthonormal (det {det:.4f})")
    if max(abs(l0), abs(l1), abs(l2), abs(l3 - 1.0)) > tol:
        raise InvalidInputError(f"{name} last row must be [0 0 0 1], got {T[3]}")
    return T


def orthonormalize(R: ArrayLike) -> Array:
    """Nearest rotation matrix (SVD projection)."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=np.float64))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def slerp_wxyz(q0: NDArray, q1: NDArray, a: float) -> NDArray[np.float64]:
    """Spherical interpolation between unit quaternions (shortest arc)."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    d = float(q0 @ q1)
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(np.clip(d, -1.0, 1.0))
    return (np.sin((1 - a) * th) * q0 + np.sin(a * th) * q1) / np.sin(th)


def interp_pose(T0: NDArray, T1: NDArray, a: float) -> NDArray[np.float64]:
    """Pose a fraction ``a`` in [0, 1] of the way from ``T0`` to ``T1`` (4, 4)."""
    T0 = np.asarray(T0, dtype=np.float64)
    T1 = np.asarray(T1, dtype=np.float64)
    out = np.eye(4)
    out[:3, 3] = (1 - a) * T0[:3, 3] + a * T1[:3, 3]
    q = slerp_wxyz(R_to_quat_wxyz(T0[:3, :3]), R_to_quat_wxyz(T1[:3, :3]), a)
    out[:3, :3] = quat_wxyz_to_R(q)
    return out
