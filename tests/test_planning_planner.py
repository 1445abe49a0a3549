"""The grasp planner: IK through the waypoints, table clearance, timing within the speed limits."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.demos.trajectory import initial_waypoints
from grasping.errors import InvalidInputError, UnreachableError, WorkspaceViolationError
from grasping.planning.clearance import clears_table, gripper_points_world
from grasping.planning.planner import GraspPlanner, PlannerConfig
from grasping.planning.timing import segment_time, time_parameterize
from grasping.transforms import make_T, rot_y, topdown_R
from robots.xarm6 import constants as C
from robots.xarm6 import model as M


@pytest.fixture(scope="module")
def planner():
    return GraspPlanner()


def _waypoints(planner, target, yaw=0.3, tilt=0.0):
    q0 = M.home_joints()
    T_goal = make_T(topdown_R(yaw) @ rot_y(tilt), target)
    return q0, initial_waypoints(planner.kin.fk(q0), T_goal, C.PREGRASP_DISTANCE)


@pytest.mark.parametrize("target, yaw, tilt", [([0.35, 0.05, 0.02], 0.3, 0.0),
                                               ([0.45, -0.15, 0.03], -1.0, 0.25),
                                               ([0.25, 0.25, 0.05], 2.0, -0.3)])
def test_plan_reaches_every_waypoint_within_limits(planner, target, yaw, tilt):
    q0, W = _waypoints(planner, target, yaw, tilt)
    plan = planner.plan(W, q0)
    for T, q in zip(W, plan.waypoint_q):
        T_fk = planner.kin.fk(q)
        assert np.linalg.norm(T_fk[:3, 3] - T[:3, 3]) < 1e-3
        assert np.all(q >= C.JOINT_LOWER - 1e-9) and np.all(q <= C.JOINT_UPPER + 1e-9)
    tr = plan.trajectory
    np.testing.assert_allclose(tr.q[0], q0)
    np.testing.assert_allclose(tr.q[-1], plan.waypoint_q[-1], atol=1e-12)
    assert tr.peak_speed <= C.JOINT_SPEED_LIMIT + 1e-9
    assert np.all(np.diff(tr.t) > 0)
    # velocities are the derivative of the positions (central differences)
    fd = (tr.q[2:] - tr.q[:-2]) / (tr.t[2:] - tr.t[:-2])[:, None]
    np.testing.assert_allclose(fd, tr.qd[1:-1], atol=0.05)
    # the gripper stays above the table everywhere along the sampled trajectory
    assert plan.min_table_margin >= planner.config.table_clearance
    for q in tr.q[::5]:
        assert clears_table(planner.kin.fk(q), C.GRIPPER_STROKE, clearance=0.0)
    assert 0 < plan.planning_time_s < 1.0


def test_slowest_joint_sets_the_segment_time():
    dq = np.array([0.1, -1.2, 0.3, 0.0, 0.0, 0.5])
    T = segment_time(dq, np.pi, 1e6)
    assert T == pytest.approx(15 / 8 * 1.2 / np.pi)
    tr = time_parameterize(np.stack([np.zeros(6), dq]), v_max=np.pi, a_max=1e6, dt=1e-4)
    assert abs(tr.qd[:, 1]).max() == pytest.approx(np.pi, rel=1e-3)
    half = time_parameterize(np.stack([np.zeros(6), dq]), v_max=np.pi / 2, a_max=1e6)
    assert half.duration == pytest.approx(2 * tr.duration)
    np.testing.assert_allclose(tr.sample(tr.duration / 2), dq / 2, atol=1e-9)


def test_speed_scale_slows_the_plan():
    slow = GraspPlanner(config=PlannerConfig(speed_scale=0.5))
    q0, W = _waypoints(slow, [0.35, 0.05, 0.02])
    fast = GraspPlanner(kinematics=slow.kin)
    assert slow.plan(W, q0).trajectory.peak_speed <= np.pi / 2 + 1e-9
    assert slow.plan(W, q0).trajectory.duration > fast.plan(W, q0).trajectory.duration
    with pytest.raises(InvalidInputError):
        GraspPlanner(kinematics=slow.kin, config=PlannerConfig(speed_scale=0.0))


def test_unreachable_waypoint_is_named(planner):
    q0, W = _waypoints(planner, [0.35, 0.05, 0.05])
    W[1] = make_T(topdown_R(0.0), [0.74, 0.6, 0.3])  # 0.95 m out: beyond the 0.7 m reach
    with pytest.raises(UnreachableError, match="waypoint 1 of 3"):
        planner.plan(W, q0)


def test_waypoint_into_the_table_is_refused(planner):
    q0, W = _waypoints(planner, [0.35, 0.05, 0.01])
    W[2] = make_T(topdown_R(0.0) @ rot_y(0.6), [0.35, 0.05, 0.01])  # a finger through the table
    assert not clears_table(W[2], C.GRIPPER_STROKE)
    assert gripper_points_world(W[2])[:, 2].min() < 0
    with pytest.raises(WorkspaceViolationError, match="waypoint 2 of 3"):
        planner.plan(W, q0)
    with pytest.raises(InvalidInputError):
        planner.plan(np.full((2, 4, 4), np.nan), q0)
    with pytest.raises(InvalidInputError):
        planner.plan(W, np.zeros(5))
