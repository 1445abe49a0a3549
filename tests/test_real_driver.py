"""The real xArm6 driver against a fake controller at the SDK boundary."""

from __future__ import annotations

import inspect
import sys
import time

import numpy as np
import pytest

from robots.xarm6 import constants as C
from robots.xarm6.real import XArm6Real, XArm6RealConfig, XArmError
from teleograsp.core.errors import (
    ArmError,
    InvalidInputError,
    NotConnectedError,
    UnreachableError,
    WorkspaceViolationError,
)
from teleograsp.core.transforms import make_T, topdown_R
from tests.fakes.fake_xarm_api import MOTION_CALLS, FakeXArmAPI
from tests.helpers import in_thread

Q_SAFE = np.array([0.0, -0.3, -0.6, 0.0, 0.9, 0.0])


def make_arm(**cfg) -> tuple[XArm6Real, FakeXArmAPI]:
    fakes: list[FakeXArmAPI] = []

    def factory(*args, **kwargs):
        fakes.append(FakeXArmAPI(*args, **kwargs))
        return fakes[-1]

    arm = XArm6Real(XArm6RealConfig(ip="10.0.0.1", **cfg), api_factory=factory)
    arm.connect()
    return arm, fakes[0]


def motion_calls(fake: FakeXArmAPI) -> list[str]:
    return [n for n in fake.names() if n in MOTION_CALLS]


def test_connect_enables_before_anything_moves():
    arm, fake = make_arm()
    names = fake.names()
    assert names[0] == "connect"
    assert names.index("motion_enable") < names.index("set_mode") < names.index("set_state")
    assert ("set_state", (0,)) in [(c[0], c[1]) for c in fake.calls]
    assert "set_gripper_enable" in names
    assert fake.calls_to("set_tcp_offset")[0][1][0] == [0, 0, 0, 0, 0, 0]
    arm.move_to_joints(Q_SAFE + 0.1)
    assert not fake.violations
    np.testing.assert_allclose(fake.q, Q_SAFE + 0.1)
    arm.disconnect()
    assert not arm.is_connected and fake.names()[-1] == "disconnect"


def test_connect_refuses_stale_controller_error_unless_asked():
    def factory(*a, **k):
        f = FakeXArmAPI(*a, **k)
        f._error_code = 22
        return f

    arm = XArm6Real(XArm6RealConfig(), api_factory=factory)
    with pytest.raises(XArmError, match="self-collision"):
        arm.connect()
    arm2 = XArm6Real(XArm6RealConfig(clean_errors_on_connect=True), api_factory=factory)
    arm2.connect()
    assert arm2.is_connected


def test_unreachable_controller_raises_not_connected():
    def factory(*a, **k):
        f = FakeXArmAPI(*a, **k)
        f.refuse_connect = True
        return f

    with pytest.raises(NotConnectedError, match="10.9.9.9"):
        XArm6Real(XArm6RealConfig(ip="10.9.9.9"), api_factory=factory).connect()


def test_commands_before_connect_raise():
    arm = XArm6Real(XArm6RealConfig(), api_factory=FakeXArmAPI)
    with pytest.raises(NotConnectedError, match="connect"):
        arm.move_to_joints(Q_SAFE)
    arm.stop()  # stop always works, even unconnected


def test_speed_and_acceleration_caps_are_applied():
    arm, fake = make_arm(max_joint_speed=1.0, joint_acc=50.0, max_joint_acc=8.0,
                         max_tcp_speed=0.2, tcp_acc=9.0, max_tcp_acc=1.5)
    arm.move_to_joints(Q_SAFE + 0.05, speed=100.0)
    kw = fake.calls_to("set_servo_angle")[-1][2]
    assert kw["speed"] == pytest.approx(1.0) and kw["mvacc"] == pytest.approx(8.0)
    assert kw["is_radian"] is True and kw["wait"] is True
    arm.move_to_joints(Q_SAFE, speed=0.3)
    assert fake.calls_to("set_servo_angle")[-1][2]["speed"] == pytest.approx(0.3)
    T = arm.get_tcp_pose()
    T[:3, 3] += [0.02, 0.0, 0.0]
    arm.move_cartesian([T], speed=5.0)
    kw = fake.calls_to("set_position")[-1][2]
    assert kw["speed"] == pytest.approx(200.0) and kw["mvacc"] == pytest.approx(1500.0)
    np.testing.assert_allclose(arm.get_tcp_pose()[:3, 3], T[:3, 3], atol=1e-5)
    with pytest.raises(InvalidInputError, match="speed"):
        arm.move_to_joints(Q_SAFE, speed=-1.0)


