"""The ``Arm`` interface (LeRobot style: a small base class, one subclass per device).

Both the MuJoCo twin (:mod:`robots.xarm6.twin`) and the real xArm6 (:mod:`robots.xarm6.real`)
implement it, so the grasp engine, the web app and the benchmark never know which one they drive.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from robots.trajectory import JointTrajectory
from teleograsp.core.errors import ArmError, NotConnectedError


@dataclass(frozen=True)
class GripperState:
    """Gripper readout. ``width`` is the opening between the finger pads (m), ``force`` the
    drive force the gripper currently applies (N, >= 0), ``closed`` the last command."""

    width: float
    force: float
    closed: bool


@dataclass(frozen=True)
class ArmState:
    """Arm readout: joint positions q (6,) rad, velocities dq (6,) rad/s, TCP pose (4, 4)."""

    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    T_world_tcp: NDArray[np.float64]
    gripper: GripperState
    stamp: float


class Arm(abc.ABC):
    """A 6-DoF arm with a parallel gripper.

    Every motion command validates its target first (finite, within joint limits, reachable,
    inside the safety workspace) and raises a :class:`~teleograsp.core.errors.TeleograspError`
    subclass *before* any motion starts. ``stop()`` always works, from any thread.
    """

    @abc.abstractmethod
    def connect(self) -> None: ...

    @abc.abstractmethod
    def disconnect(self) -> None: ...

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def get_state(self) -> ArmState: ...

    def get_joint_positions(self) -> NDArray[np.float64]:
        return self.get_state().q

    def get_tcp_pose(self) -> NDArray[np.float64]:
        """``T_world_tcp`` (4, 4)."""
        return self.get_state().T_world_tcp

    @abc.abstractmethod
    def move_to_joints(self, q: Sequence[float] | NDArray, speed: float | None = None) -> None:
        """Move in joint space to ``q`` (6,), joint speed capped at ``speed`` rad/s."""

    @abc.abstractmethod
    def move_cartesian(self, waypoints: Sequence[NDArray], speed: float | None = None) -> None:
        """Move the TCP through the poses ``waypoints`` (each (4, 4) ``T_world_tcp``), TCP
        speed capped at ``speed`` m/s. The whole path is solved before any motion."""

    @abc.abstractmethod
    def follow_trajectory(self, trajectory: JointTrajectory) -> None:
        """Follow a timed joint trajectory (:mod:`robots.trajectory`) from its first knot,
        which must be where the arm is now (within a few mrad). The whole trajectory is checked
        (joint limits, speed cap, safety workspace) before any motion; returns when the arm has
        reached the last knot, or at once after :meth:`stop`."""

    def hold(self, duration: float) -> None:
        """Keep the current command (position and gripper) for ``duration`` seconds (the twin
        steps its physics for that long; a real arm waits)."""
        import time

        time.sleep(max(0.0, float(duration)))

    @abc.abstractmethod
    def set_gripper(self, width: float, force: float | None = None) -> GripperState:
        """Drive the gripper towards opening ``width`` (m) with at most ``force`` (N); returns
        the readout once it has stopped moving (on an object: the object's width)."""

    def open_gripper(self) -> GripperState:
        return self.set_gripper(1.0)

    def close_gripper(self, force: float | None = None) -> GripperState:
        return self.set_gripper(0.0, force)

    # --- servo streaming (live teleoperation) ---------------------------------------------
    def start_servo(self) -> None:
        """Start streaming joint targets from the current pose (:mod:`robots.servo`: a steady
        command rate, speed and acceleration caps, a watchdog that brakes to rest when targets
        stop). Any other motion command, or :meth:`stop`, ends the stream.

        Raises:
            ArmError: this arm does not stream.
        """
        raise ArmError(f"{type(self).__name__} does not stream joint targets")

    def servo_joints(self, q: Sequence[float] | NDArray) -> None:
        """New streaming target (6,) rad, checked (limits, workspace) before it is taken; the
        stream moves towards it under the caps. Returns at once.

        Raises:
            ArmError: no stream is running (:meth:`start_servo`; a Stop ends it).
        """
        raise ArmError(f"{type(self).__name__} does not stream joint targets")

    def stop_servo(self) -> None:
        """End the stream (the arm holds where the last command left it); no-op when none."""

    @property
    def servo_running(self) -> bool:
        """Whether a stream is running (False after a Stop or a stream fault)."""
        return False

    @abc.abstractmethod
    def stop(self) -> None:
        """Halt all motion at once (a running stream included)."""

    def __enter__(self) -> Arm:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            self.disconnect()


class FlagConnection:
    """``connect``/``disconnect``/``is_connected`` for an arm whose connection is a flag (the
    MuJoCo twin, the tests' fake arms): mix in before :class:`Arm`
    (``class MujocoArm(FlagConnection, Arm)``). A subclass with more to open extends
    ``connect`` and calls ``super().connect()`` last; motion and state call :meth:`_require`.
    """

    _connected: bool = False

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected

    def _require(self) -> None:
        """Refuse to go on unless connected.

        Raises:
            NotConnectedError: before :meth:`connect` or after :meth:`disconnect`.
        """
        if not self._connected:
            raise NotConnectedError(
                f"{type(self).__name__} used before connect() or after disconnect()")
