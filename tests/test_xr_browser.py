"""The WebXR page in headless chromium with an emulated Meta Quest 3 (IWER), joined through the
bridge to a TeleopSession over the MuJoCo twin tabletop: the controller drives the session's
gizmo, its buttons record waypoints, toggle the gripper and switch the follow mode, the in-XR
panel runs Search and the page draws the grasps the perception proposed."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from tests.helpers import chromium_path, headless_chromium  # noqa: E402
from tests.xr_browser_helpers import (  # noqa: E402
    R_WORLD_ROOM,
    aim_left_at,
    controller_position,
    ensure_node_modules,
    enter_xr,
    press,
    set_button,
    set_controller,
    wait_frames,
    wait_synced,
)

pytestmark = pytest.mark.browser


def show_cloud(page, bridge, frame: bytes, condition: str, timeout_s: float = 60.0) -> None:
    """Send ``frame`` until the page's ``condition`` holds (the page may be slow to draw)."""
    import time

    deadline = time.monotonic() + timeout_s
    while True:
        bridge.publish_cloud(frame)
        try:
            page.wait_for_function(condition, timeout=5_000)
            return
        except Exception:
            if time.monotonic() > deadline:
                raise


@pytest.fixture(scope="module")
def rig():
    from webteleop.wiring import build_twin_rig, session_for

    r = build_twin_rig(seed=0, num_objects=3, realtime=False, noise=False)
    yield r, session_for(r)
    r.close()


@pytest.fixture(scope="module")
def bridge(rig):
    from webteleop.xr import start_bridge

    _, session = rig
    b = start_bridge(session, port=0, cloud_camera=rig[0].user_camera, cloud_hz=0.5,
                     max_points=8000)
    yield b
    b.stop()


@pytest.fixture(scope="module")
def page(bridge):
    why = ensure_node_modules()
    if why is not None:
        pytest.fail(why)
    exe = chromium_path()
    if exe is None:
        pytest.fail("chromium is not installed (sudo apt-get install -y chromium)")
    with headless_chromium(exe) as browser:
        pg = browser.new_page(viewport={"width": 800, "height": 480})
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        enter_xr(pg, bridge.url + "?emulate=quest3&aa=0")
        yield pg
        assert not errors, f"page errors: {errors}"


def test_controller_path_drives_the_session_gizmo(rig, page):
    _, session = rig
    seen: list[tuple[str, str | None]] = []
    unsubscribe = session.subscribe(lambda ev: seen.append((ev.kind, ev.source)))
    c0 = controller_position(page, "right")
    p0 = session.T_target[:3, 3].copy()
    R0 = session.T_target[:3, :3].copy()
    set_button(page, "right", "squeeze", 1.0)  # clutch: the gizmo follows while held
    wait_frames(page, 3)
    path = [(0.0, 0.0, -0.03), (0.02, 0.01, -0.05), (0.04, 0.03, -0.04), (0.03, -0.02, 0.0),
            (-0.02, -0.03, 0.02), (-0.04, 0.02, -0.02)]
    errs = []
    for d in path:
        set_controller(page, "right", c0 + np.array(d))
        wait_synced(page)
        expected = p0 + R_WORLD_ROOM @ np.array(d)
        errs.append(float(np.linalg.norm(session.T_target[:3, 3] - expected)))
        shown = np.array(page.evaluate("teleo.state.preview.target.position"))
        assert np.linalg.norm(shown - session.T_target[:3, 3]) < 1e-5  # the page shows it
    set_button(page, "right", "squeeze", 0.0)
    wait_frames(page, 3)
    set_controller(page, "right", c0 + np.array([0.05, 0.05, 0.05]))  # released: no follow
    wait_synced(page)
    unsubscribe()
    assert max(errs) < 1e-3, f"gizmo off the controller path by {max(errs) * 1000:.2f} mm"
    assert np.linalg.norm(session.T_target[:3, 3] - (p0 + R_WORLD_ROOM @ np.array(path[-1]))) \
        < 1e-3
    assert np.allclose(session.T_target[:3, :3], R0, atol=1e-4)  # pure translation
    assert session.target_ok
    assert ("target", "xr-1") in seen and ("preview", "xr-1") in seen  # viser sees them too
    q = session.q_preview
    assert np.linalg.norm(session.kin.fk(q)[:3, 3] - session.T_target[:3, 3]) < 3e-3