def test_refusal_outside_workspace_makes_no_motion_call():
    arm, fake = make_arm()
    before = len(fake.calls)
    below_table = make_T(topdown_R(0.0), [0.4, 0.0, -0.05])
    with pytest.raises(WorkspaceViolationError, match="below the table"):
        arm.move_cartesian([make_T(topdown_R(0.0), [0.4, 0.0, 0.2]), below_table])
    outside = make_T(topdown_R(0.0), [2.0, 0.0, 0.3])
    with pytest.raises(WorkspaceViolationError, match="outside the workspace"):
        arm.move_cartesian([outside])
    assert len(fake.calls) == before  # not even an IK query
    # A joint target whose TCP dips under the table (shoulder and elbow folded down).
    q_low = np.array([0.0, 0.9, -1.0, 0.0, 1.6, 0.0])
    assert arm.T_world_tcp_of(q_low)[2, 3] < 0
    with pytest.raises(WorkspaceViolationError, match="joint target"):
        arm.move_to_joints(q_low)
    with pytest.raises(InvalidInputError, match="joint3"):
        arm.move_to_joints([0, 0, 1.0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="6 joint angles"):
        arm.move_to_joints([0, 0, 0])
    with pytest.raises(InvalidInputError, match="not finite"):
        arm.move_to_joints([0, 0, np.nan, 0, 0, 0])
    assert len(fake.calls) == before  # refused before any call to the SDK
    # A path that dips under the table between two safe ends is refused too (a read, no motion).
    q_far = np.array([-1.34, 1.08, 0.07, 0.0, 1.02, 0.0])
    assert arm.config.workspace.contains(arm.T_world_tcp_of(q_far)[:3, 3])
    with pytest.raises(WorkspaceViolationError, match="joint path point"):
        arm.move_to_joints(q_far)
    assert motion_calls(fake) == []


def test_unreachable_cartesian_target_is_refused_before_motion():
    arm, fake = make_arm()
    fake.reachable = False
    with pytest.raises(UnreachableError, match="waypoint 0"):
        arm.move_cartesian([make_T(topdown_R(0.0), [0.4, 0.0, 0.2])])
    assert motion_calls(fake) == []


def test_controller_error_stops_and_is_reported_with_its_meaning():
    arm, fake = make_arm()
    arm.move_to_joints(Q_SAFE + 0.05)
    fake.inject_error(31)  # collision: the SDK's report thread calls back
    assert fake.names()[-1] == "emergency_stop"
    n_motion = len(motion_calls(fake))
    with pytest.raises(XArmError, match="collision caused abnormal current") as ei:
        arm.move_to_joints(Q_SAFE)
    assert ei.value.code == 31 and ei.value.family == "controller-error"
    assert len(motion_calls(fake)) == n_motion
    arm.recover()  # clean_error -> motion_enable -> set_mode -> set_state(0)
    tail = fake.names()[-5:]
    assert tail == ["clean_error", "clean_warn", "motion_enable", "set_mode", "set_state"]
    arm.move_to_joints(Q_SAFE)
    assert fake.error_code == 0 and not fake.violations


def test_failed_motion_code_stops_the_arm():
    arm, fake = make_arm()
    orig = fake.set_servo_angle

    def failing(*a, **k):
        orig(*a, **k)
        return 12  # the SDK's "parameter error"

    fake.set_servo_angle = failing
    with pytest.raises(XArmError, match="parameter error"):
        arm.move_to_joints(Q_SAFE + 0.02)
    assert fake.names()[-1] == "emergency_stop"
    fake.set_servo_angle = orig
    fake._enabled = False  # motors disabled behind the driver's back: the SDK answers -2
    n = len(motion_calls(fake))
    with pytest.raises(XArmError, match="not ready"):
        arm.move_to_joints(Q_SAFE)
    assert len(motion_calls(fake)) == n  # the driver does not re-enable motors by itself
    arm.recover()
    arm.move_to_joints(Q_SAFE)
    np.testing.assert_allclose(fake.q, Q_SAFE)


def test_stop_interrupts_a_blocking_move_and_next_move_rearms():
    arm, fake = make_arm()
    fake.move_delay_s = 5.0
    t0 = time.perf_counter()
    t, out = in_thread(arm.move_to_joints, Q_SAFE + 0.1)
    time.sleep(0.1)
    arm.stop()
    t.join(2.0)
    assert not t.is_alive() and time.perf_counter() - t0 < 2.0
    assert out and isinstance(out[0], ArmError)
    fake.move_delay_s = 0.0
    n = len(fake.calls)
    arm.move_to_joints(Q_SAFE)
    after = [c[0] for c in fake.calls[n:]]
    assert after.index("set_state") < after.index("set_servo_angle")
    assert fake.state != 4


def test_lost_connection_stops_and_refuses():
    arm, fake = make_arm()
    arm.start_servo()
    fake.drop_connection()
    assert not arm.is_connected
    time.sleep(0.05)
    n = len(fake.calls_to("set_servo_angle_j"))
    time.sleep(0.1)
    assert len(fake.calls_to("set_servo_angle_j")) == n  # the stream stopped
    with pytest.raises(NotConnectedError, match="lost the connection"):
        arm.move_to_joints(Q_SAFE)
    arm.stop()  # still works


def test_servo_stream_is_steady_capped_and_watchdogged():
    rate, vmax = 100.0, 0.5
    arm, fake = make_arm(servo_rate_hz=rate, max_joint_speed=vmax, servo_watchdog_s=0.15)
    arm.start_servo()
    assert fake.mode == 1
    target = Q_SAFE + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    t_end = time.perf_counter() + 0.6
    while time.perf_counter() < t_end:  # the operator keeps sending the same target
        arm.servo_joints(target)
        time.sleep(0.03)
    time.sleep(0.4)  # operator goes quiet: watchdog holds
    arm.stop_servo()
    calls = fake.calls_to("set_servo_angle_j")
    stamps = np.array([c[3] for c in calls])
    qs = np.array([c[1][0][:6] for c in calls])
    dt = np.diff(stamps)
    # It streamed, and never faster than the rate (a loaded machine may run it slower: the
    # achieved rate is a figure for scripts/bench_webteleop.py, not a test's wall-clock bound).
    assert len(calls) >= 10
    assert np.median(dt) >= 0.85 / rate
    assert np.max(np.abs(np.diff(qs, axis=0))) <= vmax / rate + 1e-9
    # 0.6 s at 0.5 rad/s: joint1 travelled about 0.3 rad at most, never past the target.
    assert qs[-1, 0] <= target[0] + 1e-9
    assert not fake.violations
    with pytest.raises(WorkspaceViolationError):
        arm.start_servo()
        arm.servo_joints([0.0, 0.9, -1.0, 0.0, 1.6, 0.0])
    arm.stop_servo()


def test_servo_watchdog_holds_when_targets_stop():
    arm, fake = make_arm(servo_rate_hz=100.0, max_joint_speed=0.2, servo_watchdog_s=0.05)
    arm.start_servo()
    arm.servo_joints(Q_SAFE + np.array([1.0, 0, 0, 0, 0, 0]))  # far away, sent once
    time.sleep(0.3)
    arm.stop_servo()
    qs = np.array([c[1][0][:6] for c in fake.calls_to("set_servo_angle_j")])
    moved = qs[-1, 0] - Q_SAFE[0]
    assert 0.0 < moved < 0.2 * 0.15  # moved only until the watchdog tripped


def test_gripper_units_and_feedback():
    arm, fake = make_arm()
    st = arm.set_gripper(0.04)
    assert fake.calls_to("set_gripper_position")[-1][1][0] == 400
    assert st.width == pytest.approx(0.04) and not st.closed and st.force == 0.0
    arm.open_gripper()
    assert fake.calls_to("set_gripper_position")[-1][1][0] == 850
    fake.gripper_obstacle_pos = 300.0  # a 30 mm object between the fingers
    st = arm.close_gripper()
    assert st.closed and st.width == pytest.approx(0.03) and st.force == C.GRIPPER_MAX_FORCE
    fake.gripper_err = 33
    with pytest.raises(XArmError, match="gripper drive overloaded"):
        arm.set_gripper(0.02)


def test_g2_force_command_reaches_the_sdk_and_the_readout_is_the_grippers():
    arm, fake = make_arm(gripper_model="g2")
    fake.gripper_obstacle_pos = 300.0  # a 30 mm object
    st = arm.close_gripper(force=20.0)
    call = fake.calls_to("set_gripper_g2_position")[-1]
    assert call[1][0] == 0.0 and call[2]["force"] == 40 and call[2]["wait"] is True  # 20/50 N
    assert not fake.calls_to("set_gripper_position")
    assert st.closed and st.width == pytest.approx(0.03)
    assert st.force == pytest.approx(20.0)  # read back over RS-485 (40 % of 50 N)
    assert fake.calls_to("set_rs485_data")[-1][1][0] == [0x08, 0x03, 0x05, 0x00, 0x00, 0x01]
    st = arm.set_gripper(0.05)
    assert fake.calls_to("set_gripper_g2_position")[-1][1][0] == pytest.approx(50.0)
    assert fake.calls_to("set_gripper_g2_position")[-1][2]["force"] == 100  # default: rated
    assert st.force == 0.0 and st.width == pytest.approx(0.05)
    with pytest.raises(InvalidInputError, match="gripper_model"):
        XArm6RealConfig(gripper_model="robotiq")


def test_g1_force_is_estimated_from_the_sdk_grasp_status(caplog):
    arm, fake = make_arm()
    fake.gripper_obstacle_pos = 300.0
    with caplog.at_level("WARNING"):
        st = arm.close_gripper(force=10.0)
        arm.close_gripper(force=10.0)
    assert [r.message for r in caplog.records].count(
        "the xArm Gripper (G1) has no force setting in the SDK: a grip force of 10.0 N is not "
        "applied (it grips at its own current)") == 1  # said once, not on every close
    assert st.force == pytest.approx(10.0) and fake.calls_to("get_gripper_status")
    fake.lose_object_after(0.0)  # nothing between the fingers any more: status leaves grasp
    st = arm.get_state().gripper
    assert st.force == 0.0 and st.width < 0.001
    fake.gripper_status_supported = False  # old firmware: the width rule
    fake.gripper_obstacle_pos = 300.0
    assert arm.close_gripper().force == C.GRIPPER_MAX_FORCE


def test_state_readout_matches_kinematics():
    arm, fake = make_arm()
    st = arm.get_state()
    np.testing.assert_allclose(st.q, fake.q)
    np.testing.assert_allclose(st.T_world_tcp, arm.T_world_tcp_of(fake.q), atol=1e-9)
    assert st.gripper.width == pytest.approx(C.GRIPPER_STROKE)


def test_missing_sdk_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "xarm", None)
    monkeypatch.setitem(sys.modules, "xarm.wrapper", None)
    with pytest.raises(ArmError, match=r"pip install 'teleograsp\[xarm\]'"):
        XArm6Real(XArm6RealConfig()).connect()


