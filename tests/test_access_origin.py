"""Who may move the arm: a foreign ``Origin`` is refused on both websockets, on loopback taking
control needs the served page (or the token), wrong tokens are throttled and logged with the
address, and a viewer's refusal is told to that viewer alone."""

from __future__ import annotations

import asyncio
import json
import logging
import os
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from websockets.exceptions import InvalidStatus  # noqa: E402
from websockets.sync.client import connect  # noqa: E402
from websockets.typing import Origin  # noqa: E402

from robots.xarm6.kinematics import XArm6Kinematics  # noqa: E402
from teleograsp.core.errors import InvalidInputError  # noqa: E402
from tests.helpers import free_port  # noqa: E402
from tests.test_webteleop_support import InstantArm  # noqa: E402
from webteleop.access import OriginPolicy, WarningLimiter, normalize_origin  # noqa: E402
from webteleop.client import ClientHandle  # noqa: E402
from webteleop.session import TeleopSession  # noqa: E402
from webteleop.xr import start_bridge  # noqa: E402

EVIL = "https://evil.example.com"


@pytest.fixture(scope="module")
def kin() -> XArm6Kinematics:
    return XArm6Kinematics()


def session_and_arm(kin, token: str | None = None) -> tuple[TeleopSession, InstantArm]:
    arm = InstantArm(XArm6Kinematics())
    return TeleopSession(arm, kin, token=token), arm


def recv_until(ws, pred, timeout: float = 10.0) -> dict:
    t_end = time.time() + timeout
    while time.time() < t_end:
        raw = ws.recv(timeout=max(t_end - time.time(), 0.01))
        if isinstance(raw, bytes):
            continue
        m = json.loads(raw)
        if pred(m):
            return m
    raise AssertionError("no matching message")


def fake_static(tmp_path: Path) -> Path:
    (tmp_path / "node_modules/three/build").mkdir(parents=True)
    (tmp_path / "node_modules/three/build/three.module.js").write_text("export {};\n")
    (tmp_path / "index.html").write_text("<!doctype html><title>xr</title>\n")
    return tmp_path


def test_origin_rules():
    p = OriginPolicy("127.0.0.1", 8443, ("https",), ["http://proxy.lan:9000"])
    assert p.check(None) == "absent"
    for ours in ("https://localhost:8443", "https://127.0.0.1:8443", "HTTPS://LOCALHOST:8443",
                 "https://[::1]:8443", "http://proxy.lan:9000"):
        assert p.check(ours) == "ours", ours
    for foreign in (EVIL, "http://localhost:8443", "https://localhost:8444", "null", "",
                    "https://localhost:8443/x", "https://user@localhost:8443", "\udcff",
                    "https://localhost:99999", "x" * 600):
        assert p.check(foreign) == "foreign", foreign
    assert normalize_origin("https://a.b:443") == "https://a.b"
    with pytest.raises(InvalidInputError, match="allow-origin"):
        OriginPolicy("127.0.0.1", 1, extra=["not an origin"])


def test_bridge_refuses_foreign_origin_at_handshake(kin):
    session, arm = session_and_arm(kin)
    bridge = start_bridge(session, port=0)
    try:
        url = f"ws://127.0.0.1:{bridge.port}/xr/ws"
        with pytest.raises(InvalidStatus) as e:
            connect(url, origin=Origin(EVIL), additional_headers={"Cookie": bridge.page_cookie()})
        assert e.value.response.status_code == 403
        assert bridge.refused_handshakes == 1 and not bridge.clients
        # its own page's origin connects
        with connect(url, origin=Origin(f"http://localhost:{bridge.port}"),
                     additional_headers={"Cookie": bridge.page_cookie()}) as ws:
            recv_until(ws, lambda m: m["type"] == "welcome")
            ws.send(json.dumps({"type": "take_control"}))
            recv_until(ws, lambda m: m["type"] == "state" and m["you"])
        assert not arm.commands
    finally:
        bridge.stop()


