"""The headset bridge under hostile input: numbers beyond a float and lone surrogates get the
documented ``error`` reply (the connection stays open), and one client flooding bad messages
writes a few aggregated warning lines, not one per message."""

from __future__ import annotations

import json
import logging
import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from websockets.sync.client import connect  # noqa: E402

from robots.xarm6.kinematics import XArm6Kinematics  # noqa: E402
from teleograsp.core.errors import InvalidInputError  # noqa: E402
from tests.test_webteleop_support import InstantArm  # noqa: E402
from webteleop.session import TeleopSession  # noqa: E402
from webteleop.xr import protocol, start_bridge  # noqa: E402


@pytest.fixture(scope="module")
def kin() -> XArm6Kinematics:
    return XArm6Kinematics()


def recv_type(ws, kind: str, timeout: float = 10.0) -> dict:
    while True:
        raw = ws.recv(timeout=timeout)
        if isinstance(raw, str):
            m = json.loads(raw)
            if m["type"] == kind:
                return m


HOSTILE = [
    '{"type": "ping", "t": 1' + "0" * 400 + "}",
    '{"type": "pose", "seq": 1, "position": [1' + "0" * 400 + ', 0, 0], "wxyz": [1, 0, 0, 0]}',
    '{"type": "auth", "token": "\\ud800"}',
    '{"type": "hello", "token": "abc\\udfff"}',
    '{"type": "save", "label": "\\udcff"}',
    '{"type": "ping", "t": 1' + "0" * 5000 + "}",
    '{"type": "select", "index": 1' + "0" * 400 + "}",
    '{"type": ["ping"]}',
    '{"type": "follow_mode", "mode": ["pose"]}',
]


def test_numbers_beyond_float_and_lone_surrogates_get_an_error_reply(kin):
    for raw in HOSTILE:
        with pytest.raises(InvalidInputError):
            protocol.parse(raw)
    arm = InstantArm(XArm6Kinematics())
    session = TeleopSession(arm, kin, token="s3cret-token-xyz")
    bridge = start_bridge(session, port=0)
    try:
        with connect(f"ws://127.0.0.1:{bridge.port}/xr/ws") as ws:
            recv_type(ws, "welcome")
            for raw in HOSTILE:
                ws.send(raw)
                err = recv_type(ws, "error")
                assert err["message"], raw
            ws.send(json.dumps({"type": "ping", "t": 2.5}))
            assert recv_type(ws, "pong")["t"] == 2.5  # still served
        assert not arm.commands
    finally:
        bridge.stop()


def test_one_flooding_client_writes_few_warning_lines(kin, caplog):
    arm = InstantArm(XArm6Kinematics())
    session = TeleopSession(arm, kin, token="s3cret-token-xyz")
    bridge = start_bridge(session, port=0)
    try:
        with caplog.at_level(logging.WARNING), \
                connect(f"ws://127.0.0.1:{bridge.port}/xr/ws") as ws:
            recv_type(ws, "welcome")
            for i in range(300):
                ws.send(json.dumps({"type": "auth", "token": f"guess{i}"}) if i % 3 == 0
                        else "{nope" if i % 3 == 1 else json.dumps({"type": "action",
                                                                   "name": "initialize"}))
            ws.send(json.dumps({"type": "ping", "t": 1.0}))
            recv_type(ws, "pong", timeout=60)
        warnings = [r for r in caplog.records if r.levelno >= logging.WARNING]
        assert len(warnings) < 40, len(warnings)
        assert any("127.0.0.1" in r.getMessage() for r in warnings)  # the address is named
        assert session.control.holder is None and not arm.commands
    finally:
        bridge.stop()
