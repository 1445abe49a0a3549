"""The distributed deployment with real separate processes on loopback: the robot server
(MuJoCo twin + recorded frames) and the grasp service (perception), talking Zenoh."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

pytest.importorskip("zenoh", reason="needs the 'distributed' extra (eclipse-zenoh)")

from grasping.service import RemoteGraspService
from robots.server import RemoteArm, RemoteCamera
from robots.xarm6.safety import DEFAULT_WORKSPACE
from teleograsp.core.errors import ServiceUnavailableError, WorkspaceViolationError
from tests.distributed_helpers import Procs, endpoint
from tests.helpers import free_port, in_thread


@pytest.fixture(scope="module")
def frame_path(tmp_path_factory):
    from scenes.synthetic import make_scene

    path = tmp_path_factory.mktemp("frames") / "scene0.npz"
    make_scene(0, 3).frame.save_npz(path)
    return path


@pytest.fixture(scope="module")
def procs():
    p = Procs()
    yield p
    p.cleanup()


@pytest.fixture(scope="module")
def robot(procs, frame_path):
    ep = endpoint(free_port())
    proc = procs.start("teleograsp.cli.robot_server", "--twin", "--frames", str(frame_path),
                       "--listen", ep, "--frame-hz", "10")
    arm, cam = RemoteArm(ep, timeout=5.0), RemoteCamera(ep, timeout=5.0)
    arm.connect()
    cam.connect()
    yield proc, ep, arm, cam
    arm.disconnect()
    cam.disconnect()


def start_grasp_service(procs: Procs, ep: str):
    return procs.start("grasping.service", "--listen", ep, "--handler", "perception")


@pytest.fixture(scope="module")
def grasp_service(procs):
    ep = endpoint(free_port())
    return start_grasp_service(procs, ep), ep


def test_grasp_service_answers_a_frame_from_the_robot_server(robot, grasp_service):
    from grasping.perception.detect import detect

    _, _, _, cam = robot
    _, gep = grasp_service
    gs = RemoteGraspService(gep, timeout=10.0)
    assert gs.connect()["handler"] == "perception"
    frame = cam.capture()
    assert frame.rgb.shape == (480, 640, 3) and frame.valid.mean() > 0.9
    reply = gs.request(frame)
    assert len(reply.grasps) == 3
    assert reply.info["handler"] == "perception" and reply.round_trip_s > 0
    result = detect(frame)  # the same answer as in-process, up to 0.1 mm depth units
    for g_remote, g_local in zip(reply.grasps, result.grasps):
        np.testing.assert_allclose(g_remote.position, g_local.position, atol=2e-3)
        assert DEFAULT_WORKSPACE.contains(g_remote.position)
    assert len(reply.detections) == len(result.detections)
    for d_remote, d_local in zip(reply.detections, result.detections):
        assert (d_remote.mask ^ d_local.mask).sum() <= 0.01 * d_local.mask.sum()
        assert d_remote.points_camera.shape[1] == 3 and d_remote.initial_grasp is not None
    gs.close()


def test_webteleop_remote_rig_searches_through_the_service(robot, grasp_service):
    from webteleop.remote import build_remote_rig

    _, ep, _, _ = robot
    _, gep = grasp_service
    rig = build_remote_rig(ep, gep, timeout=5.0)
    try:
        assert rig.user_camera is None  # recorded frames: a wrist camera only
        rig.grasp_service.connect(timeout=10.0)
        frame = rig.wrist_camera.capture()
        q = rig.arm.get_state().q
        res = rig.searcher(frame, q)
        assert len(res.detections) == 3 and len(res.grasps) == 3
        assert sorted(g.object_id for g in res.grasps) == [0, 1, 2]
        assert res.timings["round_trip"] > 0
    finally:
        rig.close()


def test_killed_grasp_service_fails_clearly_arm_still_and_restart_restores(robot, procs):
    server_proc, _, arm, cam = robot
    gep = endpoint(free_port())
    service = start_grasp_service(procs, gep)
    gs = RemoteGraspService(gep, timeout=3.0)
    gs.connect()
    frame = cam.capture()
    assert gs(frame)
    q0 = arm.get_state().q
    procs.kill(service)
    t0 = time.perf_counter()
    with pytest.raises(ServiceUnavailableError, match=f"grasp service at {gep}"):
        gs(frame)
    assert time.perf_counter() - t0 < 3.0 + 1.0
    np.testing.assert_allclose(arm.get_state().q, q0, atol=1e-9)  # the arm stayed still
    assert server_proc.poll() is None
    start_grasp_service(procs, gep)  # same endpoint; the robot server is not touched
    gs.connect(timeout=15.0)
    assert len(gs(frame)) == 3
    assert server_proc.poll() is None
    np.testing.assert_allclose(arm.get_state().q, q0, atol=1e-9)
    gs.close()


def test_remote_arm_moves_refuses_and_stops(robot):
    _, _, arm, _ = robot
    q0 = arm.get_state().q
    target = q0 + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    arm.move_to_joints(target, speed=1.0)
    np.testing.assert_allclose(arm.get_state().q, target, atol=5e-3)
    with pytest.raises(WorkspaceViolationError, match="robot server at"):
        arm.move_to_joints(np.zeros(6))  # TCP under the table on the way
    np.testing.assert_allclose(arm.get_state().q, target, atol=5e-3)
    # A slow move, interrupted by stop from another client thread.
    far = target + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    t, _ = in_thread(arm.move_to_joints, far, speed=0.2)
    time.sleep(0.5)
    arm.stop()
    t.join(10.0)
    assert not t.is_alive() and time.perf_counter() - t0 < 2.5  # the full move takes 3 s
    q_stop = arm.get_state().q
    assert target[0] + 0.02 < q_stop[0] < far[0] - 0.1
    arm.move_to_joints(target, speed=1.0)  # usable again after a stop


def test_two_subscribers_receive_published_frames(robot):
    _, ep, _, _ = robot
    counts = [0, 0]
    cams = [RemoteCamera(ep), RemoteCamera(ep)]
    for i, c in enumerate(cams):
        c.connect()
        c.subscribe(lambda f, i=i: counts.__setitem__(i, counts[i] + 1))
    time.sleep(1.5)
    for c in cams:
        assert c.latest is not None and c.latest.rgb.shape == (480, 640, 3)
        c.disconnect()
    assert min(counts) >= 5  # published at 10 Hz


def test_unreachable_robot_server_raises_service_unavailable():
    arm = RemoteArm(endpoint(free_port()), timeout=1.0)
    t0 = time.perf_counter()
    with pytest.raises(ServiceUnavailableError, match="robot server at tcp/127.0.0.1"):
        arm.connect()
    assert time.perf_counter() - t0 < 4.0
    arm.disconnect()


def test_twin_server_renders_its_wrist_camera_at_the_arm_pose(procs):
    from robots.realsense.convert import T_world_camera_from_tcp

    ep = endpoint(free_port())
    procs.start("teleograsp.cli.robot_server", "--twin", "--listen", ep, "--frame-hz", "0")
    arm, cam = RemoteArm(ep, timeout=5.0), RemoteCamera(ep, timeout=20.0)
    arm.connect()
    cam.connect()
    try:
        frame = cam.capture()
        assert frame.rgb.shape == (480, 640, 3) and frame.rgb.std() > 1.0
        T_expected = T_world_camera_from_tcp(arm.get_state().T_world_tcp)
        np.testing.assert_allclose(frame.T_world_camera, T_expected, atol=1e-4)
    finally:
        arm.disconnect()
        cam.disconnect()


def test_a_demo_saved_in_the_app_reaches_the_grasp_service_and_changes_the_next_search(procs):
    """The operator's library follows the operator: webteleop over a robot server (the twin) and
    an engine grasp service, each its own process; Save sends the demonstration to the service
    (with its checksum), the next Search's grasp comes from it, Delete takes it back."""
    from teleograsp.core.transforms import make_T, rot_z, rotation_angle
    from webteleop.remote import ServiceDemoStore, build_remote_rig
    from webteleop.session import SessionConfig
    from webteleop.wiring import session_for

    ep, gep = endpoint(free_port()), endpoint(free_port())
    procs.start("teleograsp.cli.robot_server", "--twin", "--listen", ep, "--frame-hz", "0",
                "--scene-objects", "1", "--seed", "5")
    # The paper's key-point grasp (unchecked), which a demonstration replaces as the paper says
    # (the default search keeps a checked grasp over a learned one the check rejects, and this
    # made-up demonstration, turned 60 degrees, is not meant to pass it).
    procs.start("grasping.service", "--listen", gep, "--handler", "engine",
                "--engine.detection.candidates", "paper")
    rig = build_remote_rig(ep, gep, timeout=20.0)
    try:
        assert rig.grasp_service is not None and isinstance(rig.demos, ServiceDemoStore)
        assert rig.grasp_service.connect(timeout=30.0)["demos"] == 0
        s = session_for(rig, config=SessionConfig(simulate_rate_hz=0.0, second_looks=0))
        assert s.initialize(wait=True), s.status
        assert s.search(wait=True), s.status
        assert s.detections and s.selected is not None, s.status
        sel = s.selected
        g0 = s.grasps_for(sel)[0]
        assert g0.provenance == "initial"
        # The operator demonstrates a grasp turned 60 degrees from the initial one, from above.
        T_grasp = g0.T_world_tcp @ make_T(rot_z(np.deg2rad(60.0)))
        for dz, closed in ((0.12, False), (0.0, False), (0.0, True)):
            T = T_grasp.copy()
            T[2, 3] += dz
            up = s.set_target(T)
            assert up.accepted, up.reason
            s.set_gripper(closed)
            assert s.record_waypoint() is not None, s.status
        name = s.save_demonstration("thing")
        assert name is not None, s.status
        assert rig.grasp_service.demo_ids() == [name]  # there before the next Search
        assert s.search(wait=True), s.status
        g1 = s.grasps_for(s.selected)[0]
        assert g1.provenance != "initial" and g1.info.get("demo_id") == name
        assert g1.waypoints is not None  # the demonstrated approach, over the wire
        assert rotation_angle(g1.T_world_tcp[:3, :3], g0.T_world_tcp[:3, :3]) > np.deg2rad(20)
        s.delete_demonstration(name)
        assert rig.grasp_service.demo_ids() == []
    finally:
        rig.close()


