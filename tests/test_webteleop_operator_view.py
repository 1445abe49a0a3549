"""The operator's view in a real browser (Debian chromium) on the MuJoCo twin: the panel says
what Execute will run and what it did, keeps a history of actions with times and sources, shows
its controls' state (a viewer's disabled, the gizmo red out of reach, the preview gripper), masks
the token and says where it is, and makes demonstrations trustworthy.

One app, one browser, one operator and one viewer page for the whole module; Initialize and
Search run once (the ``searched`` fixture). Clicks are DOM clicks once the page shows the button
enabled (a mouse click waits for a rendered frame of the software-GL 3D view each time), and
every wait is on a condition. The pages draw without the environment map and shadows, and the
live cloud is paused (see the ``world`` fixture): 70 s for the module on a loaded 2-core machine,
against about 800 s with a mouse click per step and full lighting."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from robots.xarm6 import constants as C  # noqa: E402
from tests.helpers import free_port, open_twin_app, wait_for  # noqa: E402
from webteleop.app import AppConfig  # noqa: E402
from webteleop.drawing import grasp_colour  # noqa: E402
from webteleop.panel import GIZMO_OK, GIZMO_UNREACHABLE  # noqa: E402
from webteleop.session_actions import describe_grasp  # noqa: E402

VIEWPORT = {"width": 1000, "height": 700}
TOKEN = "tok-for-the-operator"
SLOW = 120_000  # ms: a starved headless browser on a busy machine
pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    demos = tmp_path_factory.mktemp("demos")
    with open_twin_app(AppConfig(port=free_port(), cloud_hz=0.2, max_points=2_000), token=TOKEN,
                  seed=1, num_objects=5, demos_dir=demos, realtime=False) as (rig, session, app):
        # Software WebGL in the headless pages: the environment map and the shadow maps make
        # each frame cost about half a second of CPU whatever the page's size, time the server
        # and the tests need (nothing here looks at the lighting; the view's content is checked
        # on the server's scene nodes). The live cloud is paused for the same reason.
        app.server.scene.configure_environment_map(None)
        app.server.scene.configure_default_lights(cast_shadow=False)
        app.cloud_paused = True
        yield rig, session, app, demos


@pytest.fixture(scope="module")
def browser(chromium):
    """The module's chromium (tests/conftest.py), Playwright's expectations given ``SLOW``."""
    from playwright.sync_api import expect

    expect.set_options(timeout=SLOW)
    return chromium


def new_page(browser):
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.set_default_timeout(SLOW)
    return page


def panel_of(app, page):
    """A page's own panel: its widgets' ids are on that page only."""
    for panel in list(app.panels.values()):
        if page.locator(f'[id="{panel.take_btn._impl.uuid}"]').count():  # noqa: SLF001
            return panel
    return None


@pytest.fixture(scope="module")
def pages(world, browser):
    """(operator page, its panel, viewer page, its panel); nobody holds control yet."""
    _, _, app, _ = world
    op, viewer = new_page(browser), new_page(browser)
    op.goto(app.url)
    viewer.goto(app.url)  # both load at once (the first load is the slow part)
    for pg in (op, viewer):
        pg.get_by_role("button", name="Take control", exact=True).wait_for()
    wait_for(lambda: panel_of(app, op) is not None and panel_of(app, viewer) is not None, 60,
             "each page's panel")
    op_panel, viewer_panel = panel_of(app, op), panel_of(app, viewer)
    assert op_panel is not viewer_panel
    yield op, op_panel, viewer, viewer_panel
    for pg in (op, viewer):
        if not pg.is_closed():
            pg.context.close()


def hold_control(session, panel) -> None:
    """``panel`` holds control (what its token and Take control clicks send, when the test
    that clicks them did not run first)."""
    if session.control.holder != panel.me:
        assert panel.handle.authenticate(TOKEN)
        assert panel.handle.take_control(), session.status


@pytest.fixture()
def operator(world, pages):
    """The operator page holds control (:func:`hold_control`)."""
    session = world[1]
    op, op_panel, _, _ = pages
    hold_control(session, op_panel)
    enabled(op, "Execute")
    return pages


@pytest.fixture(scope="module")
def searched(world, pages):
    """Initialize and Search once, from the operator's page."""
    session = world[1]
    op, op_panel, _, _ = pages
    hold_control(session, op_panel)
    click(op, "Initialize")
    wait_for(lambda: session.busy is None and "at the detection pose" in session.status, 120,
             "Initialize")
    click(op, "Search")
    wait_for(lambda: session.busy is None and bool(session.detections), 120, "Search")
    assert session.grasps, session.status
    return session


