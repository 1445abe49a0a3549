"""Who may act: many browsers (and a headset) may watch one session, one at a time holds control.

:class:`ControlArbiter` keeps the connected clients, which of them presented the access token
(required when the server listens on anything but loopback) and which one holds control.
:class:`ClientHandle` is what a UI calls: every action goes through the arbiter first, and a
viewer's request changes nothing but the status line, which says why.
"""

from __future__ import annotations

import hmac
import secrets
import threading
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from grasping.errors import InvalidInputError, TeleograspError

if TYPE_CHECKING:
    from webteleop.session import TeleopSession

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


def needs_token(host: str) -> bool:
    """Whether binding ``host`` needs an access token (anything but loopback does)."""
    return host not in LOOPBACK_HOSTS


def new_token() -> str:
    return secrets.token_urlsafe(9)


class ControlArbiter:
    """Clients, tokens and the one control holder. Thread-safe.

    Args:
        token: access token; None means every client is trusted (loopback binding).
    """

    def __init__(self, token: str | None = None) -> None:
        self.token = token
        self._lock = threading.Lock()
        self._clients: set[str] = set()
        self._authed: set[str] = set()
        self._holder: str | None = None

    def register(self, client_id: str) -> None:
        with self._lock:
            self._clients.add(client_id)

    def unregister(self, client_id: str) -> bool:
        """Forget a client; returns True if it held control (which is now free)."""
        with self._lock:
            self._clients.discard(client_id)
            self._authed.discard(client_id)
            held = self._holder == client_id
            if held:
                self._holder = None
            return held

    @property
    def holder(self) -> str | None:
        with self._lock:
            return self._holder

    def is_authenticated(self, client_id: str) -> bool:
        with self._lock:
            return self.token is None or client_id in self._authed

    def authenticate(self, client_id: str, token: str) -> bool:
        """Check ``token`` (constant-time); on success the client may take control."""
        if self.token is None:
            return True
        ok = isinstance(token, str) and hmac.compare_digest(token.strip().encode(),
                                                            self.token.encode())
        with self._lock:
            if ok:
                self._authed.add(client_id)
        return ok

    def take(self, client_id: str) -> tuple[bool, str]:
        """Give control to ``client_id`` if it is authenticated and nobody else holds it."""
        with self._lock:
            if self.token is not None and client_id not in self._authed:
                return False, f"client {client_id}: enter the access token first"
            if self._holder not in (None, client_id):
                return False, f"client {self._holder} holds control; it must release it first"
            self._holder = client_id
            return True, f"client {client_id} has control"

    def release(self, client_id: str) -> tuple[bool, str]:
        with self._lock:
            if self._holder != client_id:
                return False, f"client {client_id} does not hold control"
            self._holder = None
            return True, f"client {client_id} released control"

    def may_act(self, client_id: str) -> bool:
        with self._lock:
            return self._holder == client_id


class ClientHandle:
    """One UI client's view of a shared session: actions pass only while it holds control.

    Every method survives garbage arguments: a malformed request is refused with a status line
    naming what was wrong, never an exception into the UI's event loop.
    """

    def __init__(self, session: TeleopSession, client_id: str) -> None:
        self.session = session
        self.client_id = client_id
        session.control.register(client_id)

    @property
    def has_control(self) -> bool:
        return self.session.control.may_act(self.client_id)

    def _gated(self, what: str, fn: Callable[[], Any]) -> Any:
        if not self.session.control.may_act(self.client_id):
            holder = self.session.control.holder
            extra = f" (client {holder} has it)" if holder else " (take control first)"
            self.session.refuse(f"{what} refused: client {self.client_id} is a viewer{extra}",
                                self.client_id)
            return None
        try:
            return fn()
        except (TeleograspError, ValueError, TypeError) as e:
            self.session.refuse(f"{what} refused: {e}", self.client_id)
            return None

    # ---------------------------------------------------------------------- control
    def authenticate(self, token: str) -> bool:
        ok = self.session.control.authenticate(self.client_id, str(token))
        self.session._say("token accepted" if ok else "wrong access token",  # noqa: SLF001
                          "info" if ok else "refused", self.client_id)
        return ok

    def take_control(self) -> bool:
        ok, msg = self.session.control.take(self.client_id)
        self.session._say(msg, "info" if ok else "refused", self.client_id)  # noqa: SLF001
        self.session._emit("control", self.client_id)  # noqa: SLF001
        return ok

    def release_control(self) -> bool:
        ok, msg = self.session.control.release(self.client_id)
        self.session._say(msg, "info" if ok else "refused", self.client_id)  # noqa: SLF001
        self.session._emit("control", self.client_id)  # noqa: SLF001
        return ok

    def disconnect(self) -> None:
        self.session.client_dropped(self.client_id)

    # ---------------------------------------------------------------------- actions
    def set_target_pose(self, position: Any, wxyz: Any) -> Any:
        """Gizmo moved to ``position`` (3,) with orientation ``wxyz`` (4,) (world frame)."""
        from grasping.transforms import make_T, quat_wxyz_to_R

        def run() -> Any:
            p = np.asarray(position, dtype=np.float64).reshape(-1)
            q = np.asarray(wxyz, dtype=np.float64).reshape(-1)
            if p.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(p)) \
                    or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
                raise InvalidInputError(f"gizmo pose must be a finite position (3,) and a "
                                        f"non-zero quaternion (4,), got {p.tolist()} {q.tolist()}")
            return self.session.set_target(make_T(quat_wxyz_to_R(q), p), self.client_id)
        return self._gated("move target", run)

    def set_follow_mode(self, mode: str) -> None:
        self._gated("follow mode", lambda: self.session.set_follow_mode(mode, self.client_id))

    def set_gripper(self, closed: bool) -> None:
        self._gated("gripper", lambda: self.session.set_gripper(bool(closed), self.client_id))

    def initialize(self) -> Any:
        return self._gated("Initialize", lambda: self.session.initialize(self.client_id))

    def search(self) -> Any:
        return self._gated("Search", lambda: self.session.search(self.client_id))

    def execute(self) -> Any:
        return self._gated("Execute", lambda: self.session.execute(self.client_id))

    def back(self) -> None:
        self._gated("Back", lambda: self.session.back(self.client_id))

    def record_waypoint(self) -> Any:
        return self._gated("Record waypoint", lambda: self.session.record_waypoint(self.client_id))

    def clear_waypoints(self) -> None:
        self._gated("Clear waypoints", lambda: self.session.clear_waypoints(self.client_id))

    def move(self) -> Any:
        return self._gated("Move", lambda: self.session.move(self.client_id))

    def simulate_all(self) -> Any:
        return self._gated("Simulate all", lambda: self.session.simulate_all(self.client_id))

    def select(self, index: int | None) -> None:
        self._gated("select object", lambda: self.session.select(index, self.client_id))

    def save_demonstration(self, label: str) -> Any:
        return self._gated("Save demonstration",
                           lambda: self.session.save_demonstration(str(label), self.client_id))

    def delete_demonstration(self, name: str) -> None:
        self._gated("delete demonstration",
                    lambda: self.session.delete_demonstration(str(name), self.client_id))

    def stop(self) -> None:
        """Stop is never gated: any client (viewer or not) may halt the arm."""
        self.session.stop(self.client_id, f"stop pressed by client {self.client_id}")
