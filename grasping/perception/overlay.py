"""Overlay image of a detection result: masks, key points and grasp rectangles."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from grasping.perception.detect import DetectionResult
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame

_PALETTE = np.array([
    [230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48],
    [145, 30, 180], [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212],
], np.uint8)


def _project(frame: RGBDFrame, p_world: NDArray) -> NDArray[np.float64]:
    """World points (N, 3) -> pixels (N, 2)."""
    T_camera_world = np.linalg.inv(frame.T_world_camera)
    p = np.asarray(p_world, float) @ T_camera_world[:3, :3].T + T_camera_world[:3, 3]
    return frame.intrinsics.project(p, z_min=1e-6)


def render_overlay(frame: RGBDFrame, result: DetectionResult, alpha: float = 0.45
                   ) -> NDArray[np.uint8]:
    """Draw the result on the frame's colour image.

    Masks are tinted, key points drawn as dots (size by confidence; the centre of mass ringed),
    each grasp as the rectangle the open fingers sweep (long side = opening width) with a line
    along the closing axis; rejected detections are labelled with an ``x``.

    Returns:
        (H, W, 3) uint8 RGB image.
    """
    img = frame.rgb.astype(np.float32).copy()
    for d in result.detections:
        colour = _PALETTE[d.object_id % len(_PALETTE)].astype(np.float32)
        img[d.mask] = (1 - alpha) * img[d.mask] + alpha * colour
    out = np.clip(img, 0, 255).astype(np.uint8)
    for d in result.detections:
        colour = tuple(int(c) for c in _PALETTE[d.object_id % len(_PALETTE)])
        x0, y0, x1, y1 = (int(v) for v in d.box)
        cv2.rectangle(out, (x0, y0), (x1 - 1, y1 - 1), colour, 1)
        for j, ((u, v), c) in enumerate(zip(d.keypoints_uv, d.keypoint_conf)):
            r = 2 + int(round(6 * c))
            cv2.circle(out, (int(round(u)), int(round(v))), r, (255, 255, 255), -1)
            cv2.circle(out, (int(round(u)), int(round(v))), r, (0, 0, 0), 2 if j == 0 else 1)
        g = d.initial_grasp
        if g is None:
            cv2.putText(out, f"x{d.object_id}", (x0, max(10, y0 - 3)), cv2.FONT_HERSHEY_SIMPLEX,
                        0.4, (255, 0, 0), 1, cv2.LINE_AA)
            continue
        T = g.T_world_tcp
        c, xa, ya = T[:3, 3], T[:3, 0], T[:3, 1]
        half_w, half_f = g.width / 2.0, 0.01  # finger pad half length 1 cm
        corners = np.array([c + sx * half_w * xa + sy * half_f * ya
                            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        px = np.round(_project(frame, corners)).astype(np.int32)
        cv2.polylines(out, [px.reshape(-1, 1, 2)], True, (0, 255, 0), 2, cv2.LINE_AA)
        ends = np.round(_project(frame, np.array([c - half_w * xa, c + half_w * xa]))).astype(int)
        cv2.line(out, tuple(ends[0]), tuple(ends[1]), (0, 255, 0), 1, cv2.LINE_AA)
        cv2.putText(out, f"{d.object_id}:{g.score:.2f}", (x0, max(10, y0 - 3)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def save_overlay(path: str | Path, frame: RGBDFrame, result: DetectionResult) -> Path:
    """Render the overlay and write it as a PNG; returns the path. No folder is created.

    Raises:
        InvalidInputError: the path's folder does not exist, it is not a ``.png``, or the
            image cannot be written there.
    """
    path = check_image_path(path)
    try:
        ok = cv2.imwrite(str(path), render_overlay(frame, result)[..., ::-1])
    except cv2.error as e:
        raise InvalidInputError(f"{path}: cannot write the overlay ({e})") from None
    if not ok:
        raise InvalidInputError(f"{path}: cannot write the overlay there")
    return path


def check_image_path(path: str | Path) -> Path:
    """``path`` if a PNG can be written there: a ``.png`` name in an existing, writable folder
    (checked before any work; no folder is ever created).

    Raises:
        InvalidInputError: naming what is wrong with ``path``.
    """
    import os

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidInputError(f"{path}: the overlay is a PNG image; give a file name ending "
                                "in .png")
    if path.is_dir():
        raise InvalidInputError(f"{path}: is a folder; give a file name ending in .png")
    folder = path.parent
    if not folder.is_dir():
        raise InvalidInputError(f"{path}: the folder {folder} does not exist (it is not "
                                "created)")
    if not os.access(folder, os.W_OK):
        raise InvalidInputError(f"{path}: the folder {folder} is not writable")
    return path
