"""Clients of the robot server: ``RemoteArm`` (an :class:`~robots.arm.Arm`) and ``RemoteCamera``
(a :class:`~robots.camera.Camera`), so the web app drives a remote robot exactly as a local one.

    arm = RemoteArm("tcp/192.168.1.20:7447"); arm.connect()
    camera = RemoteCamera("tcp/192.168.1.20:7447"); camera.connect()

A command that gets no answer in time raises
:class:`~teleograsp.core.errors.ServiceUnavailableError` naming the server and the endpoint;
errors raised by the arm on the server (workspace, limits) arrive as the same project error classes.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from robots.arm import Arm, ArmState, GripperState
from robots.camera import Camera
from robots.server import codec
from robots.server.transport import check_endpoint, open_session, request, robot_key
from robots.trajectory import JointTrajectory
from teleograsp.core.errors import InvalidInputError, NotConnectedError, ServiceUnavailableError
from teleograsp.core.frame import RGBDFrame


class _RobotLink:
    """A Zenoh session to one robot server (shared by a RemoteArm and a RemoteCamera)."""

    def __init__(self, endpoint: str, name: str, session: Any = None,
                 key: str | None = None) -> None:
        self.endpoint = check_endpoint(endpoint)
        self.name = name
        self.session = session
        self.key = key
        self._own = session is None

    def open(self) -> None:
        if self.session is None:
            self.session = open_session(connect=[self.endpoint], key=self.key)

    def close(self) -> None:
        if self._own and self.session is not None:
            self.session.close()
            self.session = None

    def call(self, verb: str, timeout: float, header: dict | None = None,
             arrays: dict | None = None) -> tuple[dict, dict]:
        if self.session is None:
            raise NotConnectedError(f"not connected to the robot server at {self.endpoint}: "
                                    "call connect() first")
        # The server drops the command unrun once this caller has given up waiting.
        payload = codec.pack({**(header or {}), "_timeout": float(timeout)}, arrays)
        return request(self.session, robot_key(self.name, f"cmd/{verb}"), payload, timeout,
                       "robot server", self.endpoint)

    def wait_ready(self, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            try:
                return self.call("get_state", min(1.0, timeout))[0]
            except ServiceUnavailableError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)


class RemoteArm(Arm):
    """The arm of a robot server.

    Args:
        endpoint: the server's Zenoh endpoint, e.g. ``tcp/127.0.0.1:7447``.
        name: the robot's name on the server.
        timeout: seconds for state and stop requests (and for ``connect`` to find the server).
        motion_timeout: seconds a motion request may take.
        session: an open Zenoh session to reuse (else one is opened at ``connect``).
        key: the server's shared key (None: the file ``$TELEOGRASP_ZENOH_KEY_FILE`` names).
    """

    def __init__(self, endpoint: str, name: str = "xarm6", timeout: float = 3.0,
                 motion_timeout: float = 120.0, session: Any = None,
                 key: str | None = None) -> None:
        self._link = _RobotLink(endpoint, name, session, key)
        self.timeout, self.motion_timeout = float(timeout), float(motion_timeout)
        self._connected = False
        self._servo = False

    @property
    def endpoint(self) -> str:
        return self._link.endpoint

    @property
    def is_connected(self) -> bool:
        return self._connected

    def connect(self) -> None:
        self._link.open()
        self._link.wait_ready(self.timeout)
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False
        self._link.close()

    def move_to_joints(self, q: Sequence[float] | NDArray, speed: float | None = None) -> None:
        a = np.asarray(q, dtype=np.float64).reshape(-1)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise InvalidInputError(f"q must be 6 finite joint angles, got {a.tolist()}")
        self._link.call("move_to_joints", self.motion_timeout, {"q": a.tolist(), "speed": speed})

    def move_cartesian(self, waypoints: Sequence[NDArray], speed: float | None = None) -> None:
        wps = np.asarray([np.asarray(T, dtype=np.float64) for T in waypoints])
        if wps.ndim != 3 or wps.shape[1:] != (4, 4):
            raise InvalidInputError(f"waypoints must be (N, 4, 4), got {wps.shape}")
        self._link.call("move_cartesian", self.motion_timeout, {"speed": speed},
                        {"waypoints": wps})

    def follow_trajectory(self, trajectory: JointTrajectory) -> None:
        t = trajectory
        self._link.call("follow_trajectory", max(self.motion_timeout, t.duration + 10.0),
                        {"stops": list(t.stops)}, {"q_knots": t.q_knots, "u_knots": t.u_knots})

    def hold(self, duration: float) -> None:
        self._link.call("hold", max(self.motion_timeout, float(duration) + 10.0),
                        {"duration": float(duration)})

    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        g = self._link.call("set_gripper", self.motion_timeout,
                            {"width": float(width), "force": force})[0]["gripper"]
        return GripperState(float(g["width"]), float(g["force"]), bool(g["closed"]))

    def start_servo(self) -> None:
        """Start the server arm's stream (on the motion lane: a Stop flushes a waiting start)."""
        self._servo = bool(self._link.call("start_servo", self.motion_timeout)[0].get("servo"))

    def servo_joints(self, q: Sequence[float] | NDArray) -> None:
        """Send a streaming target (checked by the server's arm); returns once it was taken."""
        a = np.asarray(q, dtype=np.float64).reshape(-1)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise InvalidInputError(f"q must be 6 finite joint angles, got {a.tolist()}")
        self._link.call("servo_joints", min(self.timeout, 1.0), {"q": a.tolist()})

    def stop_servo(self) -> None:
        self._servo = bool(self._link.call("stop_servo", self.timeout)[0].get("servo"))

    @property
    def servo_running(self) -> bool:
        """As the server last said (after a start, a stop or a state request)."""
        return self._servo

    def get_state(self) -> ArmState:
        header = self._link.call("get_state", self.timeout)[0]
        self._servo = bool(header.get("servo"))
        return codec.state_from_dict(header["state"])

    def stop(self) -> None:
        self._servo = False
        self._link.call("stop", self.timeout)