def test_remote_arm_streams_live_targets_and_stop_ends_the_stream(procs):
    """Live teleoperation over the robot server: targets stream on their own lane, the server's
    arm follows under its caps, Stop ends the stream and a late target is refused."""
    from teleograsp.core.errors import ArmError

    ep = endpoint(free_port())
    procs.start("teleograsp.cli.robot_server", "--twin", "--listen", ep, "--frame-hz", "0")
    arm = RemoteArm(ep, timeout=5.0)
    arm.connect()
    try:
        q0 = arm.get_state().q
        arm.start_servo()
        assert arm.servo_running
        target = q0 + np.array([0.1, 0.0, 0.0, 0.0, 0.05, 0.0])
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            arm.servo_joints(target)  # as a gizmo drag sends them
            if np.abs(arm.get_state().q - target).max() < 5e-3:
                break
            time.sleep(0.03)
        assert np.abs(arm.get_state().q - target).max() < 5e-3
        arm.stop()
        arm.get_state()  # the server says whether it still streams
        assert not arm.servo_running
        with pytest.raises(ArmError, match="not running"):
            arm.servo_joints(q0)
    finally:
        arm.disconnect()


@pytest.mark.slow
def test_a_new_cell_end_to_end_calibrate_teach_and_execute(procs, tmp_path):
    """A new cell on the twin, every part its own process: teleograsp-calibrate writes the cell
    file; the robot server and the grasp service load it; the operator's session (over both)
    records a demonstration, the service uses it, and Execute holds the object after the lift."""
    import subprocess
    import sys

    from grasping.planning.pick import PickOutcome
    from robots.cell_calibration import CellCalibration
    from webteleop.remote import build_remote_rig
    from webteleop.session import SessionConfig
    from webteleop.wiring import session_for

    cell = tmp_path / "cell.json"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    r = subprocess.run([sys.executable, "-m", "teleograsp.cli.calibrate", "--out", str(cell),
                        "--poses", "6"], env=env, capture_output=True, text=True, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stderr
    cal = CellCalibration.load(cell)
    ep, gep = endpoint(free_port()), endpoint(free_port())
    procs.start("teleograsp.cli.robot_server", "--twin", "--listen", ep, "--frame-hz", "0",
                "--scene-objects", "1", "--seed", "5", "--calibration", str(cell))
    procs.start("grasping.service", "--listen", gep, "--handler", "engine", "--calibration",
                str(cell))
    rig = build_remote_rig(ep, gep, timeout=20.0)
    try:
        assert rig.grasp_service is not None
        rig.grasp_service.connect(timeout=30.0)
        s = session_for(rig, config=SessionConfig(simulate_rate_hz=0.0, second_looks=0,
                                                  workspace=cal.workspace()))
        assert s.initialize(wait=True) and s.search(wait=True), s.status
        assert s.selected is not None, s.status
        g0 = s.grasps_for(s.selected)[0]
        for dz, closed in ((0.12, False), (0.0, False), (0.0, True)):  # the operator's grasp
            T = g0.T_world_tcp.copy()
            T[2, 3] += dz
            assert s.set_target(T).accepted
            s.set_gripper(closed)
            assert s.record_waypoint() is not None, s.status
        name = s.save_demonstration("box")
        assert name is not None and rig.grasp_service.demo_ids() == [name], s.status
        s.clear_waypoints()
        assert s.initialize(wait=True) and s.search(wait=True), s.status
        g1 = s.grasps_for(s.selected)[0]
        assert g1.info.get("demo_id") == name and g1.waypoints is not None
        assert s.execute(wait=True), s.status
        pick, what = s.last_pick
        assert "grasp" in what and pick is not None, s.last_execute
        assert pick.outcome == PickOutcome.HELD, s.last_execute
    finally:
        rig.close()
