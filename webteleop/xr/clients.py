"""The bridge's clients: one :class:`Client` per websocket (a :class:`ClientHandle` of the
session, the messages it is owed, its gizmo-update queue), the state messages built for it, and
the actions its checked messages run."""

from __future__ import annotations

import asyncio
import threading
from typing import Any

from webteleop.client import ClientHandle
from webteleop.session import TeleopSession
from webteleop.xr import messages, protocol
from webteleop.xr.armview import ArmGeometry


class Client:
    """One websocket client: its session handle, what it must be sent next, its gizmo queue."""

    def __init__(self, session: TeleopSession, client_id: str, ws: Any, *,
                 vouched: bool = True, address: str | None = None) -> None:
        self.id = client_id
        self.ws = ws
        self.handle = ClientHandle(session, client_id, vouched=vouched, address=address)
        self.dirty: set[str] = set()
        self.outbox: list[str] = []
        self.cloud: bytes | None = None
        self.wake = asyncio.Event()
        self.acked_seq: int | None = None
        self.lock = threading.Lock()
        self.pose_slot: list[Any] | None = None  # [message] of the queued, unstarted pose job
        self.last_job_was_pose = False
        self.pose_busy = False
        self.closed = False
        self.rejected = 0

    def push(self, kinds: set[str] | None = None, message: dict[str, Any] | None = None) -> None:
        if kinds:
            self.dirty |= kinds
        if message is not None:
            self.outbox.append(protocol.dumps(message))
        self.wake.set()


def build_message(kind: str, s: TeleopSession, arm: ArmGeometry, c: Client
                  ) -> dict[str, Any] | None:
    """The current state message ``kind`` (a value of
    :data:`~webteleop.xr.messages.SESSION_KIND_TO_MESSAGE`) for client ``c``."""
    if kind == "preview":
        return messages.preview(s, arm, c.acked_seq)
    if kind == "arm":
        return messages.arm_state(s, arm)
    if kind == "waypoints":
        return messages.waypoints(s)
    if kind == "grasps":
        return messages.grasps(s)
    if kind == "status":
        return messages.status(s)
    return messages.state(s, c.id)


def act(c: Client, msg: protocol.ClientMessage) -> None:
    """Run a checked action message for client ``c`` (on the bridge's session worker)."""
    if c.closed and not (msg.type == "action" and msg.get("name") == "stop"):
        return
    h = c.handle
    if msg.type == "gripper":
        h.set_gripper(msg.get("closed"))
    elif msg.type == "live":
        h.set_live(msg.get("on"))
    elif msg.type == "follow_mode":
        h.set_follow_mode(msg.get("mode"))
    elif msg.type == "select":
        h.select(msg.get("index"))
    elif msg.type == "save":
        h.save_demonstration(msg.get("label"))
    elif msg.type == "action":
        name = msg.get("name")
        {"initialize": h.initialize, "search": h.search, "execute": h.execute,
         "back": h.back, "move": h.move, "simulate_all": h.simulate_all,
         "record_waypoint": h.record_waypoint, "stop": h.stop,
         "clear_waypoints": lambda: h._gated(  # noqa: SLF001
             "Clear", lambda: h.session.clear_waypoints(c.id))}[name]()
