"""The table clearance with the gripper's corners cached per opening gives what the corners
computed per call give, and the cache cannot be changed through what it hands out."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from grasping.planning.clearance import gripper_points_tcp, gripper_points_world, table_margin
from robots.xarm6.gripper import gripper_geometry


def test_cached_corners_give_the_plain_margins() -> None:
    rng = np.random.default_rng(0)
    geo = gripper_geometry()
    Rs = Rotation.random(60, random_state=1).as_matrix()
    for k, R in enumerate(Rs):
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = rng.normal([0.4, 0.0, 0.1], 0.1)
        for width in (0.0, 0.02, 0.05, np.float64(0.05), 0.085, 0.2, float(rng.uniform(0, 0.09))):
            plain = geo.corners_at(width)
            assert table_margin(T, width, 0.01 * k) == float(
                (plain @ T[2, :3] + T[2, 3]).min() - 0.01 * k)
            assert gripper_points_world(T, width).tobytes() == (
                plain @ T[:3, :3].T + T[:3, 3]).tobytes()


def test_gripper_points_are_a_fresh_copy() -> None:
    a = gripper_points_tcp(0.04)
    a[:] = 0.0
    assert np.abs(gripper_points_tcp(0.04)).max() > 0.0
