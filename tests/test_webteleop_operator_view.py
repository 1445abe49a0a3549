"""The operator's view in a real browser (Debian chromium) on the MuJoCo twin: the panel says
what Execute will run and what it did, keeps a history of actions with times and sources, shows
its controls' state (a viewer's disabled, the gizmo red out of reach, the preview gripper), masks
the token and says where it is, and makes demonstrations trustworthy. One app, one operator and
one viewer browser context for the whole module."""

from __future__ import annotations

import os
import re
import shutil
import socket
import time

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from robots.xarm6 import constants as C  # noqa: E402
from webteleop.app import AppConfig, TeleopApp  # noqa: E402
from webteleop.panel import GIZMO_OK, GIZMO_UNREACHABLE  # noqa: E402
from webteleop.session_actions import describe_grasp  # noqa: E402

VIEWPORT = {"width": 1400, "height": 900}
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
TOKEN = "tok-for-the-operator"
SLOW = 180_000  # ms: a starved headless browser on a busy machine


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(pred, timeout: float, what: str) -> None:
    t_end = time.time() + timeout
    while time.time() < t_end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    from webteleop.wiring import build_twin_rig, session_for

    demos = tmp_path_factory.mktemp("demos")
    rig = build_twin_rig(seed=1, num_objects=5, demos_dir=demos, realtime=False)
    session = session_for(rig, token=TOKEN)
    app = TeleopApp(session, rig.user_camera, rig.wrist_camera,
                    AppConfig(port=free_port(), cloud_hz=0.5, max_points=5_000))
    yield rig, session, app, demos
    session.stop()
    session.wait_idle(10.0)
    app.stop()
    rig.close()


