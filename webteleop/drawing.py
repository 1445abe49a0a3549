"""Geometry and images the app draws: a gripper mesh in the TCP frame, grasp colours, a
downsampled coloured point cloud from an RGB-D frame, and the segmentation overlay."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import trimesh
from numpy.typing import NDArray

from robots.xarm6 import constants as C
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.transforms import make_T

# Initial grasps orange, demonstration-adjusted ones green (pseudo) / blue (demonstrated), as
# the paper's figure tells them apart; baselines grey.
GRASP_COLOURS: dict[str, tuple[int, int, int]] = {
    "initial": (255, 150, 30),
    "pseudo": (40, 200, 80),
    "demonstrated": (40, 120, 255),
    "orientation-only": (160, 90, 230),
    "manual": (230, 230, 60),
}
DEFAULT_GRASP_COLOUR = (150, 150, 150)
MASK_COLOURS = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200],
                         [245, 130, 48], [145, 30, 180], [70, 240, 240], [240, 50, 230],
                         [210, 245, 60], [250, 190, 212]], dtype=np.uint8)


def grasp_colour(provenance: str) -> tuple[int, int, int]:
    return GRASP_COLOURS.get(provenance, DEFAULT_GRASP_COLOUR)


def gripper_mesh(width: float = C.GRIPPER_STROKE) -> trimesh.Trimesh:
    """A simple parallel gripper in the TCP frame: the fingertips around the origin, the
    fingers along the closing axis x at +-``width``/2, palm and stem back along -z."""
    w = float(np.clip(width, 0.0, C.GRIPPER_STROKE))
    t = 0.008  # finger thickness
    parts = []
    for side in (-1.0, 1.0):
        finger = trimesh.creation.box((t, 0.02, 0.055))
        finger.apply_transform(make_T(t=[side * (w / 2 + t / 2), 0.0, -0.0225]))
        parts.append(finger)
    palm = trimesh.creation.box((w + 2 * t, 0.03, 0.02))
    palm.apply_transform(make_T(t=[0.0, 0.0, -0.06]))
    stem = trimesh.creation.box((0.03, 0.03, 0.06))
    stem.apply_transform(make_T(t=[0.0, 0.0, -0.10]))
    mesh = trimesh.util.concatenate([*parts, palm, stem])
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def cloud_from_frame(frame: RGBDFrame, max_points: int, rng: np.random.Generator
                     ) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
    """At most ``max_points`` valid pixels of ``frame`` as world points (N, 3) float32 with
    their colours (N, 3) uint8 (a uniform random subset when there are more)."""
    v, u = np.nonzero(frame.valid)
    if v.size > max_points > 0:
        keep = rng.choice(v.size, size=max_points, replace=False)
        keep.sort()
        v, u = v[keep], u[keep]
    z = frame.depth[v, u]
    p_cam = frame.deproject(u, v, z)
    T = frame.T_world_camera
    p_world = p_cam @ T[:3, :3].T + T[:3, 3]
    return p_world.astype(np.float32), frame.rgb[v, u]


def overlay_masks(rgb: NDArray[np.uint8], masks: Sequence[NDArray[np.bool_]],
                  selected: int | None = None, alpha: float = 0.45) -> NDArray[np.uint8]:
    """``rgb`` (H, W, 3) with each mask tinted in its own colour; the selected one stronger
    and outlined."""
    out = rgb.astype(np.float32).copy()
    for i, m in enumerate(masks):
        m = np.asarray(m, dtype=bool)
        if m.shape != rgb.shape[:2]:
            continue
        a = 0.7 if i == selected else alpha
        out[m] = (1 - a) * out[m] + a * MASK_COLOURS[i % len(MASK_COLOURS)]
        if i == selected:
            inner = np.roll(m, 1, 0) & np.roll(m, -1, 0) & np.roll(m, 1, 1) & np.roll(m, -1, 1)
            edge = m & ~inner
            out[edge] = (255, 255, 255)
    return np.clip(out, 0, 255).astype(np.uint8)


def line_segments(points: NDArray) -> NDArray[np.float32]:
    """Consecutive points (N, 3) as segments (N-1, 2, 3)."""
    p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


def clip_text(text: str, limit: int = 200) -> str:
    """``text`` cut to ``limit`` characters with an ellipsis saying how much was left out."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}… ({len(text) - limit} more characters)"


def mask_centre(mask: NDArray[np.bool_]) -> tuple[int, int] | None:
    """Pixel (u, v) of a mask's centre of mass, or None for an empty mask."""
    v, u = np.nonzero(np.asarray(mask, dtype=bool))
    if v.size == 0:
        return None
    return int(round(float(u.mean()))), int(round(float(v.mean())))


def label_objects(rgb: NDArray[np.uint8], masks: Sequence[NDArray[np.bool_]],
                  selected: int | None = None) -> NDArray[np.uint8]:
    """``rgb`` (H, W, 3) with each object's index written at its mask's centre (the selected
    one in a white box), the numbers the panel's Object list uses."""
    import cv2

    out = np.ascontiguousarray(rgb.copy())
    scale = max(out.shape[0] / 480.0, 0.5)
    for i, m in enumerate(masks):
        c = mask_centre(m) if np.asarray(m).shape == rgb.shape[:2] else None
        if c is None:
            continue
        text = str(i)
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 1.2 * scale, 2)
        org = (c[0] - tw // 2, c[1] + th // 2)
        if i == selected:
            cv2.rectangle(out, (org[0] - 6, org[1] - th - 6), (org[0] + tw + 6, org[1] + 6),
                          (255, 255, 255), -1)
            cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, 1.2 * scale, (0, 0, 0), 2,
                        cv2.LINE_AA)
        else:
            cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, 1.2 * scale, (0, 0, 0), 5,
                        cv2.LINE_AA)
            cv2.putText(out, text, org, cv2.FONT_HERSHEY_SIMPLEX, 1.2 * scale, (255, 255, 255),
                        2, cv2.LINE_AA)
    return out
