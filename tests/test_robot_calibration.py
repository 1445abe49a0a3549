"""Eye-in-hand calibration recovers a known T_link6_camera from noisy simulated captures."""

from __future__ import annotations

import numpy as np
import pytest

from robots.calibration import calibrate_hand_eye, hand_eye_residuals, simulate_captures
from robots.xarm6 import constants as C
from robots.xarm6.kinematics import XArm6Kinematics
from robots.xarm6.twin import detection_pose_joints
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.transforms import inv_T, make_T, rot_x, rot_y, rot_z, rotation_angle

KIN = XArm6Kinematics()


def _flange_poses(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Flange poses around the detection pose, as a calibration routine would visit (FK of
    perturbed joints, so every pose is one the arm can take)."""
    q0 = detection_pose_joints(KIN)
    return [KIN.T_world_link6(q0 + rng.normal(0.0, [0.15, 0.1, 0.1, 0.3, 0.3, 0.4]))
            for _ in range(n)]


@pytest.mark.parametrize("method", ["park", "tsai", "daniilidis"])
def test_recovers_known_calibration_from_noisy_data(method: str) -> None:
    rng = np.random.default_rng(7)
    X_true = C.T_LINK6_CAMERA
    T_world_target = make_T(rot_z(0.3), [0.42, 0.03, 0.0])  # a board lying on the table
    A = _flange_poses(rng, 25)
    B = simulate_captures(X_true, T_world_target, A, rng, trans_noise=0.0005, rot_noise_deg=0.1)
    X = calibrate_hand_eye(A, B, method=method)
    assert np.linalg.norm(X[:3, 3] - X_true[:3, 3]) < 0.002
    assert np.degrees(rotation_angle(X[:3, :3], X_true[:3, :3])) < 0.5
    res = hand_eye_residuals(X, A, B)
    assert res.max_translation < 0.005 and np.linalg.norm(
        res.T_world_target[:3, 3] - T_world_target[:3, 3]) < 0.003


def test_recovers_an_arbitrary_calibration_exactly_without_noise() -> None:
    rng = np.random.default_rng(8)
    X_true = make_T(rot_x(0.2) @ rot_y(-0.4) @ rot_z(1.0), [0.05, -0.02, 0.06])
    T_world_target = make_T(rot_z(-0.5), [0.38, -0.05, 0.0])
    A = _flange_poses(rng, 12)
    B = simulate_captures(X_true, T_world_target, A, rng, trans_noise=0.0, rot_noise_deg=0.0)
    X = calibrate_hand_eye(A, B)
    assert np.allclose(X, X_true, atol=1e-6)
    assert np.allclose(inv_T(X) @ X_true, np.eye(4), atol=1e-6)


def test_bad_input_raises() -> None:
    rng = np.random.default_rng(9)
    A = _flange_poses(rng, 5)
    B = simulate_captures(C.T_LINK6_CAMERA, np.eye(4), A, rng)
    with pytest.raises(InvalidInputError, match="as many"):
        calibrate_hand_eye(A, B[:4])
    with pytest.raises(InvalidInputError, match="at least 3"):
        calibrate_hand_eye(A[:2], B[:2])
    bad = [b.copy() for b in B]
    bad[1][0, 0] = np.nan
    with pytest.raises(InvalidInputError, match=r"T_camera_target\[1\]"):
        calibrate_hand_eye(A, bad)
    with pytest.raises(InvalidInputError, match="unknown hand-eye method"):
        calibrate_hand_eye(A, B, method="magic")
    # Rotations about one axis only: X is not observable.
    T0 = A[0]
    same_axis = [T0 @ make_T(rot_z(a), [0.01 * a, 0, 0]) for a in (0.0, 0.3, 0.6, 0.9)]
    with pytest.raises(InvalidInputError, match="two"):
        calibrate_hand_eye(same_axis, B[:4])