def field(page, widget):
    """The input of a panel widget (viser's label names the widget's id; its input has none)."""
    uuid = widget._impl.uuid  # noqa: SLF001
    return page.locator(f'div:has(> div > p > label[for="{uuid}"]) input').first


def enabled(page, name: str):
    from playwright.sync_api import expect

    button = page.get_by_role("button", name=name, exact=True)
    expect(button).to_be_enabled(timeout=SLOW)
    return button


def click(page, name: str) -> None:
    """A DOM click on a button once the page shows it enabled."""
    enabled(page, name).dispatch_event("click")


def logged(page, text: str) -> None:
    """The page's activity log shows ``text``."""
    from playwright.sync_api import expect

    expect(page.locator(".teleo-log")).to_contain_text(text, timeout=SLOW)


def test_token_masked_and_where_it_is_then_operator_takes_control(world, pages):
    from playwright.sync_api import expect

    session = world[1]
    op, op_panel, _, _ = pages
    expect(op.get_by_text("printed in the operator's terminal").first).to_be_visible()
    tok = field(op, op_panel.token)
    tok.fill(TOKEN)
    wait_for(lambda: op_panel.token.value == TOKEN, 60, "the token to reach the server")
    assert tok.evaluate("e => getComputedStyle(e).webkitTextSecurity") == "disc"
    click(op, "Submit token")
    wait_for(lambda: session.control.is_authenticated(op_panel.me), 60, "the token check")
    click(op, "Take control")
    wait_for(lambda: session.control.holder == op_panel.me, 60, "the operator to get control")
    enabled(op, "Execute")  # the new operator's controls come alive
    # the operator's log (at the top of the panel) says who did what, with a time
    logged(op, f"{op_panel.me} client {op_panel.me} has control")
    line = op.locator(".teleo-log-line").first.inner_text()
    assert re.match(r"\d\d:\d\d:\d\d ", line), line


def test_viewer_controls_disabled_with_take_control_hint(world, operator):
    from playwright.sync_api import expect

    session = world[1]
    op, op_panel, viewer, viewer_panel = operator
    expect(viewer.get_by_text("press Take control").first).to_be_visible()
    for name in ("Execute", "Search", "Initialize", "Record waypoint", "Clear waypoints",
                 "Save demonstration"):
        expect(viewer.get_by_role("button", name=name, exact=True)).to_be_disabled()
    expect(viewer.get_by_role("button", name="Stop", exact=True)).to_be_enabled()
    # a viewer's refusal (what its click would send) is answered on the viewer's page only,
    # with its source in the log line
    viewer_panel.handle.execute()
    logged(viewer, f"{viewer_panel.me} Execute refused")
    refusal = [ln for ln in session.log_lines(20) if "Execute refused" in ln.message][-1]
    assert refusal.source == viewer_panel.me and refusal.private
    assert "Execute refused" in viewer_panel.log_html.content
    assert "Execute refused" in viewer_panel.status_md.content
    assert "Execute refused" not in op_panel.log_html.content
    assert "Execute refused" not in op_panel.status_md.content
    assert "Execute refused" not in op.locator(".teleo-log").inner_text()
    assert session.busy is None and session.control.holder == op_panel.me


