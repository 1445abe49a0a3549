"""Test doubles for the webteleop tests: an arm that reaches commanded joints at once (for tests
where the twin's physics is not the point) and recorders of arm commands."""

from __future__ import annotations

import threading
import time
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from robots.arm import Arm, ArmState, FlagConnection, GripperState
from robots.trajectory import JointTrajectory
from robots.xarm6 import constants as C


class InstantArm(FlagConnection, Arm):
    """Goes to every commanded joint configuration at once; records each command. Cartesian
    moves are solved with the given kinematics (as a real driver would)."""

    def __init__(self, kin, q0: NDArray | None = None, step_delay: float = 0.0) -> None:
        self.kin = kin
        self.q = np.array([0.0, -0.5, -0.6, 0.0, 1.1, 0.0]) if q0 is None else np.asarray(q0)
        self.width = C.GRIPPER_STROKE
        self.commands: list[tuple[str, object]] = []
        self.step_delay = step_delay
        self.stopped = threading.Event()
        self.connect()

    def get_state(self) -> ArmState:
        self._require()
        return ArmState(self.q.copy(), np.zeros(6), self.kin.fk(self.q),
                        GripperState(self.width, 0.0, self.width < 1e-3), time.time())

    def _wait(self) -> None:
        t_end = time.time() + self.step_delay
        while time.time() < t_end and not self.stopped.is_set():
            time.sleep(0.005)

    def move_to_joints(self, q: Sequence[float] | NDArray, speed: float | None = None) -> None:
        self.commands.append(("joints", np.asarray(q, dtype=float).copy()))
        self._wait()
        if not self.stopped.is_set():
            self.q = np.asarray(q, dtype=float).copy()

    def move_cartesian(self, waypoints: Sequence[NDArray], speed: float | None = None) -> None:
        qs = []
        q = self.q
        for T in waypoints:
            q = self.kin.solve_or_raise(T, q)
            qs.append(q)
        self.commands.append(("cartesian", [np.asarray(T).copy() for T in waypoints]))
        self._wait()
        if not self.stopped.is_set():
            self.q = qs[-1]

    def follow_trajectory(self, trajectory: JointTrajectory) -> None:
        self.commands.append(("trajectory", trajectory))
        self._wait()
        if not self.stopped.is_set():
            self.q = trajectory.q_end

    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        self.width = float(np.clip(width, 0.0, C.GRIPPER_STROKE))
        self.commands.append(("gripper", self.width))
        return GripperState(self.width, 0.0, self.width < 1e-3)

    def stop(self) -> None:
        self.commands.append(("stop", None))
        self.stopped.set()


def test_banner_prints_addresses_other_machines_can_open():
    """A wildcard binding prints the URL at each interface's address, never 0.0.0.0; a
    headset page that cannot be served is not advertised but explained."""
    from webteleop.addresses import interface_addresses, other_urls, url_host
    from webteleop.cli import banner

    addrs = [ip for _, ip in interface_addresses()]
    assert addrs, "no interface address found"
    app_url = f"http://{url_host('0.0.0.0')}:8090"
    lines = banner(app_url, (8090, 8090), host="0.0.0.0",
                   xr_missing="headset (WebXR) page not served: ...")
    out = "\n".join(lines)
    assert "0.0.0.0" not in out
    for ip in addrs:
        assert f"http://{ip}:8090" in out
    assert "not served" in out and "/xr/" not in out
    assert other_urls("http://localhost:8090", "127.0.0.1") == []
    assert other_urls("https://10.1.2.3:8443/xr/", "10.1.2.3") == []
    assert url_host("127.0.0.1") == "localhost" and url_host("10.1.2.3") == "10.1.2.3"