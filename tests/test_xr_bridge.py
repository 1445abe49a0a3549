"""The WebXR bridge over a real TeleopSession (mink IK), scripted with plain websocket clients:
control rules, schema rejection that keeps serving, the shared session seen from both UIs,
dropped connections, the page's files, HTTPS with a self-signed certificate."""

from __future__ import annotations

import json
import os
import shutil
import ssl
import time
import urllib.error
import urllib.request
from typing import Any, Callable

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from websockets.exceptions import ConnectionClosed  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from robots.xarm6.kinematics import XArm6Kinematics  # noqa: E402
from teleograsp.core.errors import InvalidInputError, ServiceUnavailableError  # noqa: E402
from teleograsp.core.transforms import R_to_quat_wxyz  # noqa: E402
from tests.test_webteleop_support import InstantArm  # noqa: E402
from webteleop.client import ClientHandle  # noqa: E402
from webteleop.session import SessionConfig, TeleopSession  # noqa: E402
from webteleop.xr import protocol, start_bridge  # noqa: E402


@pytest.fixture(scope="module")
def kin() -> XArm6Kinematics:
    return XArm6Kinematics()


def make_session(kin, token: str | None = None, **cfg) -> tuple[TeleopSession, InstantArm]:
    arm = InstantArm(XArm6Kinematics(), step_delay=cfg.pop("step_delay", 0.0))
    return TeleopSession(arm, kin, token=token,
                         config=SessionConfig(simulate_rate_hz=cfg.pop("rate", 0.0))), arm


_PAGE_COOKIES: dict[str, str] = {}


class Client:
    """A scripted page: sends JSON, collects every JSON message it receives. It presents the
    cookie the bridge's page carries (``page=False``: a script that never loaded the page)."""

    def __init__(self, url: str, page: bool = True, **kw: Any) -> None:
        if page and url in _PAGE_COOKIES:
            kw.setdefault("additional_headers", {"Cookie": _PAGE_COOKIES[url]})
        self.ws = connect(url, **kw)
        self.seen: list[dict[str, Any]] = []

    def send(self, msg: dict[str, Any] | str) -> None:
        self.ws.send(msg if isinstance(msg, str) else json.dumps(msg))

    def wait(self, pred: Callable[[dict[str, Any]], bool], timeout: float = 10.0
             ) -> dict[str, Any]:
        for m in self.seen:
            if pred(m):
                return m
        t_end = time.time() + timeout
        while time.time() < t_end:
            raw = self.ws.recv(timeout=max(t_end - time.time(), 0.01))
            if isinstance(raw, bytes):
                continue
            m = json.loads(raw)
            self.seen.append(m)
            if pred(m):
                return m
        raise AssertionError(f"no matching message in {timeout} s; got {self.seen[-5:]}")

    def fresh(self) -> Client:
        self.seen.clear()
        return self

    def close(self) -> None:
        self.ws.close()


def ws_url(bridge) -> str:
    url = f"ws://127.0.0.1:{bridge.port}/xr/ws"
    _PAGE_COOKIES[url] = bridge.page_cookie()
    return url


def pose_msg(seq: int, T: np.ndarray) -> dict[str, Any]:
    return {"type": "pose", "seq": seq, "position": T[:3, 3].tolist(),
            "wxyz": R_to_quat_wxyz(T[:3, :3]).tolist()}