def test_buttons_gripper_waypoints_follow_mode(rig, page):
    _, session = rig
    session.clear_waypoints()
    before = session.gripper_closed
    press(page, "right", "trigger")
    page.wait_for_function(f"teleo.state.preview.gripper_closed === {str(not before).lower()}",
                           timeout=5000)
    assert session.gripper_closed is (not before)
    press(page, "right", "a-button")
    press(page, "right", "trigger")
    page.wait_for_function(f"teleo.state.preview.gripper_closed === {str(before).lower()}",
                           timeout=5000)
    press(page, "right", "a-button")
    page.wait_for_function("teleo.state.waypoints.length === 2", timeout=5000)
    wps = session.waypoints
    assert len(wps) == 2
    assert wps[0].gripper_closed is (not before) and wps[1].gripper_closed is before
    assert np.allclose(wps[1].T_world_tcp, session.T_target)
    mode = session.follow_mode
    press(page, "right", "b-button")
    page.wait_for_function(f"teleo.state.preview.follow_mode !== {mode!r}", timeout=5000)
    assert session.follow_mode != mode


def test_panel_in_view_at_the_default_head_pose(page):
    """Before anything moves the emulated head: all four corners of the in-XR panel project
    inside the left eye's view, and the panel faces the eye."""
    corners = page.evaluate("""() => {
        const m = teleo.panel.mesh, cam = teleo.renderer.xr.getCamera().cameras[0];
        m.updateMatrixWorld(true);
        const pos = m.geometry.attributes.position, out = [];
        for (let i = 0; i < pos.count; i++) {
          const v = m.position.clone().set(pos.getX(i), pos.getY(i), pos.getZ(i));
          out.push(v.applyMatrix4(m.matrixWorld).project(cam).toArray());
        }
        return out; }""")
    ndc = np.array(corners)
    assert ndc.shape[0] >= 4
    assert np.all(np.abs(ndc[:, :2]) < 0.95), ndc  # inside the view, not at its edge
    assert np.all(ndc[:, 2] < 1.0), ndc  # in front of the eye


def test_panel_search_shows_grasps_and_screenshot(rig, bridge, page, tmp_path):
    _, session = rig
    aim_left_at(page, "search")
    press(page, "left", "trigger")
    page.wait_for_function("teleo.state.grasps.items.length > 0", timeout=60_000)
    session.wait_idle(30.0)
    grasps = session.grasps
    assert grasps, session.status
    drawn = page.evaluate("teleo.markers.graspGroup.children.length")
    assert drawn == len(grasps) == len(page.evaluate("teleo.state.grasps.items"))
    pos = np.array(page.evaluate("teleo.markers.graspGroup.children[0].position.toArray()"))
    assert np.linalg.norm(pos - grasps[0].T_world_tcp[:3, 3]) < 1e-4
    # the live cloud arrives (the user camera over the twin)
    page.wait_for_function("teleo.stats.cloudFrames > 0", timeout=30_000)
    assert 0 < page.evaluate("teleo.stats.cloudPoints") <= 8000
    # the counters are live: the HUD says how many points are drawn
    n = page.evaluate("teleo.stats.cloudPoints")
    assert f"cloud {n} pts" in page.inner_text("#info")
    # look at the workspace from the side for the README picture (controllers in view)
    from webteleop.drawing import cloud_from_frame
    from webteleop.xr import messages

    pts, cols = cloud_from_frame(rig[0].user_camera.capture(), 30_000, np.random.default_rng(0))
    with bridge.paused_cloud():  # a full headset-sized cloud
        show_cloud(page, bridge, messages.cloud_frame(pts, cols), "teleo.stats.cloudPoints > 8000")
    page.evaluate("xrEmulator.lookFrom(xrDevice, [0.5, 1.3, -1.2], [0.0, 0.78, -0.75])")
    set_controller(page, "right", [0.22, 1.0, -1.0])
    set_controller(page, "left", [0.45, 1.05, -0.95])
    page.evaluate("xrDevice.controllers.left.quaternion.set(0, 0, 0, 1)")
    wait_frames(page, 5)
    shot = tmp_path / "webxr.png"  # the README's picture: scripts/screenshots_webteleop.py
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000


