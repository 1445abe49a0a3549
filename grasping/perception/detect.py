"""The grasp pose control stage: one RGB-D frame -> detections with initial 4-DoF grasps."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from grasping.frame import RGBDFrame
from grasping.grasp import Grasp
from grasping.perception.geometric import GeometricSegmenter, GeometricSegmenterConfig
from grasping.perception.initial_grasp import (
    InitialGraspConfig,
    box_slices,
    initial_grasp,
    mask_points,
)
from grasping.perception.keypoints import compute_keypoints
from grasping.perception.plane import Plane, fit_table_plane
from grasping.perception.segmentation import Segmentation, Segmenter


@dataclass(frozen=True)
class DetectionConfig:
    """Settings of :func:`detect`.

    Attributes:
        segmenter: the default (geometric) segmenter's settings, used when none is passed.
        grasp: the initial grasp's settings.
        min_score: detections whose mask score is below this are dropped.
    """

    segmenter: GeometricSegmenterConfig = field(default_factory=GeometricSegmenterConfig)
    grasp: InitialGraspConfig = field(default_factory=InitialGraspConfig)
    min_score: float = 0.0


@dataclass(frozen=True)
class Detection:
    """One segmented object.

    Attributes:
        object_id: index of the detection in this frame.
        mask: (H, W) bool.
        box: (4,) ``x0, y0, x1, y1`` pixels.
        score: mask confidence in [0, 1].
        keypoints_uv: (5, 2) pixel key points (see :mod:`grasping.perception.keypoints`).
        keypoint_conf: (5,) their confidences (sum 1).
        points_camera: (N, 3) the mask's points with depth, camera frame.
        initial_grasp: the 4-DoF grasp, or None.
        rejection: why there is no initial grasp, when there is none.
        info: measurements (object height, extent, key points in the world), JSON-serialisable.
    """

    object_id: int
    mask: NDArray[np.bool_]
    box: NDArray[np.float64]
    score: float
    keypoints_uv: NDArray[np.float64]
    keypoint_conf: NDArray[np.float64]
    points_camera: NDArray[np.float64]
    initial_grasp: Grasp | None
    rejection: str | None
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no mask or points)."""
        return {
            "object_id": self.object_id, "box": self.box.tolist(), "score": self.score,
            "keypoints_uv": np.round(self.keypoints_uv, 2).tolist(),
            "keypoint_conf": np.round(self.keypoint_conf, 4).tolist(),
            "num_points": int(self.points_camera.shape[0]),
            "initial_grasp": None if self.initial_grasp is None else self.initial_grasp.to_dict(),
            "rejection": self.rejection, "info": self.info,
        }


@dataclass(frozen=True)
class DetectionResult:
    """All detections of one frame.

    Attributes:
        detections: one per segmented object (with or without a grasp).
        timings: seconds per stage: ``segmentation``, ``keypoints``, ``pose``, ``total``.
        reason: why nothing was found or no grasp exists, else None.
        plane: the table plane fitted to the frame (camera frame), if one was found.
    """

    detections: list[Detection]
    timings: dict[str, float]
    reason: str | None = None
    plane: Plane | None = None

    @property
    def grasps(self) -> list[Grasp]:
        """The initial grasps that were not rejected, best score first."""
        gs = [d.initial_grasp for d in self.detections if d.initial_grasp is not None]
        return sorted(gs, key=lambda g: -g.score)

    def to_dict(self) -> dict[str, Any]:
        return {"detections": [d.to_dict() for d in self.detections],
                "timings_ms": {k: 1000.0 * v for k, v in self.timings.items()},
                "reason": self.reason, "num_grasps": len(self.grasps)}


def _plane_of(seg: Segmentation, frame: RGBDFrame, cfg: DetectionConfig) -> Plane | None:
    """The plane the segmenter fitted, or a fit of our own (for segmenters that fit none)."""
    if "plane_normal_camera" in seg.info:
        return Plane(np.asarray(seg.info["plane_normal_camera"], float),
                     float(seg.info["plane_offset"]), float(seg.info["plane_inlier_fraction"]))
    return fit_table_plane(frame.depth, frame.intrinsics, cfg.segmenter.plane)


def detect(frame: RGBDFrame, segmenter: Segmenter | None = None,
           config: DetectionConfig | None = None) -> DetectionResult:
    """Segment ``frame`` and propose an initial grasp for every object.

    Args:
        frame: one RGB-D frame (the detection pose: camera about 0.45 m above the table).
        segmenter: defaults to :class:`GeometricSegmenter` with ``config.segmenter``.
        config: settings.

    Returns:
        The detections; with ``reason`` set when there is no object or no grasp at all.
    """
    cfg = config or DetectionConfig()
    seg_ = segmenter or GeometricSegmenter(cfg.segmenter)
    t0 = time.perf_counter()
    seg = seg_.segment(frame)
    t1 = time.perf_counter()
    timings = {"segmentation": t1 - t0, "keypoints": 0.0, "pose": 0.0}
    if len(seg) == 0:
        timings["total"] = t1 - t0
        return DetectionResult([], timings, seg.reason or "no objects found")
    plane = _plane_of(seg, frame, cfg)
    if plane is None:
        timings["total"] = time.perf_counter() - t0
        return DetectionResult([], timings, "no table plane found in the depth image")
    detections: list[Detection] = []
    t_kp = t_pose = 0.0
    for i in range(len(seg)):
        score = float(seg.scores[i])
        mask, box = seg.masks[i], seg.boxes[i]
        rs, cs = box_slices(box, frame.shape)
        if score < cfg.min_score or not mask[rs, cs].any():
            continue
        ta = time.perf_counter()
        assert seg.box_scores is not None
        kp = compute_keypoints(mask, box, score, float(seg.box_scores[i]))
        tb = time.perf_counter()
        oid = len(detections)
        points = mask_points(frame, mask, box)
        grasp, rejection, info = initial_grasp(frame, mask, box, kp, plane, oid, score, cfg.grasp,
                                               points)
        tc = time.perf_counter()
        t_kp += tb - ta
        t_pose += tc - tb
        detections.append(Detection(oid, mask, box, score, kp.uv, kp.conf, points, grasp,
                                    rejection, info))
    timings.update(keypoints=t_kp, pose=t_pose, total=time.perf_counter() - t0)
    reason = None
    if not detections:
        reason = "no detection above the score threshold"
    elif all(d.initial_grasp is None for d in detections):
        reason = "no graspable object: " + "; ".join(
            f"#{d.object_id}: {d.rejection}" for d in detections)
    return DetectionResult(detections, timings, reason, plane)