def test_panel_says_what_execute_will_run(world, operator, searched):
    from playwright.sync_api import expect

    _, session, app, _ = world
    op, op_panel, viewer, _ = operator
    ranked = [g for g in session.grasps if g.object_id == session.selected]
    assert ranked, session.status
    want = f"Execute: {describe_grasp(ranked[0])}"
    expect(op.get_by_text(want).first).to_be_visible()
    expect(viewer.get_by_text(want).first).to_be_visible()  # everybody sees it
    # proposals coloured by rule; the one Execute runs opaque; each object's index at it
    assert len(app.grasp_nodes) == len(session.grasps)
    for node, g in zip(app.grasp_nodes, session.grasps, strict=True):
        assert tuple(node.color) == grasp_colour(g.provenance)
        assert (node.opacity == 1.0) is (g is ranked[0])
    assert len(app.object_labels) == len(session.detections)
    assert any(lb.text.startswith(f"[{session.selected}") for lb in app.object_labels)
    for i in range(len(session.detections)):  # objects with no grasp say why
        if not session.grasps_for(i):
            assert any(o.startswith(f"{i}: no grasp (") for o in op_panel.object.options)
    assert "at Search" in op_panel.image.label

    # with waypoints, Execute runs them, and the panel says so; Clear brings the grasp back
    for n in (1, 2):
        click(op, "Record waypoint")
        wait_for(lambda n=n: len(session.waypoints) == n, 60, f"waypoint {n}")
    expect(op.get_by_text("Execute: your 2 waypoints").first).to_be_visible()
    click(op, "Clear waypoints")
    expect(op.get_by_text(want).first).to_be_visible()
    assert session.waypoints == []


def test_demonstrations_persist_rules_unicode_duplicates_confirmed_delete(world, operator,
                                                                          searched):
    from playwright.sync_api import expect

    _, session, _, demos = world
    op, op_panel, _, _ = operator
    expect(op.get_by_text("Demonstrations are saved to").first).to_be_visible()
    assert str(demos.resolve()) in op_panel.persist_md.content
    expect(op.get_by_text("letters (any language)").first).to_be_visible()
    label = "Tasse für Kaffee"
    field(op, op_panel.label).fill(label)
    wait_for(lambda: op_panel.label.value == label, 60, "the label to reach the server")
    for _ in range(2):
        click(op, "Record waypoint")
        wait_for(lambda: session.waypoints, 60, "a waypoint")
        n = len(session.demo_entries())
        click(op, "Save demonstration")
        wait_for(lambda n=n: len(session.demo_entries()) == n + 1, 60, "the save")
        wait_for(lambda: session.waypoints == [], 30, "Save to end the recording")
    expect(op.get_by_text("Already saved with this label").first).to_be_visible()
    entries = session.demo_entries()
    assert [e.label for e in entries[-2:]] == [label, label]
    files = [p.name for p in demos.rglob("*") if p.is_file()]
    assert files and all(re.fullmatch(r"[A-Za-z0-9_.+-]+", n) for n in files), files

    # a 10,000-character label is refused and never echoed whole
    click(op, "Record waypoint")
    wait_for(lambda: session.waypoints, 60, "a waypoint")
    huge = "x" * 10_000
    field(op, op_panel.label).fill(huge)
    wait_for(lambda: op_panel.label.value == huge, 60, "the long label")
    click(op, "Save demonstration")
    logged(op, "more characters")
    assert len(op.locator(".teleo-log").inner_text()) < 9_000
    click(op, "Clear waypoints")
    wait_for(lambda: session.waypoints == [], 30, "Clear waypoints")

    # Delete asks first; Cancel keeps it, Yes deletes it
    n = len(session.demo_entries())
    click(op, "Delete demonstration")
    click(op, "Cancel")
    expect(op.get_by_role("button", name="Cancel", exact=True)).to_have_count(0)
    assert len(session.demo_entries()) == n
    click(op, "Delete demonstration")
    click(op, "Yes, delete")
    wait_for(lambda: len(session.demo_entries()) == n - 1, 60, "the confirmed delete")


