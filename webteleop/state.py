"""The value types of :class:`~webteleop.session.TeleopSession`: its settings, the events it
announces, its log lines and the outcome of a gizmo update."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from grasping.planning.planner import PickConfig
from robots.xarm6 import constants as C
from robots.xarm6.safety import DEFAULT_WORKSPACE, Workspace
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp
from webteleop.ports import RecordedWaypoint

FollowMode = Literal["position", "pose"]
FOLLOW_MODES: tuple[str, ...] = ("position", "pose")


@dataclass(frozen=True)
class SessionConfig:
    """Settings of a session.

    Attributes:
        workspace: the safety box the gizmo is clamped into.
        detection_xy: (x, y) world point (m) the detection pose looks down on.
        detection_height: camera height above the table at the detection pose (m).
        pick: the pick sequence's settings (the same as the benchmark's: one pick path).
        second_looks: most extra pictures Search takes over objects the image border cuts or
            with too few depth points (0: none), as the benchmark does.
        pos_tol / rot_tol: IK result accepted within these (m, rad).
        max_waypoints: the most waypoints a trajectory may hold.
        simulate_steps: interpolation steps per segment for Simulate all.
        simulate_rate_hz: playback rate of Simulate all (0 = as fast as possible).
        joint_speed: joint speed of Initialize and of a recorded trajectory's playback (rad/s).
    """

    workspace: Workspace = DEFAULT_WORKSPACE
    detection_xy: tuple[float, float] = C.DETECTION_CAMERA_XY
    detection_height: float = C.DETECTION_HEIGHT
    pick: PickConfig = field(default_factory=PickConfig)
    second_looks: int = 2
    pos_tol: float = 0.003
    rot_tol: float = 0.03
    max_waypoints: int = 32
    simulate_steps: int = 15
    simulate_rate_hz: float = 30.0
    joint_speed: float = 1.5


EventKind = Literal["target", "preview", "gripper", "mode", "waypoints", "detections",
                    "selection", "demos", "busy", "status", "arm", "control", "refused", "live",
                    "executed", "wrist"]
"""What changed (:attr:`SessionEvent.kind`)."""


@dataclass(frozen=True)
class SessionEvent:
    """A state change. ``kind``: see :data:`EventKind` (``refused`` and ``control`` concern one
    client; ``live``: live teleoperation started or ended; ``executed``: an Execute ended, its
    result in the state; ``wrist``: the app's own, a fresh wrist picture). ``source``: the
    client that caused it (or None)."""

    kind: EventKind
    source: str | None = None
    message: str = ""


@dataclass(frozen=True)
class LogLine:
    """One line of the session's history: when (wall clock, s), how it went, what, which
    client caused it (None: the server itself) and whether it was told to that client alone
    (``private``: a viewer's refused action, a wrong token)."""

    stamp: float
    level: Literal["info", "refused", "error"]
    message: str
    source: str | None = None
    private: bool = False


@dataclass(frozen=True)
class PreviewUpdate:
    """Result of a gizmo update: whether the preview moved, and why not."""

    accepted: bool
    T_world_tcp: NDArray[np.float64]
    q: NDArray[np.float64]
    clamped: bool
    reason: str | None = None


@dataclass
class _State:
    T_target: NDArray[np.float64]
    q_preview: NDArray[np.float64]
    target_ok: bool = True
    follow_mode: str = "pose"
    R_fixed: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    gripper_closed: bool = False
    preview_gripper_closed: bool = False
    waypoints: list[RecordedWaypoint] = field(default_factory=list)
    playback_index: int = 0
    frame: RGBDFrame | None = None
    detections: list[Any] = field(default_factory=list)
    grasps: list[Grasp] = field(default_factory=list)
    selected: int | None = None
    busy: str | None = None
    last_pick: Any = None  # grasping.planning.pick.PickResult of the last Execute
    last_pick_what: str = ""  # what that Execute ran (describe_grasp / "your N waypoints")
    last_execute: str = ""  # one line: what the last Execute ran and how it went ("": none)
    target_note: str = ""  # why the gizmo target is not where it was dragged (clamped), if so
    status: str = "ready"