def test_fake_matches_the_real_sdk_signatures():
    wrapper = pytest.importorskip("xarm.wrapper")
    real = wrapper.XArmAPI
    for name, fn in inspect.getmembers(FakeXArmAPI, inspect.isfunction):
        if name.startswith("_") and name != "__init__" or name in ("names", "calls_to",
                                                                      "inject_error",
                                                                      "drop_connection",
                                                                      "lose_object_after"):
            continue
        assert hasattr(real, name), f"the SDK has no {name}"
        real_params = list(inspect.signature(getattr(real, name)).parameters)
        fake_params = [p for p in inspect.signature(fn).parameters if p != "kwargs"]
        assert [p for p in real_params if p != "kwargs"] == fake_params, name
    for prop in ("connected", "error_code", "warn_code", "state", "mode",
                 "realtime_joint_speeds"):
        assert isinstance(getattr(real, prop), property), prop


def test_a_move_waiting_behind_another_never_starts_after_stop():
    arm, fake = make_arm()
    fake.move_delay_s = 5.0
    first, first_out = in_thread(arm.move_to_joints, Q_SAFE + 0.1)
    time.sleep(0.1)
    second, second_out = in_thread(arm.move_to_joints, Q_SAFE - 0.1)  # waits for the lock
    time.sleep(0.1)
    arm.stop()
    first.join(3.0)
    second.join(3.0)
    targets = [c for c in fake.calls if c[0] == "set_servo_angle"]
    errors = [e for e in (*first_out, *second_out) if isinstance(e, BaseException)]
    assert len(targets) == 1 and len(errors) == 2
    assert any("cancelled by Stop" in str(e) for e in errors)


