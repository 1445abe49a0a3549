"""Configuration of the real xArm6 driver (a typed dataclass; it is also the CLI)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robots.xarm6 import constants as C
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.errors import InvalidInputError

# The SDK's gripper units: 0 (closed) .. 850 (open) = 0 .. 85 mm.
GRIPPER_UNITS_OPEN = 850
GRIPPER_MODELS = ("g1", "g2")
G2_STROKE_MM = 84.0  # set_gripper_g2_position's range (mm)


@dataclass(frozen=True)
class XArm6RealConfig:
    """Settings of :class:`~robots.xarm6.real.driver.XArm6Real`.

    Attributes:
        ip: the controller's address (the control box's Ethernet port).
        workspace: the safety box and table plane the TCP may not leave (shared with the twin).
        max_joint_speed: joint speed cap (rad/s), at most the workspace's cap.
        joint_acc: joint acceleration used for every joint move (rad/s^2).
        max_joint_acc: cap on ``joint_acc`` (rad/s^2).
        max_tcp_speed: TCP speed cap (m/s), at most the workspace's cap.
        tcp_acc: TCP acceleration for Cartesian moves (m/s^2).
        max_tcp_acc: cap on ``tcp_acc`` (m/s^2).
        move_timeout: seconds a blocking move may take before the driver stops the arm.
        servo_rate_hz: servo streaming rate (``set_servo_angle_j`` in mode 1).
        servo_watchdog_s: if no new servo target arrives for this long the stream brakes to rest
            (at ``joint_acc``, the stream's acceleration cap) and holds.
        servo_stall_s: a ``set_servo_angle_j`` slower than this counts as a stall.
        servo_max_stalls: this many stalls in a row stop the stream and the arm.
        servo_max_missed: this many failed servo commands in a row stop the stream and the arm.
        gripper_speed: xArm Gripper speed (r/min, the SDK's unit, 1..5000).
        gripper_model: ``"g1"`` (the xArm Gripper) or ``"g2"`` (the xArm Gripper G2). The SDK
            sets and reports a grip force only for the G2 (``set_gripper_g2_position(force=)``,
            1..100 % of ``gripper_max_force``); see :meth:`XArm6Real.set_gripper`.
        gripper_g2_speed: G2 finger speed (mm/s, the SDK's unit, 15..225).
        gripper_max_force: grip force (N) at 100 % on the G2 (and the G1's rated force).
        gripper_timeout: seconds to wait for the gripper to stop.
        clean_errors_on_connect: clear stale errors/warnings at connect instead of refusing.
        zero_tcp_offset: set the controller's TCP offset to zero at connect, so the SDK reports
            flange poses and the driver applies ``T_LINK6_TCP`` itself (one TCP for twin and real).
        path_check_samples: joint-space path samples checked against the workspace per move.
        T_world_base: (4, 4) pose of the controller's base frame in the world (identity: the
            world is the robot base).
    """

    ip: str = "192.168.1.222"
    workspace: Workspace = DEFAULT_WORKSPACE
    max_joint_speed: float = C.JOINT_SPEED_LIMIT
    joint_acc: float = 3.0
    max_joint_acc: float = 10.0
    max_tcp_speed: float = 0.5
    tcp_acc: float = 1.0
    max_tcp_acc: float = 2.0
    move_timeout: float = 30.0
    servo_rate_hz: float = 100.0
    servo_watchdog_s: float = 0.25
    servo_stall_s: float = 0.1
    servo_max_stalls: int = 5
    servo_max_missed: int = 3
    gripper_speed: float = 3000.0
    gripper_timeout: float = 5.0
    gripper_model: str = "g1"
    gripper_g2_speed: float = 100.0
    gripper_max_force: float = C.GRIPPER_MAX_FORCE
    clean_errors_on_connect: bool = False
    zero_tcp_offset: bool = True
    path_check_samples: int = 20
    T_world_base: tuple[tuple[float, ...], ...] = field(
        default_factory=lambda: tuple(tuple(r) for r in np.eye(4).tolist()))

    def __post_init__(self) -> None:
        if self.gripper_model not in GRIPPER_MODELS:
            raise InvalidInputError(f"gripper_model must be one of {GRIPPER_MODELS}, got "
                                    f"{self.gripper_model!r}")
        if not (np.isfinite(self.gripper_max_force) and self.gripper_max_force > 0):
            raise InvalidInputError(f"gripper_max_force must be positive, got "
                                    f"{self.gripper_max_force}")