class RemoteCamera(Camera):
    """A camera of a robot server (``camera``: ``"wrist"`` or ``"user"``; None = the server's
    first): ``capture()`` asks for a fresh frame; ``subscribe`` gets the published stream."""

    def __init__(self, endpoint: str, camera: str | None = "wrist", name: str = "xarm6",
                 timeout: float = 3.0, session: Any = None, key: str | None = None) -> None:
        self._link = _RobotLink(endpoint, name, session, key)
        self.camera = camera
        self.timeout = float(timeout)
        self._subscribers: list[Any] = []
        self._latest: RGBDFrame | None = None
        self._latest_lock = threading.Lock()

    @property
    def is_connected(self) -> bool:
        return self._link.session is not None

    def connect(self) -> None:
        self._link.open()
        self._link.wait_ready(self.timeout)

    def disconnect(self) -> None:
        for s in self._subscribers:
            s.undeclare()
        self._subscribers.clear()
        self._link.close()

    def capture(self) -> RGBDFrame:
        header = {} if self.camera is None else {"camera": self.camera}
        return codec.frame_from_message(*self._link.call("capture", self.timeout, header))

    def subscribe(self, callback: Callable[[RGBDFrame], None] | None = None) -> None:
        """Receive published frames; each is kept as :attr:`latest` and passed to ``callback``
        (called on a Zenoh thread: keep it short)."""
        if self._link.session is None:
            raise NotConnectedError("RemoteCamera not connected: call connect() first")

        def on_sample(sample: Any) -> None:
            frame = codec.decode_frame(sample.payload.to_bytes())
            with self._latest_lock:
                self._latest = frame
            if callback is not None:
                callback(frame)

        key = robot_key(self._link.name, f"frame/{self.camera or '*'}")
        self._subscribers.append(self._link.session.declare_subscriber(key, on_sample))

    @property
    def latest(self) -> RGBDFrame | None:
        with self._latest_lock:
            return self._latest