def servo_commands(fake: FakeXArmAPI) -> np.ndarray:
    return np.array([c[1][0][:6] for c in fake.calls_to("set_servo_angle_j")])


def test_servo_stream_caps_speed_and_acceleration_and_lands_on_the_target():
    rate, vmax, acc = 100.0, 0.5, 2.0
    arm, fake = make_arm(servo_rate_hz=rate, max_joint_speed=vmax, joint_acc=acc,
                         servo_watchdog_s=5.0)
    arm.start_servo()
    target = Q_SAFE + np.array([0.25, -0.1, 0.0, 0.0, 0.0, 0.0])
    arm.servo_joints(target)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not np.allclose(fake.q, target, atol=0.0):
        time.sleep(0.05)
    arm.stop_servo()
    qs = servo_commands(fake)
    np.testing.assert_array_equal(qs[-1], target)  # reached exactly, never past it
    v = np.diff(qs, axis=0) * rate  # commanded speed per tick
    assert np.abs(v).max() <= vmax + 1e-9
    dv = np.abs(np.diff(np.vstack([np.zeros(6), v, np.zeros(6)]), axis=0)) * rate
    for j in range(6):  # each joint changes speed at the cap, twice it as it lands
        landing = int(np.argmax(qs[:, j] == target[j]))
        assert np.delete(dv[:, j], [landing - 1, landing]).max() <= acc * (1 + 1e-6)
        assert dv[:, j].max() <= 2 * acc * (1 + 1e-6)
    assert (np.sign(target - Q_SAFE)[:2] * (qs[:, :2] - target[:2])).max() <= 1e-12
    assert not fake.violations


