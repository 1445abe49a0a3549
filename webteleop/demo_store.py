"""Save demonstration: the session's :class:`~webteleop.ports.DemoDraft` becomes a
:class:`grasping.demos.Demonstration` in a :class:`grasping.demos.DemoLibrary` (the paper's
record: the object's cloud and the RGB-D frame at the start pose, the waypoints with gripper
openings and time stamps, the label; the last waypoint fine-tuned against the object)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from grasping.demos import DemoLibrary, Demonstration
from robots.xarm6 import constants as C
from webteleop.ports import DemoDraft, DemoEntry


def demonstration_from_draft(draft: DemoDraft) -> Demonstration:
    """The :class:`Demonstration` of a draft (gripper closed = 0 m opening, open = full stroke).

    Raises:
        InvalidInputError: a malformed label, cloud or waypoint (the message names it).
    """
    W = np.stack([wp.T_world_tcp for wp in draft.waypoints])
    g = np.array([0.0 if wp.gripper_closed else C.GRIPPER_STROKE for wp in draft.waypoints])
    ts = np.array([wp.stamp for wp in draft.waypoints], dtype=np.float64)
    ts = np.maximum.accumulate(ts)  # wall clock may step back; the record needs monotone stamps
    return Demonstration.record(
        draft.label, draft.points_camera, draft.frame.T_world_camera, W, gripper=g,
        timestamps=ts, frame=draft.frame, initial_grasp=draft.initial_grasp,
        operator=draft.operator,
        info={"source": "webteleop", "object_id": int(draft.object_id),
              "joints": [wp.q.tolist() for wp in draft.waypoints], **draft.info})


class LibraryDemoStore:
    """:class:`~webteleop.ports.DemoStore` over a :class:`DemoLibrary` (thread-safe).

    Args:
        library: an open library, or a folder to open (``--demos DIR``), or None for memory.
    """

    def __init__(self, library: DemoLibrary | str | Path | None = None) -> None:
        self.library = library if isinstance(library, DemoLibrary) else DemoLibrary(library)
        self._lock = threading.Lock()

    def add(self, draft: DemoDraft) -> str:
        demo = demonstration_from_draft(draft)
        with self._lock:
            stored = self.library.add(demo)
        assert stored.demo_id is not None
        return stored.demo_id

    def entries(self) -> list[DemoEntry]:
        with self._lock:
            demos = self.library.list()
        out = []
        for d in demos:
            oid = d.info.get("object_id") if isinstance(d.info, dict) else None
            out.append(DemoEntry(d.demo_id or "?", d.label, d.num_waypoints,
                                 int(oid) if isinstance(oid, int) else None))
        return out

    @property
    def location(self) -> str | None:
        root = self.library.root
        return None if root is None else str(root)

    def remove(self, name: str) -> None:
        with self._lock:
            self.library.remove(name)

    def get(self, name: str) -> Demonstration:
        with self._lock:
            return self.library.get(name)