def test_control_rules_and_rejections_keep_serving(kin):
    session, _ = make_session(kin)
    bridge = start_bridge(session, port=0)
    try:
        a, b = Client(ws_url(bridge)), Client(ws_url(bridge))
        wa = a.wait(lambda m: m["type"] == "welcome")
        wb = b.wait(lambda m: m["type"] == "welcome")
        assert wa["client_id"] != wb["client_id"] and wa["protocol"] == protocol.PROTOCOL_VERSION
        a.send({"type": "take_control"})
        a.wait(lambda m: m["type"] == "state" and m["you"])
        b.send({"type": "take_control"})  # a holds it: refused
        b.wait(lambda m: m["type"] == "state" and m["holder"] == wa["client_id"])
        assert session.control.holder == wa["client_id"]

        T0 = session.T_target
        T_b = T0.copy()
        T_b[:3, 3] += [0.05, 0.0, 0.0]
        b.send(pose_msg(1, T_b))
        err = b.wait(lambda m: m["type"] == "error")
        assert "does not hold control" in err["message"] and err["rejected"] == "pose"
        for bad in ("{nope", json.dumps({"type": "warp"}),
                    json.dumps({"type": "save", "label": "x" * 10_000}),
                    json.dumps({"type": "gripper", "closed": "yes"})):
            b.fresh().send(bad)
            b.wait(lambda m: m["type"] == "error")
        b.ws.send(b"\x00\x01binary")
        assert "binary" in b.fresh().wait(lambda m: m["type"] == "error")["message"]
        assert bridge.rejected_total == 6 and np.allclose(session.T_target, T0)

        # b is still served: it answers pings and sees a's changes
        b.fresh().send({"type": "ping", "t": 1.5})
        assert b.wait(lambda m: m["type"] == "pong")["t"] == 1.5
        T1 = T0.copy()
        T1[:3, 3] += [0.03, -0.02, 0.01]
        a.fresh().send(pose_msg(7, T1))
        prev = a.wait(lambda m: m["type"] == "preview" and m["seq"] == 7)
        assert np.allclose(prev["target"]["position"], T1[:3, 3], atol=1e-6) and prev["target_ok"]
        assert np.allclose(session.T_target[:3, 3], T1[:3, 3], atol=1e-9)
        assert np.linalg.norm(kin.fk(np.array(prev["q"]))[:3, 3] - T1[:3, 3]) < 3e-3
        b.wait(lambda m: m["type"] == "preview"
               and np.allclose(m["target"]["position"], T1[:3, 3], atol=1e-6))
        a.fresh().send({"type": "gripper", "closed": True})
        a.wait(lambda m: m["type"] == "preview" and m["gripper_closed"])
        a.fresh().send({"type": "action", "name": "record_waypoint"})
        items = a.wait(lambda m: m["type"] == "waypoints" and len(m["items"]) == 1)["items"]
        assert items[0]["gripper_closed"] and len(session.waypoints) == 1
        b.fresh().send({"type": "hello", "protocol": 99})
        assert "protocol version 99" in b.wait(lambda m: m["type"] == "error")["message"]
        huge = Client(ws_url(bridge))  # beyond the transport limit (1 MiB): that socket closes
        huge.wait(lambda m: m["type"] == "welcome")
        huge.send("x" * (2 << 20))
        with pytest.raises(ConnectionClosed):
            huge.wait(lambda m: False, timeout=5.0)
        b.send({"type": "action", "name": "stop"})  # anyone may stop
        b.wait(lambda m: m["type"] == "status" and "stop" in m["message"])
        a.close()
        b.close()
    finally:
        bridge.stop()


def test_viser_side_changes_reach_the_headset(kin):
    session, _ = make_session(kin)
    bridge = start_bridge(session, port=0)
    try:
        c = Client(ws_url(bridge))
        c.wait(lambda m: m["type"] == "preview")
        viser = ClientHandle(session, "browser-1")  # what the viser panel calls
        assert viser.take_control()
        T = session.T_target
        T[:3, 3] += [0.0, 0.04, -0.02]
        viser.set_target_pose(T[:3, 3], R_to_quat_wxyz(T[:3, :3]))
        c.wait(lambda m: m["type"] == "preview"
               and np.allclose(m["target"]["position"], T[:3, 3], atol=1e-6))
        viser.set_follow_mode("position")
        c.wait(lambda m: m["type"] == "preview" and m["follow_mode"] == "position")
        c.wait(lambda m: m["type"] == "state" and m["holder"] == "browser-1" and not m["you"])
        c.send(pose_msg(1, T))  # the headset is a viewer now
        assert "browser-1 has it" in c.wait(lambda m: m["type"] == "error")["message"]
        c.close()
    finally:
        bridge.stop()


def test_token_required_beyond_loopback(kin):
    session, _ = make_session(kin)
    with pytest.raises(InvalidInputError, match="access token"):
        start_bridge(session, host="0.0.0.0", port=0)
    session, _ = make_session(kin, token="s3cret-token")
    bridge = start_bridge(session, port=0)
    try:
        c = Client(ws_url(bridge))
        c.wait(lambda m: m["type"] == "welcome" and m["needs_token"])
        c.send({"type": "take_control"})
        c.wait(lambda m: m["type"] == "status" and "access token" in m["message"])
        assert session.control.holder is None
        c.send({"type": "auth", "token": "wrong"})
        c.wait(lambda m: m["type"] == "status" and "wrong access token" in m["message"])
        c.send({"type": "hello", "token": "s3cret-token"})
        c.wait(lambda m: m["type"] == "state" and m["authenticated"])
        c.send({"type": "take_control"})
        c.wait(lambda m: m["type"] == "state" and m["you"])
        c.close()
    finally:
        bridge.stop()


