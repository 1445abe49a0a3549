"""Detections on the wire: what a remote Search needs to show the objects it found.

Each detection's mask travels bit-packed (``np.packbits``), its points as float32; the rest
(box, score, key points, initial grasp, rejection, info) in the JSON header. Decoded, they are
perception :class:`~grasping.perception.detect.Detection` s again.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.perception.detect import Detection
from robots.server import codec


def _arr(d: Any, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
    v = getattr(d, name, None)
    return np.zeros(shape) if v is None else np.asarray(v, dtype=np.float64)


def encode_detections(dets: list[Any]) -> tuple[list[dict[str, Any]], dict[str, NDArray]]:
    """Detections -> (header entries, arrays ``mask<i>`` packed bits, ``points<i>`` float32)."""
    entries, arrays = [], {}
    for i, d in enumerate(dets):
        mask = np.asarray(d.mask, dtype=bool)
        g = getattr(d, "initial_grasp", None)
        entries.append({
            "object_id": int(d.object_id), "mask_shape": list(mask.shape),
            "box": _arr(d, "box", (4,)).tolist(), "score": float(d.score),
            "keypoints_uv": _arr(d, "keypoints_uv", (5, 2)).tolist(),
            "keypoint_conf": _arr(d, "keypoint_conf", (5,)).tolist(),
            "initial_grasp": None if g is None else codec.grasp_to_dict(g),
            "rejection": getattr(d, "rejection", None), "info": getattr(d, "info", {}) or {}})
        arrays[f"mask{i}"] = np.packbits(mask.reshape(-1))
        arrays[f"points{i}"] = _arr(d, "points_camera", (0, 3)).astype(np.float32)
    return entries, arrays


def decode_detections(entries: list[dict[str, Any]],
                      arrays: dict[str, NDArray]) -> list[Detection]:
    """The inverse of :func:`encode_detections`: perception :class:`Detection` s again."""
    out = []
    for i, e in enumerate(entries):
        shape = tuple(e["mask_shape"])
        bits = np.unpackbits(arrays[f"mask{i}"], count=int(np.prod(shape)))
        g = e.get("initial_grasp")
        grasp = None if g is None else codec.grasp_from_dict(g)
        out.append(Detection(
            int(e["object_id"]), bits.astype(bool).reshape(shape), np.asarray(e["box"]),
            float(e["score"]), np.asarray(e["keypoints_uv"]), np.asarray(e["keypoint_conf"]),
            arrays[f"points{i}"].astype(np.float64), grasp, e.get("rejection"),
            dict(e.get("info", {}))))
    return out
