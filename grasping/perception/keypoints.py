"""The paper's five key points per mask, with confidences that sum to one.

For a mask with confidence ``c_m`` and box confidence ``c_b`` (both in [0, 1]):

====  ===============================================  ===============================
 #    point                                            confidence
====  ===============================================  ===============================
 0    centre of mass of the mask                       ``c_m / 2``
 1    the mask pixel nearest the box centre            ``c_b / 2``
 2-4  three points on the mask's outline               ``(1 - c_m / 2 - c_b / 2) / 3``
====  ===============================================  ===============================

The five sum to one exactly (the outline points share what the first two leave), so a
confident mask puts its weight on the centre and an unsure one spreads it over the outline.

The paper does not say which outline points it takes; we take the two outline points where the
line through the centre of mass along the minimum-area rectangle's *short* side leaves the mask
(where the fingers touch) and the outline point farthest along the *long* side, so the key points
also span the grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from teleograsp.core.errors import InvalidInputError


@dataclass(frozen=True)
class KeyPoints:
    """Key points of one mask.

    Attributes:
        uv: (5, 2) float64 pixel coordinates (u = column, v = row), in the order of the table in
            the module docstring.
        conf: (5,) float64 confidences, summing to one.
        rect_center_uv: (2,) centre of the minimum-area rectangle (pixels).
        rect_size: (2,) its (long, short) side lengths in pixels.
        short_axis_uv: (2,) unit vector along its short side (the closing direction), image frame.
    """

    uv: NDArray[np.float64]
    conf: NDArray[np.float64]
    rect_center_uv: NDArray[np.float64]
    rect_size: NDArray[np.float64]
    short_axis_uv: NDArray[np.float64]


def keypoint_confidences(mask_conf: float, box_conf: float) -> NDArray[np.float64]:
    """The five confidences (5,) from a mask and a box confidence, each clipped to [0, 1]."""
    cm = float(np.clip(mask_conf, 0.0, 1.0))
    cb = float(np.clip(box_conf, 0.0, 1.0))
    rest = (1.0 - 0.5 * cm - 0.5 * cb) / 3.0
    return np.array([0.5 * cm, 0.5 * cb, rest, rest, rest])


def min_area_rect_axes(points_uv: NDArray) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                    NDArray[np.float64]]:
    """Minimum-area rectangle of 2-D points (N, 2).

    Returns:
        centre (2,), sizes (long, short) (2,), and the unit short-side direction (2,).
    """
    pts = np.ascontiguousarray(points_uv, dtype=np.float32).reshape(-1, 2)
    (cx, cy), (w, h), ang = cv2.minAreaRect(pts)
    a = np.deg2rad(ang)
    axis_w = np.array([np.cos(a), np.sin(a)])  # direction of the side of length w
    axis_h = np.array([-np.sin(a), np.cos(a)])
    if w <= h:
        return np.array([cx, cy]), np.array([h, w], float), axis_w
    return np.array([cx, cy]), np.array([w, h], float), axis_h


def compute_keypoints(mask: NDArray[np.bool_], box: NDArray, mask_conf: float,
                      box_conf: float) -> KeyPoints:
    """Five key points of a mask.

    Args:
        mask: (H, W) bool, non-empty.
        box: (4,) ``x0, y0, x1, y1`` box of the detection.
        mask_conf: the mask's confidence in [0, 1].
        box_conf: the box's confidence in [0, 1].

    Raises:
        InvalidInputError: the mask is empty.
    """
    x0, y0, x1, y1 = (int(v) for v in np.asarray(box, dtype=np.float64).reshape(4))
    h, w = mask.shape
    x0, y0 = max(0, x0), max(0, y0)
    x1, y1 = min(w, max(x1, x0 + 1)), min(h, max(y1, y0 + 1))
    crop = np.ascontiguousarray(mask[y0:y1, x0:x1]).view(np.uint8)
    m = cv2.moments(crop, binaryImage=True)
    if m["m00"] <= 0:
        raise InvalidInputError("key points of an empty mask")
    com = np.array([m["m10"] / m["m00"] + x0, m["m01"] / m["m00"] + y0])
    contours, hier = cv2.findContours(crop, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    outer = [c.reshape(-1, 2) for c, h_ in zip(contours, hier[0]) if h_[3] < 0]
    outline = np.concatenate(outer).astype(np.float64) + (x0, y0)
    # The rectangle around the outer outline (hull of the mask), centred on the centre of mass.
    rect_c, rect_size, short = min_area_rect_axes(outline)
    long_ = np.array([-short[1], short[0]])
    # 1: the mask pixel nearest the box centre: the centre itself when it lies in the mask,
    # else a point of the boundary, holes included (the nearest pixel of a region to a point
    # outside it is on its boundary).
    box_c = np.array([(x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0])
    ci, cj = int(round(box_c[1])) - y0, int(round(box_c[0])) - x0
    if 0 <= ci < crop.shape[0] and 0 <= cj < crop.shape[1] and crop[ci, cj]:
        near = np.array([cj + x0, ci + y0], float)
    else:
        boundary = (np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.float64)
                    + (x0, y0))
        j = int(np.argmin(((boundary - box_c) ** 2).sum(axis=1)))
        near = boundary[j].copy()
    # 2, 3: outline points on either side along the short axis, near the line through the COM;
    # 4: the outline point farthest along the long axis.
    rel = outline - com
    along_s = rel @ short
    along_l = rel @ long_
    band = np.abs(along_l) <= max(1.5, 0.1 * rect_size[0])
    cand = np.flatnonzero(band) if band.any() else np.arange(outline.shape[0])
    p_pos = outline[cand[np.argmax(along_s[cand])]]
    p_neg = outline[cand[np.argmin(along_s[cand])]]
    p_far = outline[int(np.argmax(along_l))]
    uv = np.stack([com, near, p_pos, p_neg, p_far])
    return KeyPoints(uv, keypoint_confidences(mask_conf, box_conf), rect_c, rect_size, short)
