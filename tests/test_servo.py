"""Live teleoperation streaming (robots/servo.py): the capped follower, and the twin's stream
(the real driver's is tested against the fake SDK in test_real_driver.py)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.servo import ServoLimits, capped_step
from teleograsp.core.errors import ArmError, InvalidInputError, WorkspaceViolationError
from tests.helpers import wait_for

DT, VMAX, AMAX = 0.01, 1.0, 3.0


@settings(derandomize=True, max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.5, 1.5), min_size=6, max_size=6),
       st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6))
def test_the_follower_stays_under_the_caps_and_never_passes_the_target(target, v0):
    """From any speed at or under the cap, towards any target: speed <= cap, speed change <=
    cap * dt (twice that on the tick that lands), rest exactly at the target."""
    target = np.array(target)
    q, v = np.zeros(6), np.array(v0) * VMAX
    qs, vs = [q], [v]
    for _ in range(3000):
        q, v = capped_step(q, v, target, VMAX, AMAX, DT)
        qs.append(q)
        vs.append(v)
        if np.array_equal(q, target) and not v.any():
            break
    qs, vs = np.array(qs), np.array(vs)
    np.testing.assert_array_equal(qs[-1], target)
    assert np.abs(vs).max() <= VMAX + 1e-9
    dv = np.abs(np.diff(vs, axis=0))
    assert dv.max() <= 2 * AMAX * DT * (1 + 1e-9)
    v0 = np.array(v0) * VMAX
    for j in range(6):
        # a joint that can stop before its target (heading there, within braking distance)
        # never goes beyond it; one that cannot brakes at the cap and comes back
        dist = abs(target[j])
        can_stop = v0[j] * target[j] >= 0 and v0[j] ** 2 / (2 * AMAX) + abs(v0[j]) * DT <= dist
        if can_stop and dist > 0:
            assert (np.sign(target[j]) * (qs[:, j] - target[j])).max() <= 1e-12


def test_limits_are_checked():
    with pytest.raises(InvalidInputError, match="servo rate"):
        ServoLimits(rate_hz=0.0)
    with pytest.raises(InvalidInputError, match="max_joint_acc"):
        ServoLimits(max_joint_acc=-1.0)


@pytest.fixture
def twin():
    import mujoco

    from robots.xarm6 import model as M
    from robots.xarm6.kinematics import XArm6Kinematics
    from robots.xarm6.twin import MujocoArm, TwinConfig, detection_pose_joints

    model = M.load_scene_model()
    data = mujoco.MjData(model)
    kin = XArm6Kinematics()
    q0 = detection_pose_joints(kin)
    data.qpos[M.arm_qpos_indices(model)] = q0
    data.ctrl[[model.actuator(n).id for n in M.ARM_ACTUATORS]] = q0
    mujoco.mj_forward(model, data)
    arm = MujocoArm(model, data, TwinConfig(servo_watchdog_s=0.3), kin)
    arm.connect()
    yield arm, q0
    arm.stop()


def test_the_twin_follows_a_stream_with_physics_and_stop_ends_it(twin):
    arm, q0 = twin
    arm.start_servo()
    assert arm.servo_running
    target = q0 + np.array([0.15, 0.05, -0.05, 0.0, 0.1, 0.0])
    for _ in range(10):  # the operator keeps sending (as a gizmo drag does)
        arm.servo_joints(target)
        time.sleep(0.05)
    wait_for(lambda: (arm.servo_joints(target) or True)
             and np.abs(arm.get_state().q - target).max() < 5e-3, 20.0,
             "the twin to reach the streamed target", interval=0.02)
    stream = arm.last_servo
    assert stream is not None and stream.fault is None and stream.ticks > 20
    arm.stop()  # Stop ends the stream; a late target is refused, nothing moves
    assert not arm.servo_running
    with pytest.raises(ArmError, match="not running"):
        arm.servo_joints(q0)
    q_stop = arm.get_state().q
    arm.hold(0.2)
    assert np.abs(arm.get_state().q - q_stop).max() < 2e-3


def test_twin_stream_refuses_bad_targets_and_brakes_when_targets_stop(twin):
    arm, q0 = twin
    arm.start_servo()
    with pytest.raises(InvalidInputError):
        arm.servo_joints(q0 + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 50.0]))  # past a joint limit
    T_low = arm.kin.fk(q0)
    T_low[2, 3] = -0.03  # the TCP below the table top
    low = arm.kin.ik(T_low, q0).q
    with pytest.raises(WorkspaceViolationError):
        arm.servo_joints(low)
    arm.servo_joints(q0 + np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))  # far, sent once
    stream = arm.last_servo
    assert stream is not None
    wait_for(lambda: stream.watchdog_trips == 1 and stream.at_rest, 20.0,
             "the watchdog to brake the stream to rest", interval=0.02)
    moved = arm.get_state().q[0] - q0[0]
    assert 0.0 < moved < 0.5  # it braked to rest well short of the far target
    arm.move_to_joints(q0)  # any other motion ends the stream first
    assert not arm.servo_running
