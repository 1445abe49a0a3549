"""Eye-in-hand calibration: estimate ``T_link6_camera`` (the wrist camera in the flange frame)
from pairs of arm poses and observed calibration-target poses, the AX = XB problem.

For every capture i the arm reports ``T_world_link6_i`` and the camera sees the fixed target
at ``T_camera_target_i`` (e.g. from ``cv2.solvePnP`` on a ChArUco board). With X =
``T_link6_camera`` the target pose in the world, ``T_world_link6_i X T_camera_target_i``, is the
same for every i; OpenCV's ``calibrateHandEye`` solves that for X.

    X = calibrate_hand_eye(T_world_link6_list, T_camera_target_list)
    res = hand_eye_residuals(X, T_world_link6_list, T_camera_target_list)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import (
    check_transform,
    inv_T,
    make_T,
    orthonormalize,
    rotation_angle,
)

METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}


@dataclass(frozen=True)
class HandEyeResiduals:
    """Spread of the implied world pose of the target over the captures: the largest
    translation (m) and rotation (rad) distance of any capture from their mean."""

    max_translation: float
    max_rotation: float
    T_world_target: NDArray[np.float64]


def _check_pairs(T_world_link6: Sequence[NDArray], T_camera_target: Sequence[NDArray]
                 ) -> tuple[list[NDArray], list[NDArray]]:
    if len(T_world_link6) != len(T_camera_target):
        raise InvalidInputError(
            f"hand-eye calibration needs as many arm poses as target observations, got "
            f"{len(T_world_link6)} and {len(T_camera_target)}")
    if len(T_world_link6) < 3:
        raise InvalidInputError(
            f"hand-eye calibration needs at least 3 captures (with rotations about different "
            f"axes), got {len(T_world_link6)}")
    A = [check_transform(T, f"T_world_link6[{i}]", tol=1e-3) for i, T in enumerate(T_world_link6)]
    B = [check_transform(T, f"T_camera_target[{i}]", tol=1e-3)
         for i, T in enumerate(T_camera_target)]
    # Degenerate motion: all flange rotations about (nearly) one axis leave X unobservable.
    R0 = A[0][:3, :3]
    axes = []
    for T in A[1:]:
        R = R0.T @ T[:3, :3]
        ang = rotation_angle(np.eye(3), R)
        if ang > np.deg2rad(2.0):
            w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
            axes.append(w / np.linalg.norm(w))
    if len(axes) < 2 or np.linalg.matrix_rank(np.stack(axes), tol=0.05) < 2:
        raise InvalidInputError(
            "hand-eye calibration needs flange rotations (> 2 deg) about at least two "
            "different axes; the given arm poses do not excite all of T_link6_camera")
    return A, B


def calibrate_hand_eye(T_world_link6: Sequence[NDArray], T_camera_target: Sequence[NDArray],
                       method: str = "park") -> NDArray[np.float64]:
    """Estimate ``T_link6_camera`` (4, 4).

    Args:
        T_world_link6: flange poses (4, 4) in the world (robot base) frame, one per capture.
        T_camera_target: the fixed target's pose (4, 4) in the camera (OpenCV optical) frame,
            one per capture.
        method: one of ``tsai``, ``park``, ``horaud``, ``andreff``, ``daniilidis``.

    Raises:
        InvalidInputError: mismatched or too few captures, non-rigid transforms, degenerate
            motion, or an unknown method.
    """
    if method not in METHODS:
        raise InvalidInputError(f"unknown hand-eye method {method!r}; use one of {list(METHODS)}")
    A, B = _check_pairs(T_world_link6, T_camera_target)
    R_cam, t_cam = cv2.calibrateHandEye(
        [T[:3, :3] for T in A], [T[:3, 3].reshape(3, 1) for T in A],
        [T[:3, :3] for T in B], [T[:3, 3].reshape(3, 1) for T in B], method=METHODS[method])
    X = make_T(orthonormalize(np.asarray(R_cam)), np.asarray(t_cam).reshape(3))
    if not np.all(np.isfinite(X)):
        raise InvalidInputError("hand-eye calibration failed (non-finite result); check the data")
    return X


def hand_eye_residuals(T_link6_camera: NDArray, T_world_link6: Sequence[NDArray],
                       T_camera_target: Sequence[NDArray]) -> HandEyeResiduals:
    """How consistently ``T_link6_camera`` maps every capture to one world target pose."""
    X = check_transform(T_link6_camera, "T_link6_camera")
    A, B = _check_pairs(T_world_link6, T_camera_target)
    Ts = [a @ X @ b for a, b in zip(A, B)]
    t_mean = np.mean([T[:3, 3] for T in Ts], axis=0)
    R_mean = orthonormalize(np.sum([T[:3, :3] for T in Ts], axis=0))
    T_mean = make_T(R_mean, t_mean)
    dt = max(float(np.linalg.norm(T[:3, 3] - t_mean)) for T in Ts)
    dr = max(rotation_angle(T[:3, :3], R_mean) for T in Ts)
    return HandEyeResiduals(dt, dr, T_mean)


def simulate_captures(T_link6_camera: NDArray, T_world_target: NDArray,
                      T_world_link6: Sequence[NDArray], rng: np.random.Generator,
                      trans_noise: float = 0.0005, rot_noise_deg: float = 0.1
                      ) -> list[NDArray[np.float64]]:
    """Target observations ``T_camera_target_i`` for the given flange poses, with Gaussian
    pose noise (m, deg): the synthetic data of a calibration check."""
    out = []
    for A in T_world_link6:
        T = inv_T(A @ T_link6_camera) @ T_world_target
        w = rng.normal(0.0, np.deg2rad(rot_noise_deg), 3)
        R_noise, _ = cv2.Rodrigues(w.reshape(3, 1))
        noisy = make_T(T[:3, :3] @ R_noise, T[:3, 3] + rng.normal(0.0, trans_noise, 3))
        out.append(noisy)
    return out
