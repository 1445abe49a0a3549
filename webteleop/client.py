"""What a UI calls: :class:`ClientHandle`, one client's view of a shared session. Every action
goes through the session's :class:`~webteleop.control.ControlArbiter` first, and a viewer's
request changes nothing; the refusal is told to that viewer only."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from teleograsp.core.errors import InvalidInputError, TeleograspError
from webteleop.session import TeleopSession


class ClientHandle:
    """One UI client's view of a shared session: actions pass only while it holds control.

    Every method survives garbage arguments: a malformed request is refused with a status line
    naming what was wrong, never an exception into the UI's event loop.
    """

    def __init__(self, session: TeleopSession, client_id: str, *, vouched: bool = True,
                 address: str | None = None) -> None:
        self.session = session
        self.client_id = client_id
        session.control.register(client_id, vouched=vouched, address=address)

    @property
    def has_control(self) -> bool:
        return self.session.control.may_act(self.client_id)

    def _gated(self, what: str, fn: Callable[[], Any]) -> Any:
        if not self.session.control.may_act(self.client_id):
            holder = self.session.control.holder
            extra = f" (client {holder} has it)" if holder else " (take control first)"
            self.session.refuse(f"{what} refused: client {self.client_id} is a viewer{extra}",
                                self.client_id, private=True)
            return None
        try:
            return fn()
        except (TeleograspError, ValueError, TypeError) as e:
            self.session.refuse(f"{what} refused: {e}", self.client_id)
            return None

    # ---------------------------------------------------------------------- control
    def _answer(self, outcome: tuple[bool, str], changes_control: bool) -> bool:
        """Tell the session how a control request went: the message to all on success (and
        a ``control`` event when the holder changed), a private refusal otherwise."""
        ok, msg = outcome
        if ok:
            self.session._say(msg, "info", self.client_id)  # noqa: SLF001
            if changes_control:
                self.session._emit("control", self.client_id)  # noqa: SLF001
        else:
            self.session.refuse(msg, self.client_id, private=True)
        return ok

    def authenticate(self, token: str) -> bool:
        return self._answer(self.session.control.try_token(self.client_id, token), False)

    def take_control(self) -> bool:
        return self._answer(self.session.control.take(self.client_id), True)

    def release_control(self) -> bool:
        return self._answer(self.session.control.release(self.client_id), True)

    def disconnect(self) -> None:
        self.session.client_dropped(self.client_id)

    # ---------------------------------------------------------------------- actions
    def set_target_pose(self, position: Any, wxyz: Any) -> Any:
        """Gizmo moved to ``position`` (3,) with orientation ``wxyz`` (4,) (world frame)."""
        from teleograsp.core.transforms import make_T, quat_wxyz_to_R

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

    def set_live(self, on: bool) -> Any:
        return self._gated("Live", lambda: self.session.set_live(bool(on), self.client_id))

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
