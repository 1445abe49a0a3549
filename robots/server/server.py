"""The robot server: owns the arm and the cameras, publishes frames and arm state, and serves
commands over Zenoh (see :mod:`robots.server.transport` for the key expressions).

Cameras are named (``wrist``, ``user``); each publishes on ``frame/<name>`` and answers
``cmd/capture`` with ``{"camera": name}``. All captures run on one camera thread (a rendered
camera's GL context belongs to the thread that made it).

Commands run on lanes (:data:`LANES`): motions (:data:`MOTION_COMMANDS`) one at a time on the
``motion`` lane; ``stop`` and ``get_state`` on the ``control`` lane, so a stop reaches the arm
while a move is still running. Each lane decodes its own requests under its own size limit, so
nothing sent to the motion lane (however large, or a zlib bomb) delays a stop. Stop means stop:
it drops every motion still waiting (they answer "cancelled by Stop"), then halts the running
one; a motion whose caller has given up (its ``_timeout`` passed while it waited) is dropped
unrun, and one still running when its caller gives up is stopped. The arm's own checks (limits,
workspace, the speed floor of :mod:`robots.xarm6.safety`) run here, and their errors go back to the
caller as the same project error classes.

A new command: write ``_<verb>(header, arrays) -> bytes`` and add it to :meth:`RobotServer.start`
with its lane (a motion: the ``motion`` lane with ``overdue=self._overdue``).
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from robots.arm import Arm
from robots.camera import Camera
from robots.server import codec
from robots.server.transport import (
    Lane,
    Queryables,
    load_key,
    open_session,
    require_key,
    robot_key,
)
from robots.trajectory import JointTrajectory
from teleograsp.core.errors import InvalidInputError, ServiceUnavailableError

log = logging.getLogger(__name__)

LANES: dict[str, Lane] = {
    "control": Lane(max_bytes=64 << 10, max_pending=64),
    "camera": Lane(max_bytes=64 << 10, max_pending=8),
    "motion": Lane(max_bytes=2 << 20, max_pending=4, cancellable=True),
    "servo": Lane(max_bytes=4 << 10, max_pending=2, max_wait_s=0.2, cancellable=True),
}
"""The robot server's lanes; the motion lane accepts the largest requests (2 MiB: 16k
waypoints) and Stop cancels its waiting commands. Streaming targets (``servo_joints``) have
their own small lane that never queues more than two (a late target is worth nothing: the
next one replaces it) and that Stop also flushes."""
MOTION_COMMANDS = ("move_to_joints", "move_cartesian", "set_gripper", "follow_trajectory", "hold",
                   "start_servo")


@dataclass(frozen=True)
class RobotServerConfig:
    """Settings of :class:`RobotServer`.

    Attributes:
        listen: the Zenoh endpoint this server listens on.
        name: the robot's name in the key expressions.
        frame_hz: RGB-D frames published per second (0 = publish none; ``capture`` still works).
        state_hz: arm states published per second.
        depth_codec: ``u16`` (0.1 mm units), ``f16`` or ``f32`` depth on the wire.
        compress: ``none`` or ``zlib`` for published and captured frames.
        key_file: the shared-key file (None: ``$TELEOGRASP_ZENOH_KEY_FILE``, else no key, which
            is allowed only when listening on loopback).
    """

    listen: str = "tcp/127.0.0.1:7447"
    name: str = "xarm6"
    frame_hz: float = 5.0
    state_hz: float = 20.0
    depth_codec: str = "u16"
    compress: str = "none"
    key_file: str | None = None


class RobotServer:
    """Serve ``arm`` and named ``cameras`` (first one = the default) on a Zenoh endpoint."""

    def __init__(self, arm: Arm, cameras: Mapping[str, Camera] | None = None,
                 config: RobotServerConfig | None = None) -> None:
        self.arm = arm
        self.cameras: dict[str, Camera] = dict(cameras or {})
        self.config = config or RobotServerConfig()
        self._camera_exec = ThreadPoolExecutor(1, thread_name_prefix="camera")
        self._session: Any = None
        self._queryables: Queryables | None = None
        self._publishers: dict[str, Any] = {}
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.frames_published: dict[str, int] = dict.fromkeys(self.cameras, 0)

    def key(self, leaf: str) -> str:
        return robot_key(self.config.name, leaf)

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        cfg = self.config
        if not self.arm.is_connected:
            self.arm.connect()
        for cam in self.cameras.values():
            if not cam.is_connected:
                self._camera_exec.submit(cam.connect).result()
        key = load_key(cfg.key_file)
        require_key(cfg.listen, key, "robot server")
        self._session = open_session(listen=[cfg.listen], key=key)
        leaves = ["state", *(f"frame/{name}" for name in self.cameras)]
        self._publishers = {leaf: self._session.declare_publisher(self.key(leaf))
                            for leaf in leaves}
        q = self._queryables = Queryables(self._session, LANES)
        q.serve(self.key("cmd/get_state"), self._get_state, lane="control")
        q.serve(self.key("cmd/stop"), self._stop_arm, lane="control")
        q.serve(self.key("cmd/capture"), self._capture, lane="camera")
        q.serve(self.key("cmd/servo_joints"), self._servo_joints, lane="servo")
        q.serve(self.key("cmd/stop_servo"), self._stop_servo, lane="control")
        for verb in MOTION_COMMANDS:
            q.serve(self.key(f"cmd/{verb}"), getattr(self, f"_{verb}"), lane="motion",
                    overdue=self._overdue)
        self._stop.clear()
        loops: list[tuple[Any, float]] = [(self._publish_state, cfg.state_hz)]
        if self.cameras and cfg.frame_hz > 0:
            loops.append((self._publish_frames, cfg.frame_hz))
        for fn, hz in loops:
            if hz > 0:
                t = threading.Thread(target=self._loop, args=(fn, hz), daemon=True,
                                     name=f"pub-{fn.__name__}")
                t.start()
                self._threads.append(t)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(2.0)
        self._threads.clear()
        try:
            self.arm.stop()
        finally:
            if self._queryables is not None:
                self._queryables.close()
            for p in self._publishers.values():
                p.undeclare()
            if self._session is not None:
                self._session.close()
            self._session, self._queryables, self._publishers = None, None, {}
            for cam in self.cameras.values():
                self._camera_exec.submit(cam.close).result()
            self._camera_exec.shutdown(wait=True)

    def serve_forever(self) -> None:
        """Block until interrupted (Ctrl-C / SIGTERM); the arm is stopped on the way out."""
        try:
            while not self._stop.wait(0.5):
                pass
        finally:
            self.close()

    # --- publishing -----------------------------------------------------------------------
    def _loop(self, fn: Any, hz: float) -> None:
        dt, t_next = 1.0 / hz, time.perf_counter()
        while not self._stop.is_set():
            try:
                fn()
            except Exception:  # keep publishing; the failure is logged once per tick
                log.exception("publishing failed")
            t_next = max(t_next + dt, time.perf_counter() - dt)
            self._stop.wait(max(0.0, t_next - time.perf_counter()))

    def encode_capture(self, camera: str | None = None) -> bytes:
        """Capture from ``camera`` (default: the first) on the camera thread and encode it."""
        if not self.cameras:
            raise ServiceUnavailableError("this robot server has no camera")
        name = camera or next(iter(self.cameras))
        if name not in self.cameras:
            raise InvalidInputError(f"no camera {name!r} on this robot server "
                                    f"(it has {sorted(self.cameras)})")
        frame = self._camera_exec.submit(self.cameras[name].capture).result()
        return codec.encode_frame(frame, self.config.depth_codec, self.config.compress,
                                  camera=name)

    def _publish_frames(self) -> None:
        for name in self.cameras:
            self._publishers[f"frame/{name}"].put(self.encode_capture(name))
            self.frames_published[name] += 1

    def _publish_state(self) -> None:
        s = self.arm.get_state()
        self._publishers["state"].put(codec.ok(state=codec.state_to_dict(s)))

    # --- command handlers -----------------------------------------------------------------
    def _state_reply(self) -> bytes:
        return codec.ok(state=codec.state_to_dict(self.arm.get_state()),
                        servo=self.arm.servo_running)

    def _get_state(self, header: dict, arrays: dict) -> bytes:
        return self._state_reply()

    def _stop_arm(self, header: dict, arrays: dict) -> bytes:
        if self._queryables is not None:
            self._queryables.cancel("motion")  # first: nothing queued may start after this
            self._queryables.cancel("servo")
        self.arm.stop()
        return self._state_reply()

    def _overdue(self) -> None:
        """A motion is still running and its caller has given up: nobody watches it, stop."""
        if self._queryables is not None:
            self._queryables.cancel("motion")
            self._queryables.cancel("servo")
        self.arm.stop()

    def _start_servo(self, header: dict, arrays: dict) -> bytes:
        self.arm.start_servo()
        return self._state_reply()

    def _servo_joints(self, header: dict, arrays: dict) -> bytes:
        self.arm.servo_joints(_numbers(header, "q", "servo_joints", 6))
        return codec.ok()

    def _stop_servo(self, header: dict, arrays: dict) -> bytes:
        self.arm.stop_servo()
        return self._state_reply()

    def _capture(self, header: dict, arrays: dict) -> bytes:
        return self.encode_capture(header.get("camera"))

    def _move_to_joints(self, header: dict, arrays: dict) -> bytes:
        q = _numbers(header, "q", "move_to_joints", 6)
        self.arm.move_to_joints(q, _optional_number(header, "speed", "move_to_joints"))
        return self._state_reply()

    def _move_cartesian(self, header: dict, arrays: dict) -> bytes:
        if "waypoints" not in arrays:
            raise InvalidInputError("move_cartesian needs 'waypoints' (N, 4, 4)")
        wps = np.asarray(arrays["waypoints"], dtype=np.float64)
        if wps.ndim != 3 or wps.shape[1:] != (4, 4):
            raise InvalidInputError(f"waypoints must be (N, 4, 4), got {wps.shape}")
        if not np.all(np.isfinite(wps)):
            raise InvalidInputError("move_cartesian waypoints must be finite")
        self.arm.move_cartesian(list(wps), _optional_number(header, "speed", "move_cartesian"))
        return self._state_reply()

    def _follow_trajectory(self, header: dict, arrays: dict) -> bytes:
        if "q_knots" not in arrays or "u_knots" not in arrays or "stops" not in header:
            raise InvalidInputError("follow_trajectory needs 'q_knots', 'u_knots' and 'stops'")
        self.arm.follow_trajectory(JointTrajectory.from_dict(
            {"q_knots": arrays["q_knots"], "u_knots": arrays["u_knots"],
             "stops": header["stops"]}))
        return self._state_reply()

    def _hold(self, header: dict, arrays: dict) -> bytes:
        d = header.get("duration")
        if not isinstance(d, (int, float)) or not 0.0 <= float(d) <= 60.0:
            raise InvalidInputError(f"hold needs 'duration' in [0, 60] s, got {d!r}")
        self.arm.hold(float(d))
        return self._state_reply()

    def _set_gripper(self, header: dict, arrays: dict) -> bytes:
        width = _numbers(header, "width", "set_gripper", None)
        g = self.arm.set_gripper(float(width), _optional_number(header, "force", "set_gripper"))
        return codec.ok(gripper={"width": g.width, "force": g.force, "closed": g.closed})


def _number(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InvalidInputError(f"{what} must be a number, got {type(v).__name__}")
    try:
        f = float(v)
    except OverflowError:
        raise InvalidInputError(f"{what} is out of range") from None
    if not np.isfinite(f):
        raise InvalidInputError(f"{what} must be finite, got {f}")
    return f


def _numbers(header: dict, name: str, command: str, n: int | None) -> Any:
    """Field ``name``: a list of ``n`` finite numbers (n=None: one number)."""
    if name not in header:
        raise InvalidInputError(f"{command} needs {name!r}")
    v = header[name]
    if n is None:
        return _number(v, f"{command} {name}")
    if not isinstance(v, list) or len(v) != n:
        raise InvalidInputError(f"{command} {name} must be a list of {n} numbers")
    return np.array([_number(x, f"{command} {name}[{i}]") for i, x in enumerate(v)])


def _optional_number(header: dict, name: str, command: str) -> float | None:
    v = header.get(name)
    return None if v is None else _number(v, f"{command} {name}")