def test_execute_result_and_fresh_views(world, operator, searched):
    from playwright.sync_api import expect

    rig, session, app, _ = world
    op, op_panel, _, _ = operator
    wps, grasp = session._execute_choice()  # noqa: SLF001 - what the panel announces
    assert not wps and grasp is not None
    expect(op.get_by_text(f"Execute: {describe_grasp(grasp)}").first).to_be_visible()
    image_before = np.asarray(op_panel.image.image).copy()
    click(op, "Execute")
    wait_for(lambda: session.last_pick[0] is not None and session.busy is None, 120, "Execute")
    result, what = session.last_pick
    assert what == describe_grasp(grasp)
    line = session.last_execute
    assert line.startswith(f"{what}: {result.describe()}")  # the pick's own words
    assert ("lifted" in line) is ("lift" in result.stages)
    expect(op.get_by_text(f"Last Execute: {what}: {result.describe()}").first).to_be_visible()
    wait_for(lambda: "after Execute" in op_panel.image.label, 60, "a fresh wrist image")
    assert not np.array_equal(np.asarray(op_panel.image.image), image_before)
    np.testing.assert_allclose(session.q_preview, rig.arm.get_state().q, atol=1e-6)
    np.testing.assert_allclose(op_panel.gizmo.position, session.T_target[:3, 3], atol=1e-5)
    assert all(n.opacity <= 0.5 for n in app.grasp_nodes)  # drawn stale until a new Search


def test_gripper_toggle_shows_on_the_preview(world, operator):
    _, session, app, _ = world
    op, op_panel, _, _ = operator
    was = session.gripper_closed
    box = field(op, op_panel.gripper)
    box.dispatch_event("click")
    wait_for(lambda: session.gripper_closed is (not was), 60, "the gripper toggle")
    want = C.GRIPPER_DRIVE_CLOSED if not was else C.GRIPPER_DRIVE_OPEN
    wait_for(lambda: app.preview_drive == want, 30, "the preview gripper to follow")
    logged(op, f"gripper {'open' if was else 'closed'}")
    box.dispatch_event("click")
    wait_for(lambda: session.gripper_closed is was, 60, "the gripper toggle back")


def test_gizmo_red_out_of_reach_and_clamping_stated(world, operator):
    from playwright.sync_api import expect

    _, session, app, _ = world
    op, op_panel, _, _ = operator
    T0 = session.T_target
    wxyz = op_panel.gizmo.wxyz
    vid = op_panel.client.client_id
    app.gizmo_moved(vid, np.array([0.3, 0.0, 0.3]), wxyz)  # where a drag message enters
    assert session.target_ok and op_panel.gizmo_mesh.color == GIZMO_OK
    app.gizmo_moved(vid, np.array([0.55, 0.72, 0.6]), wxyz)
    assert not session.target_ok and op_panel.gizmo_mesh.color == GIZMO_UNREACHABLE
    expect(op.get_by_text("Target: unreachable").first).to_be_visible()
    app.gizmo_moved(vid, np.array([0.35, 0.0, C.TABLE_Z - 0.2]), wxyz)
    assert "below the table limit" in session.target_note
    expect(op.get_by_text("below the table limit").first).to_be_visible()
    app.gizmo_moved(vid, T0[:3, 3], wxyz)
    assert op_panel.gizmo_mesh.color == GIZMO_OK


def test_reloaded_page_states_what_happened(world, browser, operator):
    from playwright.sync_api import expect

    _, session, app, _ = world
    op, op_panel, _, _ = operator
    op.context.close()
    wait_for(lambda: session.control.holder is None, 60, "control to be released")
    again = new_page(browser)
    try:
        again.goto(app.url)
        expect(again.get_by_text("Before you connected").first).to_be_visible()
        expect(again.get_by_text(f"client {op_panel.me} disconnected; control released")
               .first).to_be_visible()
    finally:
        again.context.close()