def test_dropped_connection_releases_control_and_stops_motion(kin):
    session, arm = make_session(kin, step_delay=2.0)
    bridge = start_bridge(session, port=0)
    try:
        c = Client(ws_url(bridge))
        c.send({"type": "take_control"})
        c.wait(lambda m: m["type"] == "state" and m["you"])
        c.send({"type": "action", "name": "initialize"})  # a slow arm motion it started
        c.wait(lambda m: m["type"] == "state" and m["busy"] == "initialize")
        for i in range(20):  # a burst of gizmo updates still queued when it drops
            T = session.T_target
            T[:3, 3] += [0.001 * i, 0, 0]
            c.send(pose_msg(100 + i, T))
        c.close()
        t_end = time.time() + 10
        while (session.control.holder is not None or session.busy) and time.time() < t_end:
            time.sleep(0.02)
        assert session.control.holder is None
        assert session.busy is None and arm.stopped.is_set()
        assert not bridge.clients
    finally:
        bridge.stop()


def test_serves_page_mesh_and_rejects_other_paths(kin, tmp_path):
    session, _ = make_session(kin)
    bridge = start_bridge(session, port=0, static_dir=tmp_path)
    base = f"http://127.0.0.1:{bridge.port}"
    try:
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(base + "/xr/")
        assert e.value.code == 503 and b"npm ci" in e.value.read()  # packages missing
        blob = urllib.request.urlopen(base + "/xr/arm.bin").read()
        assert blob[:4] == b"XRM1"
        for bad in ("/etc/passwd", "/xr/package.json", "/xr/%2e%2e/pyproject.toml"):
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(base + bad)
            assert e.value.code == 404
        r = urllib.request.urlopen(base + "/")  # redirected to the page (503 here)
    except urllib.error.HTTPError as e:
        assert e.code == 503 and e.url.endswith("/xr/")
    else:
        raise AssertionError(f"expected the redirect to reach the 503 page, got {r.status}")
    finally:
        bridge.stop()


def test_a_taken_port_moves_to_the_next_free_one(kin):
    import socket

    session, _ = make_session(kin)
    with socket.socket() as other:  # another program holds the port asked for
        other.bind(("127.0.0.1", 0))
        other.listen()
        taken = other.getsockname()[1]
        bridge = start_bridge(session, port=taken)
        try:
            assert bridge.port > taken and bridge.url.endswith(f":{bridge.port}/xr/")
            blob = urllib.request.urlopen(f"http://127.0.0.1:{bridge.port}/xr/arm.bin").read()
            assert blob[:4] == b"XRM1"
        finally:
            bridge.stop()
        with pytest.raises(ServiceUnavailableError, match="in use|address"):
            start_bridge(session, port=taken, port_tries=1)  # moving can be switched off


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl CLI")
def test_https_with_self_signed_certificate(kin, tmp_path):
    session, _ = make_session(kin)
    bridge = start_bridge(session, port=0, self_signed=True, cert_dir=tmp_path)
    try:
        assert bridge.url.startswith("https://")
        ctx = ssl.create_default_context(cafile=str(tmp_path / "ca.pem"))  # what docs trust
        blob = urllib.request.urlopen(f"https://localhost:{bridge.port}/xr/arm.bin",
                                      context=ctx).read()
        assert blob[:4] == b"XRM1"
        c = Client(f"wss://localhost:{bridge.port}/xr/ws", ssl=ctx)
        c.wait(lambda m: m["type"] == "welcome")
        c.close()
        with pytest.raises(urllib.error.URLError, match="CERTIFICATE_VERIFY_FAILED"):
            # a client that does not trust it refuses it
            urllib.request.urlopen(f"https://localhost:{bridge.port}/xr/arm.bin",
                                   context=ssl.create_default_context())
    finally:
        bridge.stop()


def test_viser_app_and_bridge_in_one_process(kin):
    """The wiring ``webteleop`` uses: the viser app and the bridge on one session."""
    from webteleop.app import AppConfig, TeleopApp

    session, _ = make_session(kin)
    app = TeleopApp(session, None, None, AppConfig(port=0))
    bridge = start_bridge(session, port=0)
    try:
        assert app.port != bridge.port
        c = Client(ws_url(bridge))
        c.send({"type": "take_control"})
        c.wait(lambda m: m["type"] == "state" and m["you"])
        before = app.preview_updates
        T = session.T_target
        T[:3, 3] += [0.02, 0.02, 0.0]
        c.send(pose_msg(1, T))
        c.wait(lambda m: m["type"] == "preview" and m["seq"] == 1)
        assert app.preview_updates > before  # the viser scene's preview arm was redrawn
        c.close()
    finally:
        bridge.stop()
        app.stop()
