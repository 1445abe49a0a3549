"""Live teleoperation through the session: the twin's arm follows the controller's gizmo under
the stream's caps; viewers cannot start it or steer it; Stop, other motions and a dropped
controller end it."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from teleograsp.core.transforms import R_to_quat_wxyz


@pytest.fixture(scope="module")
def rig():
    from webteleop.wiring import build_twin_rig

    r = build_twin_rig(seed=0, num_objects=1, realtime=False, noise=False)
    yield r
    r.close()


@pytest.fixture
def session(rig):
    from webteleop.state import SessionConfig
    from webteleop.wiring import session_for

    s = session_for(rig, config=SessionConfig(simulate_rate_hz=0.0, second_looks=0))
    yield s
    s.stop()


def tcp(arm) -> np.ndarray:
    return arm.get_state().T_world_tcp


def drag_until(handle, arm, T_goal: np.ndarray, timeout: float = 30.0) -> float:
    """Send the gizmo pose as a drag does (a few per second) until the TCP is there."""
    deadline = time.monotonic() + timeout
    err = np.inf
    while time.monotonic() < deadline:
        handle.set_target_pose(T_goal[:3, 3], R_to_quat_wxyz(T_goal[:3, :3]))
        err = float(np.linalg.norm(tcp(arm)[:3, 3] - T_goal[:3, 3]))
        if err < 3e-3:
            break
        time.sleep(0.05)
    return err


def test_the_arm_follows_the_controllers_gizmo_and_stop_ends_it(rig, session):
    from webteleop.client import ClientHandle

    op, viewer = ClientHandle(session, "op"), ClientHandle(session, "viewer")
    assert op.take_control()
    assert op.initialize() and session.wait_idle(60.0)
    viewer.set_live(True)  # a viewer can neither start Live ...
    assert not session.live and not rig.arm.servo_running
    T0 = tcp(rig.arm)
    assert op.set_live(True) and session.live and rig.arm.servo_running
    # Nothing jumped: the stream starts from where the arm is (read a moment later, the arm
    # still settles by ~1e-4 rad under physics, so not to the last digit).
    np.testing.assert_allclose(session.q_preview, rig.arm.get_state().q, atol=2e-3)
    T1 = T0.copy()
    T1[:3, 3] += [0.03, -0.04, -0.05]
    assert drag_until(op, rig.arm, T1) < 3e-3  # real physics, under the caps
    T_viewer = T1.copy()
    T_viewer[2, 3] -= 0.05
    viewer.set_target_pose(T_viewer[:3, 3], R_to_quat_wxyz(T_viewer[:3, :3]))  # ... nor steer
    time.sleep(0.3)
    assert np.linalg.norm(tcp(rig.arm)[:3, 3] - T1[:3, 3]) < 3e-3
    assert any("viewer" in ln.message for ln in session.log_for("viewer") if ln.private)
    viewer.stop()  # Stop wins, from anyone
    assert not session.live and not rig.arm.servo_running
    T2 = T1.copy()
    T2[2, 3] += 0.04
    op.set_target_pose(T2[:3, 3], R_to_quat_wxyz(T2[:3, :3]))  # moves the preview only now
    time.sleep(0.3)
    assert np.linalg.norm(tcp(rig.arm)[:3, 3] - T1[:3, 3]) < 3e-3


def test_other_motions_and_a_dropped_controller_end_live(rig, session):
    from webteleop.client import ClientHandle

    op = ClientHandle(session, "op2")
    assert op.take_control()
    assert op.set_live(True) and session.live
    assert op.initialize() and session.wait_idle(60.0)  # a motion ends Live first
    assert not session.live and not rig.arm.servo_running
    assert op.set_live(True) and rig.arm.servo_running
    op.disconnect()  # the controlling page goes away: the arm stops, control is released
    assert not session.live and not rig.arm.servo_running
    assert session.control.holder is None


def test_an_arm_that_cannot_stream_refuses_live_by_name():
    from robots.xarm6.kinematics import XArm6Kinematics
    from tests.test_webteleop_session import make_session

    s, _ = make_session(XArm6Kinematics())
    assert not s.set_live(True)
    assert not s.live and "does not stream" in s.status
