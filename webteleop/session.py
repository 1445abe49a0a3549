"""``TeleopSession``: the state and logic of one operator session, with no UI inside.

The viser app (:mod:`webteleop.app`) and the WebXR bridge bind widgets and messages to one shared
session; headless tests script it directly ("gizmo scripting"). State changes are announced to
subscribers as :class:`SessionEvent` s, so two UIs on one session see each other's changes.
Long actions (initialize, search, execute, simulate all) run on one worker thread; ``stop()``
works from any thread at any time.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Any, Callable, Literal, Sequence

import numpy as np
from numpy.typing import NDArray

from grasping.planning.planner import GraspPlanner
from robots.arm import Arm
from robots.camera import Camera
from robots.kinematics import Kinematics
from teleograsp.core.errors import InvalidInputError, TeleograspError
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import check_transform, make_T
from webteleop import motion
from webteleop.control import ControlArbiter
from webteleop.locked_kinematics import LockedKinematics
from webteleop.ports import DemoDraft, DemoEntry, DemoStore, RecordedWaypoint, Searcher
from webteleop.session_actions import SessionActions
from webteleop.state import (
    FOLLOW_MODES,
    EventKind,
    LogLine,
    PreviewUpdate,
    SessionConfig,
    SessionEvent,
    _State,
)

__all__ = ["FOLLOW_MODES", "SessionConfig", "SessionEvent", "TeleopSession"]

log = logging.getLogger(__name__)


class TeleopSession(SessionActions):
    """One operator session over an arm, IK, the wrist camera, a searcher and a
    demonstration store (see :mod:`webteleop.ports`).

    Args:
        arm: the arm Execute and Initialize drive (twin or real); connected by the caller.
        kinematics: IK/FK for the virtual (preview) arm.
        wrist_camera: the robot camera Search captures from (None: Search says so).
        searcher: detection (+ the grasp engine) for Search (:mod:`webteleop.search`;
            None: Search says so).
        demos: where Save demonstration writes (None: Save says so).
        config: see :class:`SessionConfig`.
        token: if set, a client must present it before it may take control.
        detection_joints: the arm's own detection pose (default: IK of the camera 0.45 m above
            ``config.detection_xy`` looking down).
    """

    def __init__(self, arm: Arm, kinematics: Kinematics, *, wrist_camera: Camera | None = None,
                 searcher: Searcher | None = None,
                 demos: DemoStore | None = None, config: SessionConfig | None = None,
                 token: str | None = None,
                 detection_joints: Callable[[], NDArray[np.float64]] | None = None) -> None:
        self.arm = arm
        self.detection_joints_fn = detection_joints
        self.kin = LockedKinematics(kinematics)
        self.wrist_camera = wrist_camera
        self.searcher = searcher
        self.demos = demos
        self.config = config or SessionConfig()
        self.control = ControlArbiter(token)
        self.planner = GraspPlanner(self.kin, self.config.pick, self.config.workspace)
        self._lock = threading.RLock()
        self._listeners: list[Callable[[SessionEvent], None]] = []
        self._log: deque[LogLine] = deque(maxlen=200)
        self._stop = threading.Event()
        self._worker: threading.Thread | None = None
        self._motion_owner: str | None = None
        self._live_owner: str | None = None  # the client whose gizmo the arm follows (Live)
        self._said = 0  # counts status lines; a client's private refusal remembers its number
        self._status_said = 0
        self._private_status: dict[str, tuple[int, str]] = {}
        q0 = np.asarray(arm.get_state().q, dtype=np.float64).copy()
        T0 = np.asarray(self.kin.fk(q0), dtype=np.float64)
        self._s = _State(T_target=T0, q_preview=q0, R_fixed=T0[:3, :3].copy())

    # ----------------------------------------------------------------- observers and state
    def subscribe(self, listener: Callable[[SessionEvent], None]) -> Callable[[], None]:
        """Call ``listener(event)`` on every state change; returns an unsubscribe function."""
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)
        return unsubscribe

    def _emit(self, kind: EventKind, source: str | None = None, message: str = "") -> None:
        with self._lock:
            listeners = list(self._listeners)
        ev = SessionEvent(kind, source, message)
        for fn in listeners:
            try:
                fn(ev)
            except Exception:  # a broken UI must not break the session or the other UI
                log.exception("session listener failed on %s", kind)

    def _say(self, message: str, level: Literal["info", "refused", "error"] = "info",
             source: str | None = None) -> None:
        with self._lock:
            self._said += 1
            self._status_said = self._said
            self._s.status = message
            self._log.append(LogLine(time.time(), level, message, source))
        log.info("[%s] %s: %s", source or "server", level, message[:500])
        self._emit("status", source, message)

    def refuse(self, message: str, source: str | None = None, *, private: bool = False) -> None:
        """Report a refused request: in the status line and the log, or with ``private`` (a
        viewer's refused action, a wrong token) to ``source`` alone (a ``refused`` event; the
        shared status line is left as it was)."""
        if not private or source is None:
            self._say(message, "refused", source)
            return
        with self._lock:
            self._said += 1
            self._private_status[source] = (self._said, message)
            if len(self._private_status) > 1000:
                self._private_status.pop(next(iter(self._private_status)))
            self._log.append(LogLine(time.time(), "refused", message, source, private=True))
        log.debug("refused (to %s): %s", source, message)
        self._emit("refused", source, message)

    def status_for(self, client_id: str) -> str:
        """The status line as ``client_id`` sees it (its own refusal if that is newer)."""
        with self._lock:
            mine = self._private_status.get(client_id)
            if mine is not None and mine[0] > self._status_said:
                return mine[1]
            return self._s.status

    @property
    def status(self) -> str:
        with self._lock:
            return self._s.status

    def log_lines(self, n: int = 50) -> list[LogLine]:
        """The last ``n`` lines of the history, private ones included (the server's view)."""
        with self._lock:
            return list(self._log)[-n:]

    def log_for(self, client_id: str, n: int = 50) -> list[LogLine]:
        """The last ``n`` lines ``client_id`` may see: every shared line and its own private
        refusals (never another client's)."""
        with self._lock:
            lines = [ln for ln in self._log if not ln.private or ln.source == client_id]
        return lines[-n:]

    @property
    def T_target(self) -> NDArray[np.float64]:
        with self._lock:
            return self._s.T_target.copy()

    @property
    def q_preview(self) -> NDArray[np.float64]:
        with self._lock:
            return self._s.q_preview.copy()

    @property
    def target_note(self) -> str:
        """Why the target is not where it was dragged ("" when it is)."""
        with self._lock:
            return self._s.target_note

    @property
    def last_pick(self) -> tuple[Any, str]:
        """The last Execute's result (``PickResult`` or None) and what it ran."""
        with self._lock:
            return self._s.last_pick, self._s.last_pick_what

    @property
    def last_execute(self) -> str:
        """One line for the operator: what the last Execute ran and how it went (the pick's
        ``PickResult.describe()`` and its lift), "" before the first."""
        with self._lock:
            return self._s.last_execute

    @property
    def target_ok(self) -> bool:
        with self._lock:
            return self._s.target_ok

    @property
    def follow_mode(self) -> str:
        with self._lock:
            return self._s.follow_mode

    @property
    def gripper_closed(self) -> bool:
        with self._lock:
            return self._s.gripper_closed

    @property
    def preview_gripper_closed(self) -> bool:
        with self._lock:
            return self._s.preview_gripper_closed

    @property
    def waypoints(self) -> list[RecordedWaypoint]:
        with self._lock:
            return list(self._s.waypoints)

    @property
    def detections(self) -> list[Any]:
        with self._lock:
            return list(self._s.detections)

    @property
    def grasps(self) -> list[Grasp]:
        with self._lock:
            return list(self._s.grasps)

    @property
    def frame(self) -> RGBDFrame | None:
        with self._lock:
            return self._s.frame

    @property
    def selected(self) -> int | None:
        with self._lock:
            return self._s.selected

    @property
    def busy(self) -> str | None:
        with self._lock:
            return self._s.busy

    # ------------------------------------------------------------------------- the gizmo
    def set_follow_mode(self, mode: str, source: str | None = None) -> None:
        """``"position"`` (orientation held at the current target's) or ``"pose"``."""
        if mode not in FOLLOW_MODES:
            raise InvalidInputError(f"follow mode must be one of {FOLLOW_MODES}, got {mode!r}")
        with self._lock:
            self._s.follow_mode = mode
            self._s.R_fixed = self._s.T_target[:3, :3].copy()
        self._emit("mode", source)
        self._say(f"follow mode: {mode}", source=source)

    def set_target(self, T_world_tcp: NDArray, source: str | None = None) -> PreviewUpdate:
        """Move the gizmo target to ``T_world_tcp`` (4, 4) and solve IK for the preview arm
        (warm-started at the last preview). The target is clamped into the workspace; an
        unreachable target leaves the preview where it was, and the status says why.

        Raises:
            InvalidInputError: ``T_world_tcp`` is not a finite rigid transform.
        """
        T = check_transform(T_world_tcp, "gizmo target T_world_tcp").copy()
        cfg = self.config
        with self._lock:
            if self._s.follow_mode == "position":
                T[:3, :3] = self._s.R_fixed
            q_init = self._s.q_preview.copy()
        p = T[:3, 3].copy()
        p_c = cfg.workspace.clamp(p)
        clamped = bool(np.any(np.abs(p_c - p) > 1e-9))
        T[:3, 3] = p_c
        reason: str | None = None
        q_new = q_init
        far = self.kin.reach_error(T)
        if far is not None:
            reason = f"unreachable target: {far}; the preview stays where it was"
        else:
            res = self.kin.ik(T, q_init)
            q = np.asarray(res.q, dtype=np.float64)
            ok = bool(res.converged) or (res.pos_err <= cfg.pos_tol and res.rot_err <= cfg.rot_tol)
            if not ok:
                reason = (f"IK did not converge (position error {res.pos_err * 1000:.1f} mm, "
                          f"rotation error {np.rad2deg(res.rot_err):.1f} deg); the preview "
                          "stays where it was")
            elif not motion.within_limits(q):
                reason = "IK left the joint limits; the preview stays where it was"
            else:
                q_new = q
        with self._lock:
            self._s.T_target = T
            self._s.target_note = (f"clamped into the workspace at {np.round(p_c, 3).tolist()} m"
                                   + (" (below the table limit)" if p[2] < p_c[2] else "")
                                   if clamped else "")
            self._s.target_ok = reason is None
            self._s.q_preview = q_new.copy()
            self._s.preview_gripper_closed = self._s.gripper_closed
        self._emit("target", source)
        self._emit("preview", source)
        if clamped:
            self.refuse(f"target outside the workspace limit: clamped to "
                        f"{np.round(p_c, 3).tolist()} m", source)
        if reason is not None:
            self.refuse(reason, source)
        elif self.live and self.busy is None:
            self._stream(q_new, source)
        return PreviewUpdate(reason is None, T.copy(), q_new.copy(), clamped, reason)

    # ------------------------------------------------------------------ live teleoperation
    @property
    def live(self) -> bool:
        """Whether the arm follows the gizmo (:meth:`set_live`)."""
        with self._lock:
            return self._live_owner is not None

    def set_live(self, on: bool, source: str | None = None) -> bool:
        """Live teleoperation: the arm itself follows the gizmo, streamed at a steady rate under
        the arm's speed and acceleration caps (:mod:`robots.servo`), each target checked
        against the joint limits and the workspace first; a watchdog brakes the arm to rest
        when targets stop. The preview jumps to the arm first, so turning Live on moves
        nothing. Live ends with Live off, Stop, any other motion (Initialize, Search, Execute,
        Move) or the controlling client's disconnection.

        Returns:
            whether Live is now as asked.
        """
        if not on:
            self._end_live(source, "live off: the arm holds where it is")
            return True
        if self.live:
            return True
        busy = self.busy
        if busy is not None:
            self.refuse(f"Live refused: busy with {busy} (press Stop to halt it)", source)
            return False
        try:
            self.arm.start_servo()
            q = self.arm.get_state().q
        except TeleograspError as e:
            self.refuse(f"Live refused: {e}", source)
            return False
        self._set_preview_to(q, source=source)
        with self._lock:
            self._live_owner = source or "local"
        self._emit("live", source)
        self._say("live: the arm follows the gizmo (speed and acceleration capped; Stop halts "
                  "it)", source=source)
        return True

    def _stream(self, q: NDArray, source: str | None) -> None:
        try:
            self.arm.servo_joints(q)
        except TeleograspError as e:
            self._end_live(source, f"live ended: {e}", level="error")

    def _end_live(self, source: str | None, why: str, level: str = "info") -> None:
        with self._lock:
            was, self._live_owner = self._live_owner, None
        if was is None:
            return
        try:
            self.arm.stop_servo()
        except TeleograspError as e:
            self._say(f"live: the arm reported {e}", "error", source)
        self._emit("live", source)
        self._say(why, level, source)  # pyright: ignore[reportArgumentType]

    def set_gripper(self, closed: bool, source: str | None = None) -> None:
        """Gripper state the next recorded waypoint carries (and the preview shows)."""
        with self._lock:
            self._s.gripper_closed = bool(closed)
            self._s.preview_gripper_closed = bool(closed)
        self._emit("gripper", source)
        self._emit("preview", source)
        if self.live:  # the arm's gripper follows too; the stream resumes after it
            def run() -> None:
                self.arm.set_gripper(0.0 if closed else 1.0)
                if self.live:
                    self.arm.start_servo()
            self._start("gripper", run, source, wait=False, moves_arm=True)
            return
        self._say(f"gripper {'closed' if closed else 'open'} (the preview shows it; the next "
                  "recorded waypoint carries it)", source=source)

    # ---------------------------------------------------------------------- waypoints
    def record_waypoint(self, source: str | None = None) -> RecordedWaypoint | None:
        """Append the current target (with the gripper state and its IK configuration)."""
        with self._lock:
            if not self._s.target_ok:
                wp = None
                why = "cannot record: the current target is unreachable"
            elif len(self._s.waypoints) >= self.config.max_waypoints:
                wp = None
                why = (f"cannot record: the trajectory already has "
                       f"{self.config.max_waypoints} waypoints")
            else:
                wp = RecordedWaypoint(self._s.T_target.copy(), self._s.gripper_closed, time.time(),
                                      self._s.q_preview.copy())
                self._s.waypoints.append(wp)
                why = f"recorded waypoint {len(self._s.waypoints)}"
        if wp is None:
            self.refuse(why, source)
            return None
        self._emit("waypoints", source)
        self._say(why, source=source)
        return wp

    def back(self, source: str | None = None) -> None:
        """Drop the last recorded waypoint."""
        with self._lock:
            n = len(self._s.waypoints)
            if n:
                self._s.waypoints.pop()
                self._s.playback_index = min(self._s.playback_index, n - 1)
        if not n:
            self.refuse("nothing to remove: no waypoints recorded", source)
            return
        self._emit("waypoints", source)
        self._say(f"removed waypoint {n}; {n - 1} left", source=source)

    def clear_waypoints(self, source: str | None = None) -> None:
        with self._lock:
            self._s.waypoints.clear()
            self._s.playback_index = 0
        self._emit("waypoints", source)
        self._say("trajectory cleared", source=source)

    def move(self, source: str | None = None) -> int | None:
        """Step the virtual arm to the next recorded waypoint (wrapping to the first after the
        last); returns the index reached."""
        with self._lock:
            wps = self._s.waypoints
            if not wps:
                i = None
            else:
                i = self._s.playback_index % len(wps)
                wp = wps[i]
                self._s.playback_index = i + 1
                self._s.q_preview = wp.q.copy()
                self._s.T_target = wp.T_world_tcp.copy()
                self._s.R_fixed = wp.T_world_tcp[:3, :3].copy()
                self._s.target_ok = True
                self._s.preview_gripper_closed = wp.gripper_closed
                n = len(wps)
        if i is None:
            self.refuse("nothing to move along: no waypoints recorded", source)
            return None
        self._emit("target", source)
        self._emit("preview", source)
        self._say(f"virtual arm at waypoint {i + 1}/{n}", source=source)
        return i

    def select(self, index: int | None, source: str | None = None) -> None:
        """Select the detected object ``index`` (None: no selection)."""
        with self._lock:
            n = len(self._s.detections)
            if index is not None and not (0 <= int(index) < n):
                raise InvalidInputError(f"object index {index} out of range (0..{n - 1})")
            self._s.selected = None if index is None else int(index)
        self._emit("selection", source)

    # -------------------------------------------------------------------- demonstrations
    def demo_entries(self) -> list[DemoEntry]:
        return [] if self.demos is None else self.demos.entries()

    def save_demonstration(self, label: str, source: str | None = None) -> str | None:
        """Save the recorded trajectory as a demonstration of the selected object, labelled
        ``label``; returns its name (None if refused, with the reason in the status)."""
        label = str(label).strip(" ")  # a line break is refused by the label rules, not hidden
        with self._lock:
            frame, sel, dets = self._s.frame, self._s.selected, list(self._s.detections)
            wps = tuple(self._s.waypoints)
        why = None
        if self.demos is None:
            why = "cannot save: no demonstration library (start with --demos DIR)"
        elif not label:
            why = "cannot save: give the demonstration a label"
        elif frame is None or not dets:
            why = "cannot save: Search first (a demonstration needs a detected object)"
        elif sel is None:
            why = "cannot save: select a detected object"
        elif not wps:
            why = "cannot save: record at least one waypoint"
        if why is not None or self.demos is None or frame is None or sel is None:
            self.refuse(why or "cannot save", source)
            return None
        det = dets[sel]
        draft = DemoDraft(label, frame, np.asarray(det.mask, dtype=bool),
                          np.asarray(det.points_camera, dtype=np.float64), wps,
                          getattr(det, "initial_grasp", None), sel, source or "script")
        try:
            name = self.demos.add(draft)
        except TeleograspError as e:
            self._say(f"save failed: {e}", "error", source)
            return None
        with self._lock:  # Save ends the recording
            self._s.waypoints.clear()
            self._s.playback_index = 0
        self._emit("demos", source)
        self._emit("waypoints", source)
        self._say(f"saved demonstration {name!r} ({len(wps)} waypoints, label {label!r}); "
                  "the recording is cleared", source=source)
        return name

    def delete_demonstration(self, name: str, source: str | None = None) -> None:
        if self.demos is None:
            self.refuse("no demonstration library", source)
            return
        try:
            self.demos.remove(name)
        except TeleograspError as e:
            self.refuse(f"cannot delete {name!r}: {e}", source)
            return
        self._emit("demos", source)
        self._say(f"deleted demonstration {name!r}", source=source)

    # ----------------------------------------------------------------- clients (UIs)
    def client_dropped(self, client_id: str) -> None:
        """A UI connection went away: release its control and stop any motion it started."""
        was_holder = self.control.unregister(client_id)
        with self._lock:
            owner = self._motion_owner
            live_owner = self._live_owner
        if client_id in (owner, live_owner):
            self.stop(source=client_id, why=f"client {client_id} disconnected")
        if was_holder:
            self._emit("control", client_id)
            self._say(f"client {client_id} disconnected; control released")

    def grasps_for(self, index: int) -> Sequence[Grasp]:
        return [g for g in self.grasps if g.object_id == index]

    def _set_preview_to(self, q: NDArray, gripper_closed: bool | None = None,
                        source: str | None = None) -> None:
        T = np.asarray(self.kin.fk(q), dtype=np.float64)
        with self._lock:
            self._s.q_preview = np.asarray(q, dtype=np.float64).copy()
            self._s.T_target = make_T(T[:3, :3], T[:3, 3])
            self._s.R_fixed = T[:3, :3].copy()
            self._s.target_ok = True
            if gripper_closed is not None:
                self._s.preview_gripper_closed = gripper_closed
        self._emit("target", source)
        self._emit("preview", source)
