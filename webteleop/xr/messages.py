"""Server -> page messages built from a :class:`~webteleop.session.TeleopSession`'s state (see
``docs/webxr.md``): poses as ``{"position": [x, y, z], "wxyz": [w, x, y, z]}`` in the world
(robot base) frame, metres; and the binary point-cloud frame."""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.transforms import R_to_quat_wxyz
from webteleop.xr.armview import ArmGeometry

if TYPE_CHECKING:
    from webteleop.session import TeleopSession

CLOUD_MAGIC = b"PC01"
"""Binary cloud frame: ``CLOUD_MAGIC``, ``uint32 N``, ``float32[N*3]`` world points (m),
``uint8[N*3]`` RGB colours (little-endian)."""

SESSION_KIND_TO_MESSAGE: dict[str, str] = {
    "target": "preview", "preview": "preview", "gripper": "preview", "mode": "preview",
    "waypoints": "waypoints", "detections": "grasps", "selection": "grasps",
    "status": "status", "busy": "state", "control": "state", "demos": "state", "arm": "arm",
    "live": "state",
}


def pose_dict(T: NDArray[np.float64]) -> dict[str, list[float]]:
    """A (4, 4) transform as the protocol's pose object."""
    return {"position": np.round(T[:3, 3], 6).tolist(),
            "wxyz": np.round(R_to_quat_wxyz(T[:3, :3]), 6).tolist()}


def preview(session: TeleopSession, arm: ArmGeometry, seq: int | None) -> dict[str, Any]:
    q = session.q_preview
    return {"type": "preview", "seq": seq, "target": pose_dict(session.T_target),
            "target_ok": session.target_ok, "q": np.round(q, 6).tolist(),
            "gripper_closed": session.gripper_closed,
            "preview_gripper_closed": session.preview_gripper_closed,
            "follow_mode": session.follow_mode,
            "meshes": np.round(arm.poses(q, session.preview_gripper_closed), 5).tolist()}


def arm_state(session: TeleopSession, arm: ArmGeometry) -> dict[str, Any] | None:
    """The real (or twin) arm's state, or None when it cannot be read."""
    try:
        st = session.arm.get_state()
    except Exception:  # the arm went away: the page keeps the last pose
        return None
    from robots.xarm6.model import drive_from_width

    q = np.asarray(st.q, dtype=np.float64)[:6]
    drive = drive_from_width(float(st.gripper.width))
    return {"type": "arm", "q": np.round(q, 6).tolist(),
            "gripper_width": round(float(st.gripper.width), 5),
            "meshes": np.round(arm.poses_at_drive(q, drive), 5).tolist()}


def waypoints(session: TeleopSession) -> dict[str, Any]:
    return {"type": "waypoints",
            "items": [{**pose_dict(w.T_world_tcp), "gripper_closed": w.gripper_closed}
                      for w in session.waypoints]}


def grasps(session: TeleopSession) -> dict[str, Any]:
    return {"type": "grasps", "selected": session.selected, "objects": len(session.detections),
            "items": [{**pose_dict(g.T_world_tcp), "width": round(float(g.width), 5),
                       "score": round(float(g.score), 5), "object_id": int(g.object_id),
                       "provenance": str(g.provenance)} for g in session.grasps]}


def status(session: TeleopSession) -> dict[str, Any]:
    text = session.status
    level = next((ln.level for ln in reversed(session.log_lines(50)) if ln.message == text),
                 "info")
    return {"type": "status", "message": text, "level": level}


def state(session: TeleopSession, client_id: str) -> dict[str, Any]:
    ctl = session.control
    return {"type": "state", "busy": session.busy, "holder": ctl.holder,
            "you": ctl.holder == client_id,
            "needs_token": ctl.token is not None and not ctl.is_authenticated(client_id),
            "authenticated": ctl.is_authenticated(client_id),
            "follow_mode": session.follow_mode, "waypoints": len(session.waypoints),
            "demos": len(session.demo_entries()), "live": session.live}


def cloud_frame(points: NDArray[np.float32], colours: NDArray[np.uint8]) -> bytes:
    """Pack (N, 3) world points (m) and (N, 3) RGB colours as a binary cloud frame."""
    p = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    c = np.ascontiguousarray(colours, dtype=np.uint8).reshape(-1, 3)
    if len(p) != len(c):
        from teleograsp.core.errors import InvalidInputError

        raise InvalidInputError(f"cloud has {len(p)} points but {len(c)} colours")
    return CLOUD_MAGIC + struct.pack("<I", len(p)) + p.tobytes() + c.tobytes()