def test_bridge_on_loopback_needs_its_page_cookie(kin, tmp_path):
    session, arm = session_and_arm(kin)
    bridge = start_bridge(session, port=0, static_dir=fake_static(tmp_path))
    try:
        base = f"http://127.0.0.1:{bridge.port}"
        with urllib.request.urlopen(f"{base}/xr/", timeout=10) as r:
            cookie = r.headers["Set-Cookie"]
        assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
        assert cookie.split(";")[0] == bridge.page_cookie()
        url = f"ws://127.0.0.1:{bridge.port}/xr/ws"
        with connect(url) as script, connect(
                url, additional_headers={"Cookie": f"x=y; {bridge.cookie_name}=nope"}) as forged, \
                connect(url, additional_headers={"Cookie": cookie.split(";")[0]}) as page:
            for ws in (script, forged, page):
                recv_until(ws, lambda m: m["type"] == "welcome")
            for ws in (script, forged):
                ws.send(json.dumps({"type": "take_control"}))
                m = recv_until(ws, lambda m: m["type"] == "status" and m["level"] == "refused")
                assert "not the page" in m["message"]
                ws.send(json.dumps({"type": "action", "name": "initialize"}))
                recv_until(ws, lambda m: m["type"] == "error")
            assert session.control.holder is None and not arm.commands
            page.send(json.dumps({"type": "take_control"}))
            recv_until(page, lambda m: m["type"] == "state" and m["you"])
            # the viewers' refusals went to them alone: the page saw none of them
            script.send(json.dumps({"type": "action", "name": "execute"}))
            recv_until(script, lambda m: m["type"] == "error")
            page.send(json.dumps({"type": "ping", "t": 1.0}))
            seen: list[dict] = []
            recv_until(page, lambda m: seen.append(m) or m["type"] == "pong")
            assert not any(m["type"] == "status" and "refused" in m.get("message", "")
                           for m in seen)
    finally:
        bridge.stop()


def test_wrong_tokens_are_throttled_and_logged_with_address(kin, caplog):
    session, _ = session_and_arm(kin, token="right-token")
    h = ClientHandle(session, "remote", vouched=False, address="10.1.2.3")
    other = ClientHandle(session, "other", vouched=False, address="10.9.9.9")
    with caplog.at_level(logging.WARNING, logger="webteleop.control"):
        for _ in range(2000):  # one client hammering
            assert not h.authenticate("guess")
    lines = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert lines and all("10.1.2.3" in r.getMessage() for r in lines)
    assert len(lines) < 20, len(lines)  # aggregated, not 2000 lines
    assert not h.authenticate("right-token")  # throttled: even the right one waits
    assert "try again" in session.status_for("remote")
    assert other.authenticate("right-token") and other.take_control()  # others unaffected
    assert "try again" not in session.status


def test_warning_limiter_summarises():
    log = logging.getLogger("test.limiter")
    lim = WarningLimiter(log, burst=3, period_s=0.05)
    logged = [lim.warn("k", "x %d", i) for i in range(100)]
    assert sum(logged) == 3
    time.sleep(0.06)
    assert lim.warn("k", "x %d", 0)


def viser_connect(port: int, origin: str | None):
    import viser
    import websockets
    from websockets.typing import Origin, Subprotocol

    async def go() -> tuple[str, object]:
        async with websockets.connect(
                f"ws://127.0.0.1:{port}", open_timeout=10, max_size=None,
                origin=Origin(origin) if origin else None,
                subprotocols=[Subprotocol(f"viser-v{viser.__version__}")]) as ws:
            try:
                while True:
                    await asyncio.wait_for(ws.recv(), 3.0)
            except websockets.exceptions.ConnectionClosed as e:
                return "closed", e.rcvd.code if e.rcvd else None
            except TimeoutError:
                return "open", None
    return asyncio.run(go())


def test_viser_closes_foreign_origin_before_reading(kin):
    from webteleop.app import AppConfig, TeleopApp

    session, arm = session_and_arm(kin)
    app = TeleopApp(session, config=AppConfig(port=free_port()))
    try:
        assert viser_connect(app.port, EVIL) == ("closed", 1008)
        assert app.refused_origins == 1 and not app.panels
        assert viser_connect(app.port, f"http://localhost:{app.port}")[0] == "open"
        assert session.control.holder is None and not arm.commands
    finally:
        app.stop()
    assert np.isfinite(session.T_target).all()
