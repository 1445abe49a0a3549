"""The robot server: owns the arm and the cameras, publishes frames and arm state, and serves
commands over Zenoh (see :mod:`robots.server.transport` for the key expressions).

Cameras are named (``wrist``, ``user``); each publishes on ``frame/<name>`` and answers
``cmd/capture`` with ``{"camera": name}``. All captures run on one camera thread (a rendered
camera's GL context belongs to the thread that made it).

Commands run on two lanes: motions (``move_to_joints``, ``move_cartesian``, ``set_gripper``) one
at a time on the ``motion`` lane; ``stop`` and ``get_state`` on the ``control`` lane, so a stop
reaches the arm while a move is still running. The arm's own checks (limits, workspace) run here,
and their errors go back to the caller as the same project error classes.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Mapping, Protocol

import numpy as np

from grasping.errors import InvalidInputError, ServiceUnavailableError
from grasping.frame import RGBDFrame
from robots.arm import Arm
from robots.server import codec
from robots.server.transport import Queryables, open_session, robot_key
from robots.trajectory import JointTrajectory

log = logging.getLogger(__name__)


class FrameSource(Protocol):
    """Anything with ``capture() -> RGBDFrame`` (a :class:`~robots.camera.Camera`, a simulated
    camera); ``connect``/``disconnect`` are called when present."""

    def capture(self) -> RGBDFrame: ...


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
    """

    listen: str = "tcp/127.0.0.1:7447"
    name: str = "xarm6"
    frame_hz: float = 5.0
    state_hz: float = 20.0
    depth_codec: str = "u16"
    compress: str = "none"


class RobotServer:
    """Serve ``arm`` and named ``cameras`` (first one = the default) on a Zenoh endpoint."""

    def __init__(self, arm: Arm, cameras: Mapping[str, FrameSource] | None = None,
                 config: RobotServerConfig | None = None) -> None:
        self.arm = arm
        self.cameras: dict[str, FrameSource] = dict(cameras or {})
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
            connect = getattr(cam, "connect", None)
            if callable(connect) and not getattr(cam, "is_connected", False):
                self._camera_exec.submit(connect).result()
        self._session = open_session(listen=[cfg.listen])
        leaves = ["state", *(f"frame/{name}" for name in self.cameras)]
        self._publishers = {leaf: self._session.declare_publisher(self.key(leaf))
                            for leaf in leaves}
        q = self._queryables = Queryables(self._session)
        q.serve(self.key("cmd/get_state"), self._get_state, lane="control")
        q.serve(self.key("cmd/stop"), self._stop_arm, lane="control")
        q.serve(self.key("cmd/capture"), self._capture, lane="camera")
        q.serve(self.key("cmd/move_to_joints"), self._move_to_joints, lane="motion")
        q.serve(self.key("cmd/move_cartesian"), self._move_cartesian, lane="motion")
        q.serve(self.key("cmd/set_gripper"), self._set_gripper, lane="motion")
        q.serve(self.key("cmd/follow_trajectory"), self._follow_trajectory, lane="motion")
        q.serve(self.key("cmd/hold"), self._hold, lane="motion")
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
                for name in ("disconnect", "close"):
                    fn = getattr(cam, name, None)
                    if callable(fn):
                        self._camera_exec.submit(fn).result()
                        break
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
        return codec.ok(state=codec.state_to_dict(self.arm.get_state()))

    def _get_state(self, header: dict, arrays: dict) -> bytes:
        return self._state_reply()

    def _stop_arm(self, header: dict, arrays: dict) -> bytes:
        self.arm.stop()
        return self._state_reply()

    def _capture(self, header: dict, arrays: dict) -> bytes:
        return self.encode_capture(header.get("camera"))

    def _move_to_joints(self, header: dict, arrays: dict) -> bytes:
        if "q" not in header:
            raise InvalidInputError("move_to_joints needs 'q'")
        self.arm.move_to_joints(np.asarray(header["q"], dtype=np.float64), header.get("speed"))
        return self._state_reply()

    def _move_cartesian(self, header: dict, arrays: dict) -> bytes:
        if "waypoints" not in arrays:
            raise InvalidInputError("move_cartesian needs 'waypoints' (N, 4, 4)")
        wps = np.asarray(arrays["waypoints"], dtype=np.float64)
        if wps.ndim != 3 or wps.shape[1:] != (4, 4):
            raise InvalidInputError(f"waypoints must be (N, 4, 4), got {wps.shape}")
        self.arm.move_cartesian(list(wps), header.get("speed"))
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
        if "width" not in header:
            raise InvalidInputError("set_gripper needs 'width'")
        g = self.arm.set_gripper(float(header["width"]), header.get("force"))
        return codec.ok(gripper={"width": g.width, "force": g.force, "closed": g.closed})
