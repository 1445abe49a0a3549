"""The viser app: in a real browser on the twin, start-stop, side-by-side servers, garbage."""

from __future__ import annotations

import asyncio
import os
import socket
import urllib.request

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from robots.xarm6 import constants as C  # noqa: E402
from robots.xarm6.kinematics import XArm6Kinematics  # noqa: E402
from tests.helpers import free_port, open_twin_app, wait_for  # noqa: E402
from tests.test_webteleop_support import InstantArm  # noqa: E402
from webteleop.app import AppConfig, TeleopApp  # noqa: E402
from webteleop.session import TeleopSession  # noqa: E402

VIEWPORT = {"width": 960, "height": 640}


def port_is_free(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def light_app() -> TeleopApp:
    kin = XArm6Kinematics()
    session = TeleopSession(InstantArm(XArm6Kinematics()), kin)
    return TeleopApp(session, config=AppConfig(port=free_port()))


def test_start_stop_frees_port_and_two_instances_side_by_side():
    a, b = light_app(), light_app()
    try:
        assert a.port != b.port
        for app in (a, b):
            with urllib.request.urlopen(app.url, timeout=10) as r:
                assert r.status == 200
        port_a = a.port
        a.stop()
        wait_for(lambda: port_is_free(port_a), 10.0, "the stopped server's port to be free")
        with urllib.request.urlopen(b.url, timeout=10) as r:  # the other keeps serving
            assert r.status == 200
    finally:
        b.stop()
    wait_for(lambda: port_is_free(b.port), 10.0, "the second port to be free")


def test_survives_garbage_on_the_websocket():
    import websockets

    app = light_app()
    try:
        async def junk() -> None:
            uri = f"ws://127.0.0.1:{app.port}"
            for payload in (b"\x00\xff garbage", "not msgpack", b"\x93\x01\x02"):
                try:
                    async with websockets.connect(uri, open_timeout=5) as ws:
                        await ws.send(payload)
                        await asyncio.sleep(0.2)
                except Exception:  # the server may drop us: that is fine
                    pass

        asyncio.run(junk())
        with urllib.request.urlopen(app.url, timeout=10) as r:
            assert r.status == 200
    finally:
        app.stop()


@pytest.fixture(scope="module")
def twin_app():
    with open_twin_app(AppConfig(port=free_port(), cloud_hz=1.0, max_points=10_000), seed=1,
                     num_objects=5) as rig_session_app:
        yield rig_session_app


def logged(session, text: str) -> bool:
    """Whether the session's log says ``text`` (the status line may have moved on)."""
    return any(text in ln.message for ln in session.log_lines(200))


def click(page, name: str) -> None:
    """Click a panel button once the page shows it enabled (a viewer's buttons are disabled,
    and the page learns it took control a moment after the server decided it)."""
    from playwright.sync_api import expect

    # A DOM click on the button, not a mouse click: Playwright's mouse click first waits for
    # the element to be visible, stable and hit by a pointer, which takes a rendered frame of
    # the software-GL 3D view each time (20-30 s on a loaded 2-core machine).
    button = page.get_by_role("button", name=name, exact=True)
    expect(button).to_be_enabled(timeout=120_000)
    button.dispatch_event("click", timeout=120_000)


@pytest.mark.browser
def test_browser_initialize_search_and_viewer_refused(twin_app, chromium):
    rig, session, app = twin_app
    op = chromium.new_context(viewport=VIEWPORT).new_page()
    viewer = chromium.new_context(viewport=VIEWPORT).new_page()
    op.goto(app.url)
    viewer.goto(app.url)  # both load at once (the page's first load is the slow part)
    click(op, "Take control")
    wait_for(lambda: session.control.holder is not None, 20, "the operator to get control")
    operator_id = session.control.holder

    click(op, "Initialize")
    wait_for(lambda: logged(session, "at the detection pose") and session.busy is None, 90,
             "Initialize to finish")
    T_cam = C.T_world_camera_from_tcp(rig.arm.get_state().T_world_tcp)
    assert abs(T_cam[2, 3] - (C.TABLE_Z + C.DETECTION_HEIGHT)) < 0.01
    assert T_cam[:3, 2] @ np.array([0.0, 0.0, -1.0]) > np.cos(np.deg2rad(3.0))
    assert app.cloud_updates > 0  # the live cloud reached the scene

    click(op, "Search")
    wait_for(lambda: session.busy is None and (logged(session, "grasp(s) proposed")
                                               or logged(session, "nothing detected")), 90,
             "Search to finish")
    assert session.grasps, [ln.message for ln in session.log_lines(5)]
    names = {n.name for n in app.grasp_nodes}
    assert len(names) == len(session.grasps)
    assert all(app.server.scene._handle_from_node_name.get(n) is not None  # noqa: SLF001
               for n in names)

    wait_for(lambda: len(app.panels) == 2, 60, "the second browser to connect")
    q_before = rig.arm.get_state().q.copy()
    exec_btn = viewer.get_by_role("button", name="Execute", exact=True)
    exec_btn.wait_for(timeout=120_000)
    assert exec_btn.is_disabled()  # a viewer's controls are visibly disabled
    viewer_panel = next(p for p in app.panels.values() if p.me != operator_id)
    viewer_panel.handle.execute()  # what a click would send is refused all the same
    wait_for(lambda: logged(session, "Execute refused"), 120, "the viewer to be refused")
    assert session.busy is None  # refused before anything was queued
    np.testing.assert_allclose(rig.arm.get_state().q, q_before, atol=1e-3)
    assert session.control.holder == operator_id

    # Dropping the operator's connection releases control; a reconnect gets the view back.
    op.context.close()
    wait_for(lambda: session.control.holder is None, 20, "control to be released")
    again = chromium.new_context(viewport=VIEWPORT).new_page()
    again.goto(app.url)
    wait_for(lambda: len(app.panels) == 2, 60, "the reconnect")
    panel = max(app.panels.values(), key=lambda p: p.client.client_id)
    np.testing.assert_allclose(panel.gizmo.position, session.T_target[:3, 3], atol=1e-6)
    again.context.close()
    viewer.context.close()


def _listening() -> socket.socket:
    """A loopback socket holding a free port, as another program would."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    return s


def test_cli_serves_the_twin_on_the_next_free_ports_and_frees_them_on_stop(capsys):
    import re
    import threading

    from webteleop.cli import WebteleopConfig, run

    with _listening() as app_taken, _listening() as xr_taken:
        asked_app, asked_xr = app_taken.getsockname()[1], xr_taken.getsockname()[1]
        stop = threading.Event()
        cfg = WebteleopConfig(port=asked_app, xr_port=asked_xr, num_objects=2, realtime=False)
        t = threading.Thread(target=run, args=(cfg, stop))
        t.start()
        out = ""
        try:
            def banner_printed() -> bool:
                nonlocal out
                out += capsys.readouterr().out
                return "headset" in out

            wait_for(banner_printed, 90, "the CLI's banner")
            app_url = re.search(r"open (http://\S+)", out).group(1)
            xr_url = re.search(r"headset \(WebXR\) page (http://\S+)", out).group(1)
            for url in (app_url, xr_url):
                with urllib.request.urlopen(url, timeout=10) as r:
                    assert r.status == 200, url
        finally:
            stop.set()
            t.join(30)
        assert not t.is_alive()
    ports = [int(re.search(r":(\d+)", u.split("//")[1]).group(1)) for u in (app_url, xr_url)]
    assert ports[0] != asked_app and ports[1] != asked_xr
    assert f"(port {asked_app} is taken)" in out and f"(port {asked_xr} is taken)" in out
    assert len([ln for ln in out.splitlines() if "http" in ln]) == 2  # one line per address
    for port in ports:
        wait_for(lambda port=port: port_is_free(port), 10, f"port {port} to be free")


def test_cli_serves_the_headset_page_only_when_asked():
    import tyro

    from webteleop.cli import WebteleopConfig, banner, wants_xr

    def parse(*args: str) -> WebteleopConfig:
        return tyro.cli(WebteleopConfig, args=list(args))

    assert not wants_xr(parse())
    assert wants_xr(parse("--xr")) and wants_xr(parse("--xr-port", "9000"))
    assert wants_xr(parse("--xr-self-signed"))
    assert banner("http://localhost:8080", (8080, 8080)) == ["open http://localhost:8080"]
    assert banner("http://localhost:8081", (8080, 8081), "http://localhost:8443/xr/",
                  (8443, 8443)) == ["open http://localhost:8081  (port 8080 is taken)",
                                    "headset (WebXR) page http://localhost:8443/xr/"]
