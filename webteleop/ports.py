"""The small interfaces :class:`~webteleop.session.TeleopSession` is built on.

The session never imports MuJoCo, mink, the perception stack or viser: it receives objects that
satisfy these protocols (and the arm's :class:`robots.camera.Camera` and
:class:`robots.kinematics.Kinematics`). :mod:`webteleop.wiring` builds the real ones (the
MuJoCo twin, mink IK, the wrist and user cameras, the grasp engine and the demonstration
library); tests may pass small fakes where a real part is not the point of the test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from grasping.search import Searcher, SearchResult  # noqa: F401 - re-exported here
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.grasp import Grasp


class DetectionLike(Protocol):
    """One detected object (``grasping.perception.Detection``)."""

    @property
    def object_id(self) -> int: ...
    @property
    def mask(self) -> NDArray[np.bool_]: ...
    @property
    def score(self) -> float: ...
    @property
    def points_camera(self) -> NDArray[np.float64]: ...
    @property
    def initial_grasp(self) -> Grasp | None: ...





@dataclass(frozen=True)
class RecordedWaypoint:
    """One recorded point of a demonstration trajectory.

    Attributes:
        T_world_tcp: (4, 4) TCP pose.
        gripper_closed: gripper command at this waypoint.
        stamp: wall-clock time of recording (s).
        q: (6,) joint configuration the IK preview found for it (rad).
    """

    T_world_tcp: NDArray[np.float64]
    gripper_closed: bool
    stamp: float
    q: NDArray[np.float64]


@dataclass(frozen=True)
class DemoDraft:
    """Everything the session knows when the operator presses Save demonstration.

    Attributes:
        label: the object kind the operator named.
        frame: the RGB-D frame captured at the start (detection) pose.
        mask: (H, W) bool mask of the selected object in ``frame``.
        points_camera: (N, 3) the object's points, camera frame.
        waypoints: the recorded trajectory, start pose to grasp pose.
        initial_grasp: the grasp the system had proposed for the object, if any.
        object_id: index of the selected detection.
        operator: who recorded it (client id or ``"script"``).
    """

    label: str
    frame: RGBDFrame
    mask: NDArray[np.bool_]
    points_camera: NDArray[np.float64]
    waypoints: tuple[RecordedWaypoint, ...]
    initial_grasp: Grasp | None
    object_id: int
    operator: str = "script"
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class DemoEntry:
    """One line of the panel's demonstration list."""

    name: str
    label: str
    num_waypoints: int
    object_id: int | None = None


class DemoStore(Protocol):
    """Where Save demonstration writes (``grasping.demos.DemoLibrary`` behind an adapter)."""

    def add(self, draft: DemoDraft) -> str:
        """Persist ``draft``; returns the new demonstration's name."""
        ...

    def entries(self) -> list[DemoEntry]: ...

    def remove(self, name: str) -> None: ...

    @property
    def location(self) -> str | None:
        """Where demonstrations persist (a folder), or None when kept in memory only."""
        ...
