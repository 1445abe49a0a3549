"""Headless gizmo scripting of TeleopSession with the real mink IK and joint limits."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from robots.xarm6 import constants as C  # noqa: E402
from robots.xarm6.kinematics import XArm6Kinematics  # noqa: E402
from teleograsp.core.errors import InvalidInputError  # noqa: E402
from teleograsp.core.transforms import make_T, rot_x, rot_z, rotation_angle  # noqa: E402
from tests.test_webteleop_support import InstantArm  # noqa: E402
from webteleop.client import ClientHandle  # noqa: E402
from webteleop.session import SessionConfig, TeleopSession  # noqa: E402


@pytest.fixture(scope="module")
def kin() -> XArm6Kinematics:
    return XArm6Kinematics()


@pytest.fixture(scope="module")
def synthetic_frame():
    from scenes.synthetic import make_scene

    return make_scene(3, 3).frame


class FrameCamera:
    """Serves one rendered frame (the synthetic tabletop) as the wrist camera."""

    def __init__(self, frame) -> None:
        self.frame = frame

    def capture(self):
        return self.frame


def make_session(kin, tmp_path=None, frame=None, **cfg) -> tuple[TeleopSession, InstantArm]:
    from webteleop.search import detect_searcher

    arm = InstantArm(XArm6Kinematics())
    store = None
    if tmp_path is not None:
        from webteleop.demo_store import LibraryDemoStore

        store = LibraryDemoStore(tmp_path / "demos")
    s = TeleopSession(arm, kin, wrist_camera=None if frame is None else FrameCamera(frame),
                      searcher=detect_searcher(), demos=store,
                      config=SessionConfig(simulate_rate_hz=0.0, **cfg))
    return s, arm


def within_limits(q) -> bool:
    return bool(np.all(q >= C.JOINT_LOWER - 1e-9) and np.all(q <= C.JOINT_UPPER + 1e-9))


def test_initialize_reaches_detection_pose(kin):
    s, arm = make_session(kin)
    assert s.initialize(wait=True)
    T_cam = C.T_world_camera_from_tcp(kin.fk(arm.q))
    assert abs(T_cam[2, 3] - (C.TABLE_Z + C.DETECTION_HEIGHT)) < 2e-3
    assert T_cam[:3, 2] @ np.array([0, 0, -1.0]) > np.cos(np.deg2rad(1.0))  # looking down
    assert np.allclose(s.q_preview, arm.q)
    assert "detection pose" in s.status


def test_gizmo_scripting_record_move_simulate_save(kin, tmp_path, synthetic_frame):
    s, arm = make_session(kin, tmp_path, synthetic_frame)
    events: list[str] = []
    s.subscribe(lambda ev: events.append(ev.kind))
    assert s.initialize(wait=True)
    T0 = s.T_target

    # Pose mode: the preview follows position and orientation along a path.
    s.set_follow_mode("pose")
    for k in range(8):
        T = T0 @ make_T(rot_z(0.05 * k) @ rot_x(0.03 * k), [0.01 * k, -0.008 * k, 0.004 * k])
        up = s.set_target(T)
        assert up.accepted, up.reason
        T_fk = kin.fk(up.q)
        assert np.linalg.norm(T_fk[:3, 3] - T[:3, 3]) < 3e-3
        assert rotation_angle(T_fk[:3, :3], T[:3, :3]) < 0.03
        assert within_limits(up.q)
    assert "preview" in events and "target" in events

    # Position mode: the orientation stays where it was whatever the gizmo's rotation.
    s.set_follow_mode("position")
    R_fixed = s.T_target[:3, :3]
    base = s.T_target
    for k in range(6):
        T = make_T(rot_z(0.3 * k) @ rot_x(0.2), base[:3, 3] + [0.012 * k, 0.01 * k, -0.01 * k])
        up = s.set_target(T)
        assert up.accepted, up.reason
        np.testing.assert_allclose(up.T_world_tcp[:3, :3], R_fixed, atol=1e-12)
        assert rotation_angle(kin.fk(up.q)[:3, :3], R_fixed) < 0.03
        assert np.allclose(up.T_world_tcp[:3, 3], T[:3, 3])
        s.set_gripper(k >= 4)
        assert s.record_waypoint() is not None
    assert len(s.waypoints) == 6
    s.back()
    wps = s.waypoints
    assert len(wps) == 5 and "5" in s.status

    # Move steps the virtual arm through the waypoints, one per press.
    for i, wp in enumerate(wps):
        assert s.move() == i
        assert np.allclose(s.q_preview, wp.q)
        assert np.linalg.norm(kin.fk(s.q_preview)[:3, 3] - wp.T_world_tcp[:3, 3]) < 3e-3
        assert s.preview_gripper_closed == wp.gripper_closed
        assert within_limits(s.q_preview)
    arm_q_before = arm.q.copy()

    # Simulate all plays the whole trajectory, gripper included; the real arm does not move.
    played: list[tuple[np.ndarray, bool]] = []
    assert s.simulate_all(wait=True, on_frame=lambda q, c: played.append((q.copy(), c)))
    assert len(played) >= len(wps) * s.config.simulate_steps
    assert all(within_limits(q) for q, _ in played)
    assert np.allclose(played[-1][0], wps[-1].q)
    assert [c for _, c in played][-1] is True and played[0][1] is False
    for wp in wps:  # every waypoint is visited on the way
        assert min(np.abs(q - wp.q).max() for q, _ in played) < 1e-9
    assert np.allclose(arm.q, arm_q_before)

    # Save writes a demonstration of the selected object that reloads equal.
    assert s.search(wait=True)
    assert s.detections, s.status
    name = s.save_demonstration("cup")
    assert name is not None, s.status
    from grasping.demos import DemoLibrary

    demo = DemoLibrary(tmp_path / "demos").get(name)
    assert demo.label == "cup" and demo.num_waypoints == 5
    np.testing.assert_allclose(demo.waypoints[:-1], np.stack([w.T_world_tcp for w in wps])[:-1])
    np.testing.assert_allclose(demo.T_world_tcp_grasp_raw, wps[-1].T_world_tcp)
    np.testing.assert_allclose(demo.gripper, [0.0 if w.gripper_closed else C.GRIPPER_STROKE
                                              for w in wps])
    sel = s.selected
    assert sel is not None
    np.testing.assert_allclose(demo.points_camera, s.detections[sel].points_camera)
    assert demo.frame is not None and np.array_equal(demo.frame.rgb, synthetic_frame.rgb)
    assert [e.name for e in s.demo_entries()] == [name]
    assert s.demo_entries()[0].object_id == sel
    assert s.waypoints == [] and "recording is cleared" in s.status  # Save ends the recording
    assert s.next_execute().startswith("Execute: ") and "waypoint" not in s.next_execute()
    assert s.save_demonstration("Tasse für Kaffee") is None  # nothing recorded any more
    assert s.record_waypoint() is not None
    assert s.next_execute().startswith("Execute: your 1 waypoint")
    unicode_name = s.save_demonstration("Tasse für Kaffee")  # Unicode letters are letters
    assert unicode_name is not None, s.status
    assert all(c.isascii() for c in unicode_name)  # the folder name stays a plain id
    assert s.record_waypoint() is not None
    assert s.save_demonstration("mug\nrim") is None  # a line break is refused, not hidden
    assert "letters (any language)" in s.status
    s.clear_waypoints()
    s.delete_demonstration(unicode_name)
    s.delete_demonstration(name)
    assert s.demo_entries() == []
    assert any(ln.source is None for ln in s.log_lines(200))


def test_unreachable_target_keeps_preview_and_says_why(kin):
    s, _ = make_session(kin)
    s.initialize(wait=True)
    q_before = s.q_preview
    far = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 0.3]) @ make_T(t=[0, 0, 0])
    far[:3, 3] = [0.80, 0.55, 0.35]  # inside the workspace box, beyond the reach
    up = s.set_target(far)
    assert not up.accepted
    assert np.allclose(s.q_preview, q_before)
    assert "unreachable" in s.status and not s.target_ok
    assert s.record_waypoint() is None and "unreachable" in s.status
    # Outside the workspace box: clamped, and the log says so.
    out = s.T_target
    out[2, 3] = -0.2
    up = s.set_target(out)
    assert up.clamped and up.T_world_tcp[2, 3] >= 0.0
    assert any("outside the workspace" in ln.message for ln in s.log_lines())


def test_bad_input_and_nothing_detected(kin):
    s, _ = make_session(kin)
    with pytest.raises(InvalidInputError, match="follow mode"):
        s.set_follow_mode("sideways")
    with pytest.raises(InvalidInputError, match="T_world_tcp"):
        s.set_target(np.full((4, 4), np.nan))
    h = ClientHandle(s, "b1")
    s.control.take("b1")
    h.set_target_pose([0, "x", None], [1, 0, 0, 0])  # garbage from a browser: refused, no raise
    assert "refused" in s.status
    h.set_target_pose([0.3, 0.0, 0.3], [0, 0, 0, 0])
    assert "quaternion" in s.status
    s.back()
    assert "no waypoints" in s.status
    assert not s.execute()
    from scenes.synthetic import make_scene

    s.wrist_camera = FrameCamera(make_scene(0, 0).frame)  # an empty table
    s.search(wait=True)
    assert "nothing detected" in s.status and s.detections == []


def test_viewer_is_refused_and_stop_halts_execute(kin):
    s, arm = make_session(kin)
    s.initialize(wait=True)
    for dz in (0.0, -0.03, -0.06):
        T = s.T_target
        T[2, 3] += dz
        s.set_target(T)
        s.record_waypoint()
    boss, viewer = ClientHandle(s, "b1"), ClientHandle(s, "b2")
    assert boss.take_control()
    assert not viewer.take_control()
    n = len(arm.commands)
    viewer.execute()
    viewer.record_waypoint()
    assert len(arm.commands) == n and len(s.waypoints) == 3
    assert "viewer" in s.status_for("b2") and "viewer" not in s.status  # told to b2 alone
    refusal = [ln for ln in s.log_lines(20) if "Execute refused" in ln.message][-1]
    assert refusal.source == "b2" and refusal.private  # the history says who was refused
    assert refusal in s.log_for("b2") and refusal not in s.log_for("b1")
    assert "viewer" not in s.status_for("b1")
    arm.step_delay = 5.0
    assert boss.execute()
    time.sleep(0.1)
    assert s.busy == "execute"
    t0 = time.perf_counter()
    viewer.stop()  # anyone may stop
    assert s.wait_idle(3.0) and time.perf_counter() - t0 < 1.0
    assert ("stop", None) in arm.commands
    assert s.busy is None
    # The holder dropping its connection mid-motion stops that motion and releases control.
    arm.stopped.clear()
    arm.commands.clear()
    assert boss.execute()
    time.sleep(0.1)
    assert s.busy == "execute"
    boss.disconnect()
    assert s.wait_idle(3.0) and ("stop", None) in arm.commands
    assert "disconnected" in " ".join(ln.message for ln in s.log_lines())
    assert s.control.holder is None and viewer.take_control()


def test_two_uis_share_one_session(kin):
    s, _ = make_session(kin)
    seen_a: list[str] = []
    seen_b: list[str] = []
    s.subscribe(lambda ev: seen_a.append(ev.kind))
    s.subscribe(lambda ev: seen_b.append(ev.kind))
    def broken(ev) -> None:
        raise RuntimeError(f"a broken UI on {ev.kind}")

    s.subscribe(broken)  # a broken UI does not break the others
    threads = [threading.Thread(target=s.set_gripper, args=(bool(i % 2),)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert seen_a.count("gripper") == 8 and seen_a == seen_b


def test_token_needed_beyond_loopback(kin):
    from webteleop.control import needs_token, new_token

    assert not needs_token("127.0.0.1") and not needs_token("localhost")
    assert needs_token("0.0.0.0") and needs_token("192.168.1.20")
    token = new_token()
    arm = InstantArm(XArm6Kinematics())
    s = TeleopSession(arm, kin, token=token)
    h = ClientHandle(s, "remote")
    assert not h.take_control() and "token" in s.status_for("remote")
    assert not h.authenticate("guess") and "wrong" in s.status_for("remote")
    assert not h.authenticate(None)  # type: ignore[arg-type]  (garbage from a browser)
    assert not h.take_control()
    assert h.authenticate(token) and h.take_control() and h.has_control
    assert h.release_control() and not h.has_control