def test_servo_stalls_never_make_the_command_jump():
    rate, vmax = 100.0, 0.5
    arm, fake = make_arm(servo_rate_hz=rate, max_joint_speed=vmax, joint_acc=5.0,
                         servo_watchdog_s=5.0, servo_stall_s=0.15)
    fake.servo_stall_calls = {10, 30, 31}  # three 190 ms blocks, two in a row
    fake.servo_drop_calls = {20, 45, 46}  # lost commands, two in a row
    arm.start_servo()
    arm.servo_joints(Q_SAFE + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and len(fake.calls_to("set_servo_angle_j")) < 60:
        time.sleep(0.05)
    stream = arm.servo_stream
    assert stream is not None and stream.running  # stalls and drops below the limits
    arm.stop_servo()
    assert stream.stalls >= 3 and stream.missed == 3 and stream.fault is None
    qs = servo_commands(fake)
    reached = np.array([q for i, q in enumerate(qs) if i not in fake.servo_drop_calls])
    # what reached the arm moves one capped step per command, stalls or not
    assert np.abs(np.diff(reached, axis=0)).max() <= vmax / rate + 1e-9
    for i in sorted(fake.servo_drop_calls):  # a lost command is sent again, unchanged
        nxt = min(j for j in range(i + 1, len(qs)) if j not in fake.servo_drop_calls)
        np.testing.assert_array_equal(qs[nxt], qs[i])


@pytest.mark.parametrize("fault", ["stall", "drop"])
def test_a_servo_link_that_keeps_failing_stops_the_arm(fault):
    arm, fake = make_arm(servo_rate_hz=100.0, servo_watchdog_s=5.0, servo_stall_s=0.15,
                         servo_max_stalls=3, servo_max_missed=3)
    calls = set(range(5, 40))
    if fault == "stall":
        fake.servo_stall_calls = calls
    else:
        fake.servo_drop_calls = calls
    arm.start_servo()
    arm.servo_joints(Q_SAFE + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]))
    stream = arm.servo_stream
    assert stream is not None
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and stream.fault is None:
        time.sleep(0.02)
    assert isinstance(stream.fault, ArmError)
    assert ("took over 150 ms" if fault == "stall" else "failed") in str(stream.fault)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and "emergency_stop" not in fake.names():
        time.sleep(0.02)
    assert "emergency_stop" in fake.names()  # the driver stopped the arm
    assert not stream.running
    n = len(fake.calls_to("set_servo_angle_j"))
    assert n == 5 + 3  # the failures counted up to the limit, then nothing more was sent
    with pytest.raises(ArmError, match="not running"):
        arm.servo_joints(Q_SAFE)