def test_panel_record_and_back(rig, page):
    _, session = rig
    n = len(session.waypoints)
    aim_left_at(page, "record_waypoint")
    press(page, "left", "trigger")
    page.wait_for_function(f"teleo.state.waypoints.length === {n + 1}", timeout=10_000)
    aim_left_at(page, "back")
    press(page, "left", "trigger")
    page.wait_for_function(f"teleo.state.waypoints.length === {n}", timeout=10_000)
    assert len(session.waypoints) == n


def test_desktop_page_without_xr_is_a_viewer(rig, bridge, page):
    _, session = rig
    holder = session.control.holder
    desk = page.context.browser.new_page(viewport={"width": 640, "height": 400})
    try:
        desk.goto(bridge.url)  # no emulator: a plain 3D page
        desk.wait_for_function("window.teleo && teleo.armLoaded && teleo.state.control",
                               timeout=30_000)
        assert not desk.evaluate("teleo.renderer.xr.isPresenting")
        assert desk.evaluate("teleo.state.control.you") is False  # the headset holds control
        assert session.control.holder == holder
        n = len(session.waypoints)
        desk.click("button[data-cmd=record_waypoint]")
        desk.wait_for_function("teleo.state.errors.some(e => e.includes('does not hold control'))",
                               timeout=10_000)
        assert len(session.waypoints) == n
        pts = np.random.default_rng(1).random((5000, 3)).astype(np.float32)
        from webteleop.xr import messages

        with bridge.paused_cloud():
            show_cloud(desk, bridge, messages.cloud_frame(pts, np.zeros((5000, 3), np.uint8)),
                       "teleo.stats.cloudPoints === 5000")
            first = np.array(desk.evaluate("Array.from(teleo.cloud.positions.array.slice(0, 3))"))
        assert np.allclose(first, pts[0], atol=1e-6)
    finally:
        desk.close()


def test_live_arm_from_the_headset_panel_and_stop_ends_it(rig, page):
    _, session = rig
    page.wait_for_function("teleo.state.control && teleo.state.control.you", timeout=30_000)
    page.evaluate("teleo.command('live')")
    page.wait_for_function("teleo.state.control.live === true", timeout=15_000)
    assert session.live and rig[0].arm.servo_running
    page.evaluate("teleo.command('stop')")
    page.wait_for_function("teleo.state.control.live === false", timeout=15_000)
    assert not session.live and not rig[0].arm.servo_running


def test_immersive_ar_session(page):
    page.evaluate("teleo.renderer.xr.getSession().end()")
    page.wait_for_function("!teleo.renderer.xr.isPresenting", timeout=10_000)
    page.click("#enter-ar")
    page.wait_for_function("teleo.renderer.xr.isPresenting && teleo.scene.background === null"
                           " && !teleo.floor.visible", timeout=15_000)
    assert page.evaluate("teleo.renderer.xr.getSession().environmentBlendMode") != "opaque"


def test_recentre_places_the_base_at_the_left_controller(page):
    page.wait_for_function("teleo.controllers.hands.left", timeout=10_000)
    page.evaluate("xrEmulator.lookFrom(xrDevice, [0.0, 1.6, 0.0], [-1.0, 1.6, -1.0])")
    set_controller(page, "left", [0.1, 0.8, -0.6])
    wait_frames(page, 3)
    press(page, "left", "x-button")
    grip = np.array(page.evaluate("teleo.controllers.gripMatrix('left').elements")).reshape(4, 4).T
    T_room_world = np.array(page.evaluate("teleo.T_room_world.elements")).reshape(4, 4).T
    assert np.allclose(T_room_world[:3, 3], grip[:3, 3], atol=1e-6)
    heading = np.array([-1.0, 0.0, -1.0]) / np.sqrt(2.0)
    assert np.allclose(T_room_world[:3, 0], heading, atol=1e-3)  # world x along the heading
    assert np.allclose(T_room_world[:3, 2], [0.0, 1.0, 0.0], atol=1e-9)  # world z = room up
    stored = page.evaluate("JSON.parse(localStorage.getItem('teleograsp.T_room_world'))")
    assert np.allclose(np.array(stored).reshape(4, 4).T, T_room_world)
