"""The pick planner and the one timing function: IK through the approach, straight descent and
lift, table clearance, timing within the speed limits."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.planning.clearance import clears_table, gripper_points_world
from grasping.planning.planner import GraspPlanner, PickConfig
from robots.trajectory import JointTrajectory, time_parameterize
from robots.xarm6 import constants as C
from robots.xarm6 import model as M
from teleograsp.core.errors import InvalidInputError, UnreachableError, WorkspaceViolationError
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import make_T, rot_y, topdown_R


@pytest.fixture(scope="module")
def planner():
    return GraspPlanner()


def _grasp(target, yaw=0.3, tilt=0.0, waypoints=None) -> Grasp:
    return Grasp(make_T(topdown_R(yaw) @ rot_y(tilt), target), 0.04, 0.9, 0, "initial",
                 waypoints=waypoints)


def _check_traj(planner: GraspPlanner, tr: JointTrajectory, cap: float = C.JOINT_SPEED_LIMIT):
    assert tr.peak_speed <= cap + 1e-9
    ts, qs = tr.samples(0.01)
    assert np.all(np.diff(ts) >= 0)
    # the sampled speed never beats the cap (finite differences of the positions)
    v = np.abs(np.diff(qs, axis=0)).max(axis=1) / np.maximum(np.diff(ts), 1e-12)
    assert v[np.diff(ts) > 1e-9].max() <= cap * 1.02
    for q in qs[::5]:
        assert np.all(q >= C.JOINT_LOWER - 1e-9) and np.all(q <= C.JOINT_UPPER + 1e-9)
        assert clears_table(planner.kin.fk(q), 0.0, clearance=0.0)


@pytest.mark.parametrize("target, yaw, tilt", [([0.35, 0.05, 0.02], 0.3, 0.0),
                                               ([0.45, -0.15, 0.03], -1.0, 0.25),
                                               ([0.25, 0.25, 0.05], 2.0, -0.3)])
def test_pick_plan_reaches_the_grasp_within_limits(planner, target, yaw, tilt):
    q0 = M.home_joints()
    g = _grasp(target, yaw, tilt)
    plan = planner.plan_pick(g, q0)
    np.testing.assert_allclose(plan.approach.q_start, q0)
    # the approach rests at the pre-grasp, the descent ends at the grasp, the lift rises
    np.testing.assert_allclose(planner.kin.fk(plan.approach.q_end)[:3, 3],
                               g.pregrasp(C.PREGRASP_DISTANCE)[:3, 3], atol=1e-3)
    np.testing.assert_allclose(planner.kin.fk(plan.descend.q_end)[:3, 3], target, atol=1e-3)
    T_lift = planner.kin.fk(plan.lift.q_end)
    assert T_lift[2, 3] == pytest.approx(target[2] + plan.lift_height, abs=1e-3)
    np.testing.assert_allclose(plan.retreat.q_end, q0, atol=1e-9)
    for tr in plan.motions:
        _check_traj(planner, tr)
    # the descent is a straight TCP line at the descent speed
    ts, qs = plan.descend.samples(0.02)
    P = np.stack([planner.kin.fk(q)[:3, 3] for q in qs])
    a, b = P[0], P[-1]
    off = np.linalg.norm(np.cross(P - a, (b - a) / np.linalg.norm(b - a)), axis=1)
    assert off.max() < 2e-3
    assert np.linalg.norm(b - a) / plan.descend.duration <= 0.15 + 1e-6
    assert plan.min_table_margin >= planner.config.table_clearance
    assert 0 < plan.planning_time_s < 2.0


def test_demonstrated_waypoints_are_rest_points(planner):
    q0 = M.home_joints()
    T_start = planner.kin.fk(q0)
    T_g = make_T(topdown_R(0.2), [0.40, 0.05, 0.03])
    T_side = make_T(topdown_R(0.2), [0.40, 0.15, 0.15])
    T_pre = T_g.copy()
    T_pre[2, 3] += 0.08
    W = np.stack([T_start, T_side, T_pre, T_g, T_g])
    plan = planner.plan_pick(_grasp([0.40, 0.05, 0.03], 0.2, waypoints=W), q0)
    np.testing.assert_allclose(plan.waypoints[:, :3, 3], [T_side[:3, 3], T_pre[:3, 3]])
    at_stops = [planner.kin.fk(plan.approach.q_knots[s])[:3, 3] for s in plan.approach.stops[1:]]
    np.testing.assert_allclose(at_stops, plan.waypoints[:, :3, 3], atol=1e-3)
    # ... and the trajectory is at rest there
    for t in plan.approach.stop_times:
        assert np.abs(plan.approach.sample(float(t))[1]).max() < 1e-9


def test_one_timing_function_caps_the_slowest_joint():
    dq = np.array([0.1, -1.2, 0.3, 0.0, 0.0, 0.5])
    tr = time_parameterize(np.stack([np.zeros(6), dq]), np.pi)
    assert tr.peak_speed == pytest.approx(np.pi)
    assert tr.duration == pytest.approx(1.2 / np.pi + min(0.25, 1.2 / np.pi))
    half = time_parameterize(np.stack([np.zeros(6), dq]), np.pi / 2)
    assert half.duration > tr.duration
    np.testing.assert_allclose(tr.sample(tr.duration)[0], dq)
    np.testing.assert_allclose(tr.sample(0.0)[0], 0.0)
    # a stop in the middle: at rest there, and the pieces join
    knots = np.stack([np.zeros(6), dq, 2 * dq])
    two = time_parameterize(knots, np.pi, stops=[1])
    t_mid = float(two.stop_times[1])
    q_mid, v_mid = two.sample(t_mid)
    np.testing.assert_allclose(q_mid, dq, atol=1e-12)
    assert np.abs(v_mid).max() < 1e-9
    # round trip through the wire format, and concatenation
    back = JointTrajectory.from_dict(two.to_dict())
    np.testing.assert_allclose(back.sample(0.3)[0], two.sample(0.3)[0])
    both = tr.then(time_parameterize(np.stack([dq, np.zeros(6)]), np.pi))
    assert both.duration == pytest.approx(2 * tr.duration)
    with pytest.raises(InvalidInputError):
        tr.then(tr)
    with pytest.raises(InvalidInputError):
        time_parameterize(np.full((2, 6), np.nan), np.pi)


def test_speed_scale_slows_the_plan():
    slow = GraspPlanner(config=PickConfig(speed_scale=0.5))
    fast = GraspPlanner(kinematics=slow.kin)
    g, q0 = _grasp([0.35, 0.05, 0.02]), M.home_joints()
    assert slow.plan_pick(g, q0).peak_speed <= np.pi / 2 + 1e-9
    assert slow.plan_pick(g, q0).duration > fast.plan_pick(g, q0).duration
    with pytest.raises(InvalidInputError):
        PickConfig(speed_scale=0.0)


def test_unreachable_grasp_is_named(planner):
    with pytest.raises(UnreachableError, match="waypoint 0 of 1"):
        planner.plan_pick(_grasp([0.74, 0.6, 0.3]), M.home_joints())  # beyond the 0.7 m reach


def test_grasp_into_the_table_is_refused(planner):
    T = make_T(topdown_R(0.0) @ rot_y(0.6), [0.35, 0.05, 0.01])  # a finger through the table
    assert not clears_table(T, C.GRIPPER_STROKE)
    assert gripper_points_world(T)[:, 2].min() < 0
    with pytest.raises(WorkspaceViolationError):
        planner.plan_pick(Grasp(T, 0.04), M.home_joints())
    with pytest.raises(InvalidInputError):
        planner.plan_pick(_grasp([0.35, 0.05, 0.02]), np.zeros(5))
