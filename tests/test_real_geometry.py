"""The driver's flange kinematics and the SDK pose format."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.xarm6 import constants as C
from robots.xarm6.real.geometry import T_base_flange, T_to_xarm_pose, xarm_pose_to_T
from teleograsp.core.transforms import R_to_quat_wxyz, quat_wxyz_to_R, rotation_angle


def test_flange_fk_matches_the_urdf_in_pybullet():
    p = pytest.importorskip("pybullet")
    cid = p.connect(p.DIRECT)
    try:
        urdf = C.pybullet_data_dir() / C.URDF_PATH_RELATIVE
        rid = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        joints, links = {}, {}
        for i in range(p.getNumJoints(rid, physicsClientId=cid)):
            info = p.getJointInfo(rid, i, physicsClientId=cid)
            joints[info[1].decode()] = i
            links[info[12].decode()] = i
        rng = np.random.default_rng(0)
        for _ in range(20):
            q = rng.uniform(C.JOINT_LOWER, C.JOINT_UPPER)
            for k, name in enumerate(C.JOINT_NAMES):
                p.resetJointState(rid, joints[name], q[k], physicsClientId=cid)
            ls = p.getLinkState(rid, links["link6"], computeForwardKinematics=True,
                                physicsClientId=cid)
            x, y, z, w = ls[5]
            T = T_base_flange(q)
            np.testing.assert_allclose(T[:3, 3], ls[4], atol=1e-5)
            assert rotation_angle(T[:3, :3], quat_wxyz_to_R([w, x, y, z])) < 1e-4
    finally:
        p.disconnect(cid)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
       st.lists(st.floats(-800.0, 800.0), min_size=3, max_size=3))
def test_pose_round_trip(qv, t):
    q = np.asarray(qv)
    if np.linalg.norm(q) < 1e-3:
        q = np.array([1.0, 0, 0, 0])
    R = quat_wxyz_to_R(q)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.asarray(t) / 1000.0
    back = xarm_pose_to_T(T_to_xarm_pose(T))
    np.testing.assert_allclose(back, T, atol=1e-7)


@pytest.mark.parametrize("qv", [[1.0, 0.0, 1.0, 1e-05], [1.0, 0.0, 1.0, -3e-5],
                                [0.3, 0.3, 0.7, 0.2], [1.0, 0.0, -1.0, 1e-6]])
def test_pose_round_trip_near_gimbal_lock(qv):
    # hypothesis once found [1, 0, 1, 1e-5]: pitch within ~1e-5 rad of 90 degrees, where an
    # arcsin-based decomposition dropped roll and the round trip missed by ~2e-5.
    T = np.eye(4)
    T[:3, :3] = quat_wxyz_to_R(np.asarray(qv) / np.linalg.norm(qv))
    T[:3, 3] = [0.1, -0.2, 0.3]
    np.testing.assert_allclose(xarm_pose_to_T(T_to_xarm_pose(T)), T, atol=1e-12)


def test_pose_convention_is_fixed_axis_rpy():
    # roll 180 deg about x: a tool pointing straight down, as the SDK's examples use.
    T = xarm_pose_to_T([300, 0, 200, np.pi, 0, 0])
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0.3, 0.0, 0.2])
    yaw_only = xarm_pose_to_T([0, 0, 0, 0, 0, np.pi / 2])
    np.testing.assert_allclose(R_to_quat_wxyz(yaw_only[:3, :3]),
                               [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)
    gimbal = np.eye(4)
    gimbal[:3, :3] = quat_wxyz_to_R([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
    np.testing.assert_allclose(xarm_pose_to_T(T_to_xarm_pose(gimbal)), gimbal, atol=1e-9)