@pytest.fixture(scope="module")
def browser():
    exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("Debian chromium not found (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def pages(world, browser):
    """(operator page, its panel, viewer page, its panel); the operator holds control."""
    _, session, app, _ = world
    op = browser.new_context(viewport=VIEWPORT).new_page()
    viewer = browser.new_context(viewport=VIEWPORT).new_page()
    for pg in (op, viewer):
        pg.set_default_timeout(SLOW)  # a starved headless browser on a busy machine
    op.goto(app.url)
    viewer.goto(app.url)
    wait_for(lambda: len(app.panels) == 2, 120, "both browsers to connect")
    for pg in (op, viewer):
        pg.get_by_role("button", name="Take control", exact=True).wait_for(timeout=SLOW)
    def panel_of(pg):  # each browser's own panel: its widgets' ids are on that page only
        for panel in app.panels.values():
            uuid = panel.take_btn._impl.uuid  # noqa: SLF001
            if pg.locator(f'[id="{uuid}"]').count():
                return panel
        raise AssertionError("a page without its panel")

    op_panel, viewer_panel = panel_of(op), panel_of(viewer)
    assert op_panel is not viewer_panel
    yield op, op_panel, viewer, viewer_panel
    for pg in (op, viewer):
        if not pg.is_closed():
            pg.context.close()


def field(page, widget):
    """The input of a panel widget (viser's label names the widget's id; its input has none)."""
    uuid = widget._impl.uuid  # noqa: SLF001
    return page.locator(f'div:has(> div > p > label[for="{uuid}"]) input').first


def click(page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click(timeout=SLOW)


def text_of(page, selector: str) -> str:
    return page.locator(selector).first.inner_text(timeout=SLOW)


pytestmark = pytest.mark.browser


def test_token_masked_and_where_it_is_then_operator_takes_control(world, pages):
    from playwright.sync_api import expect

    session = world[1]
    op, op_panel, _, _ = pages
    expect(op.get_by_text("printed in the operator's terminal").first).to_be_visible(timeout=SLOW)
    tok = field(op, op_panel.token)
    tok.fill(TOKEN)
    wait_for(lambda: op_panel.token.value == TOKEN, 60, "the token to reach the server")
    masked = tok.evaluate("e => getComputedStyle(e).webkitTextSecurity")
    assert masked == "disc"
    click(op, "Submit token")
    wait_for(lambda: session.control.is_authenticated(op_panel.me), 60, "the token check")
    click(op, "Take control")
    wait_for(lambda: session.control.holder == op_panel.me, 60, "the operator to get control")
    # the operator's log (at the top of the panel) says who did what, with a time
    expect(op.locator(".teleo-log")).to_contain_text(f"{op_panel.me} client {op_panel.me} has "
                                                     "control", timeout=SLOW)
    line = op.locator(".teleo-log-line").first.inner_text()
    assert re.match(r"\d\d:\d\d:\d\d ", line), line


def test_viewer_controls_disabled_with_take_control_hint(world, pages):
    from playwright.sync_api import expect

    _, session, _, _ = world
    op, _, viewer, viewer_panel = pages
    expect(viewer.get_by_text("press Take control").first).to_be_visible(timeout=SLOW)
    for name in ("Execute", "Search", "Initialize", "Record waypoint", "Clear waypoints",
                 "Save demonstration"):
        expect(viewer.get_by_role("button", name=name, exact=True)).to_be_disabled(timeout=SLOW)
    expect(viewer.get_by_role("button", name="Stop", exact=True)).to_be_enabled()
    expect(op.get_by_role("button", name="Execute", exact=True)).to_be_enabled(timeout=SLOW)
    # a viewer's refusal is answered on the viewer's page, never the operator's
    viewer_panel.handle.execute()
    expect(viewer.locator(".teleo-log")).to_contain_text("Execute refused", timeout=SLOW)
    op_panel = pages[1]
    assert "Execute refused" in viewer_panel.log_html.content
    assert "Execute refused" not in op_panel.log_html.content
    assert "Execute refused" not in op.locator(".teleo-log").inner_text()
    assert session.busy is None


def test_execute_says_what_it_will_run_and_what_it_did(world, pages):
    from playwright.sync_api import expect

    rig, session, app, _ = world
    op, op_panel, viewer, _ = pages
    click(op, "Initialize")
    wait_for(lambda: session.busy is None and "at the detection pose" in session.status, 120,
             "Initialize")
    click(op, "Search")
    wait_for(lambda: session.busy is None and session.detections, 120, "Search")
    ranked = [g for g in session.grasps if g.object_id == session.selected]
    assert ranked, session.status
    want = f"Execute: {describe_grasp(ranked[0])}"
    expect(op.get_by_text(want).first).to_be_visible(timeout=SLOW)
    expect(viewer.get_by_text(want).first).to_be_visible(timeout=SLOW)  # everybody sees it
    # proposals coloured by rule; the one Execute runs opaque; each object's index at it
    for node, g in zip(app.grasp_nodes, session.grasps, strict=True):
        r, gg, b = node.color
        from webteleop.drawing import grasp_colour

        assert (r, gg, b) == grasp_colour(g.provenance)
        assert (node.opacity == 1.0) is (g is ranked[0])
    assert len(app.object_labels) == len(session.detections)
    assert any(lb.text.strip("[]").split(":")[0] == str(session.selected)
               and lb.text.startswith("[") for lb in app.object_labels)
    for i, d in enumerate(session.detections):  # objects with no grasp say why
        if not session.grasps_for(i):
            assert any(f"{i}: no grasp (" in o for o in op_panel.object.options)
    assert "at Search" in op_panel.image.label

    # with waypoints, Execute runs them, and the panel says so; Clear brings the grasp back
    click(op, "Record waypoint")
    click(op, "Record waypoint")
    expect(op.get_by_text("Execute: your 2 waypoints").first).to_be_visible(timeout=SLOW)
    click(op, "Clear waypoints")
    expect(op.get_by_text(want).first).to_be_visible(timeout=SLOW)
    assert session.waypoints == []

    image_before = np.asarray(op_panel.image.image).copy()
    click(op, "Execute")
    wait_for(lambda: session.last_pick[0] is not None and session.busy is None, 300, "Execute")
    result, what = session.last_pick
    assert what == describe_grasp(ranked[0])
    expect(op.get_by_text(f"Last Execute: {what}: {result.describe()}").first).to_be_visible(
        timeout=SLOW)
    wait_for(lambda: "after Execute" in op_panel.image.label, 60, "a fresh wrist image")
    assert not np.array_equal(np.asarray(op_panel.image.image), image_before)
    q_arm = rig.arm.get_state().q
    np.testing.assert_allclose(session.q_preview, q_arm, atol=1e-6)  # preview = the arm now
    np.testing.assert_allclose(op_panel.gizmo.position, session.T_target[:3, 3], atol=1e-5)
    assert re.search(r"(held|slipped|missed)", result.describe())


def test_gripper_toggle_shows_on_the_preview(world, pages):
    from playwright.sync_api import expect

    _, session, app, _ = world
    op = pages[0]
    was = session.gripper_closed
    field(op, pages[1].gripper).click(timeout=SLOW)
    wait_for(lambda: session.gripper_closed is (not was), 60, "the gripper toggle")
    want = C.GRIPPER_DRIVE_CLOSED if not was else C.GRIPPER_DRIVE_OPEN
    wait_for(lambda: app.preview_drive == want, 30, "the preview gripper to follow")
    expect(op.locator(".teleo-log")).to_contain_text(
        f"gripper {'open' if was else 'closed'}", timeout=SLOW)
    field(op, pages[1].gripper).click(timeout=SLOW)
    wait_for(lambda: session.gripper_closed is was, 60, "the gripper toggle back")


def test_gizmo_red_out_of_reach_and_clamping_stated(world, pages):
    from playwright.sync_api import expect

    _, session, app, _ = world
    op, op_panel, _, _ = pages
    T0 = session.T_target
    wxyz = op_panel.gizmo.wxyz
    app.gizmo_moved(op_panel.client.client_id, np.array([0.3, 0.0, 0.3]), wxyz)
    assert session.target_ok
    assert op_panel.gizmo_mesh.color == GIZMO_OK
    app.gizmo_moved(op_panel.client.client_id, np.array([0.55, 0.72, 0.6]), wxyz)
    assert not session.target_ok
    assert op_panel.gizmo_mesh.color == GIZMO_UNREACHABLE
    expect(op.get_by_text("Target: unreachable").first).to_be_visible(timeout=SLOW)
    app.gizmo_moved(op_panel.client.client_id, np.array([0.35, 0.0, C.TABLE_Z - 0.2]), wxyz)
    assert "below the table limit" in session.target_note
    expect(op.get_by_text("below the table limit").first).to_be_visible(timeout=SLOW)
    app.gizmo_moved(op_panel.client.client_id, T0[:3, 3], wxyz)


def test_demonstrations_persist_rules_unicode_duplicates_confirmed_delete(world, pages):
    from playwright.sync_api import expect

    _, session, _, demos = world
    op, op_panel, _, _ = pages
    expect(op.get_by_text("Demonstrations are saved to").first).to_be_visible(timeout=SLOW)
    assert str(demos.resolve()) in op_panel.persist_md.content
    expect(op.get_by_text("letters (any language)").first).to_be_visible(timeout=SLOW)
    session.wait_idle(60)
    click(op, "Search")  # a fresh picture: Execute moved things
    wait_for(lambda: session.busy is None and session.detections, 120, "Search")
    label = "Tasse für Kaffee"
    for _ in range(2):
        click(op, "Record waypoint")
        wait_for(lambda: session.waypoints, 60, "a waypoint")
        field(op, op_panel.label).fill(label)
        wait_for(lambda: op_panel.label.value == label, 60, "the label to reach the server")
        n = len(session.demo_entries())
        click(op, "Save demonstration")
        wait_for(lambda: len(session.demo_entries()) == n + 1, 120, "the save")
        wait_for(lambda: session.waypoints == [], 30, "Save to end the recording")
    expect(op.get_by_text("Already saved with this label").first).to_be_visible(timeout=SLOW)
    entries = session.demo_entries()
    assert [e.label for e in entries[-2:]] == [label, label]
    names = {p.name for p in (demos / "demos").iterdir()} if (demos / "demos").is_dir() else set()
    assert all(re.fullmatch(r"[A-Za-z0-9_.-]+", n) for n in names), names  # file names safe

    # a 10,000-character label is refused and never echoed whole
    click(op, "Record waypoint")
    huge = "x" * 10_000
    field(op, op_panel.label).fill(huge)
    wait_for(lambda: op_panel.label.value == huge, 60, "the long label")
    click(op, "Save demonstration")
    expect(op.locator(".teleo-log")).to_contain_text("more characters", timeout=SLOW)
    assert len(op.locator(".teleo-log").inner_text()) < 9_000
    click(op, "Clear waypoints")

    # Delete asks first; Cancel keeps it, Yes deletes it
    n = len(session.demo_entries())
    click(op, "Delete demonstration")
    click(op, "Cancel")
    assert len(session.demo_entries()) == n
    click(op, "Delete demonstration")
    click(op, "Yes, delete")
    wait_for(lambda: len(session.demo_entries()) == n - 1, 60, "the confirmed delete")


def test_reloaded_page_states_what_happened(world, browser, pages):
    from playwright.sync_api import expect

    _, session, app, _ = world
    op, op_panel, _, _ = pages
    assert session.control.holder == op_panel.me
    op.context.close()
    wait_for(lambda: session.control.holder is None, 60, "control to be released")
    again = browser.new_context(viewport=VIEWPORT).new_page()
    try:
        again.goto(app.url)
        expect(again.get_by_text("Before you connected").first).to_be_visible(timeout=SLOW)
        expect(again.get_by_text(f"client {op_panel.me} disconnected; control released")
               .first).to_be_visible(timeout=SLOW)
    finally:
        again.context.close()
