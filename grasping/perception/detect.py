"""The grasp pose control stage: one RGB-D frame -> detections with initial 4-DoF grasps."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from grasping.perception.candidates import CandidateConfig, SearchItem, search_frame
from grasping.perception.geometric import GeometricSegmenter, GeometricSegmenterConfig
from grasping.perception.initial_grasp import (
    InitialGraspConfig,
    box_slices,
    initial_grasp,
    mask_points,
    plane_to_world,
)
from grasping.perception.keypoints import compute_keypoints
from grasping.perception.plane import Plane, fit_table_plane, height_map
from grasping.perception.quality import (
    CloudModel,
    QualityConfig,
    build_model,
    table_plane_world,
)
from grasping.perception.segmentation import Segmentation, Segmenter
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import RGBDFrame, pixel_indices
from teleograsp.core.grasp import Grasp
from teleograsp.core.transforms import transform_points


@dataclass(frozen=True)
class DetectionConfig:
    """Settings of :func:`detect`.

    Attributes:
        segmenter: the default (geometric) segmenter's settings, used when none is passed.
        grasp: the initial grasp's settings.
        min_score: detections whose mask score is below this are dropped.
        candidates: "search" (default) or "paper": the paper's initial grasp is one candidate
            among those
            searched on the observed cloud (:mod:`grasping.perception.candidates`), every one
            checked against the cloud and the table with the gripper's geometry and scored by
            its quality in [0, 1]; ``Detection.initial_grasp`` is the best. "paper": the
            paper's method as written: the key-point grasp alone, unchecked, scored by its key
            points' confidence (``--engine.detection.candidates paper``). The search is the
            default since it was measured on the tuning seeds 0 and 7 (Table I ``ours``, 100
            objects each, paper -> search: attempt-centric 72.6% -> 97.0% and 77.1% ->
            95.1%, object-centric 83% -> 98% and 83% -> 96%; per category never below the
            paper's but seed 7's toys, 33/34 against 34/34).
        search: what the search tries.
        quality: the candidate check's settings.
    """

    segmenter: GeometricSegmenterConfig = field(default_factory=GeometricSegmenterConfig)
    grasp: InitialGraspConfig = field(default_factory=InitialGraspConfig)
    min_score: float = 0.0
    candidates: Literal["search", "paper"] = "search"
    search: CandidateConfig = field(default_factory=CandidateConfig)
    quality: QualityConfig = field(default_factory=QualityConfig)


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
        initial_grasp: the best grasp (``candidates[0]``), or None. With the search a full
            6-DoF pose (top-down, or tilted for an edge pinch), score = its quality in [0, 1];
            with ``candidates="paper"`` the paper's 4-DoF grasp.
        rejection: why there is no initial grasp, when there is none.
        info: measurements (object height, extent, key points in the world), JSON-serialisable.
        candidates: every grasp that passed the check, best first (the paper's grasp alone
            with ``candidates="paper"``).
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
    candidates: tuple[Grasp, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no mask or points)."""
        return {
            "object_id": self.object_id, "box": self.box.tolist(), "score": self.score,
            "keypoints_uv": np.round(self.keypoints_uv, 2).tolist(),
            "keypoint_conf": np.round(self.keypoint_conf, 4).tolist(),
            "num_points": int(self.points_camera.shape[0]),
            "initial_grasp": None if self.initial_grasp is None else self.initial_grasp.to_dict(),
            "rejection": self.rejection, "info": self.info,
            "num_candidates": len(self.candidates),
        }


@dataclass(frozen=True)
class DetectionResult:
    """All detections of one frame.

    Attributes:
        detections: one per segmented object (with or without a grasp).
        timings: seconds per stage: ``segmentation``, ``keypoints``, ``pose``, ``total``.
        reason: why nothing was found or no grasp exists, else None.
        plane: the table plane fitted to the frame (camera frame), if one was found.
        solid: the frame's observed solid the search checked every candidate against (every
            detection's points and the unclaimed ones, :func:`unclaimed_points`), for checking
            other grasps of this frame the same way (the demonstration-derived ones); None
            without the search.
    """

    detections: list[Detection]
    timings: dict[str, float]
    reason: str | None = None
    plane: Plane | None = None
    solid: CloudModel | None = None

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


UNCLAIMED_STEP = 2  # px: the unclaimed solid is sampled on every 2nd pixel
UNCLAIMED_GAP = 1  # sampled px: pixels this near a mask are its outline, not other solid
UNCLAIMED_REACH = 0.07  # m: unclaimed solid this far beyond the objects can meet a finger


def unclaimed_points(frame: RGBDFrame, masks: list[NDArray[np.bool_]], plane: Plane,
                     min_height: float, max_height: float) -> NDArray[np.float64]:
    """Camera-frame points (M, 3) of the solid no mask claims: pixels with depth standing
    between ``min_height`` and ``max_height`` above ``plane`` outside every mask (and its
    outline), on every ``UNCLAIMED_STEP``-th pixel. A sliver the segmenter dropped (too small,
    cut away between depth edges) is still there for the fingers to land on.

    Args:
        frame: the frame.
        masks: (H, W) bool masks of the detections.
        plane: the table plane (camera frame).
        min_height: least height (m) above the plane (above the table's depth noise).
        max_height: greatest height (m): what stands higher is the robot (the gripper in view),
            as for the segmenter.
    """
    s = UNCLAIMED_STEP
    depth = frame.depth[::s, ::s]
    h = height_map(frame.depth, frame.intrinsics, plane, s)
    solid = (depth > 0) & (h > min_height) & (h < max_height)
    if not solid.any():
        return np.zeros((0, 3))
    claimed = np.zeros(solid.shape, np.uint8)
    for m in masks:  # = claimed |= m[::s, ::s], on the bool mask's bytes (faster)
        np.bitwise_or(claimed, m[::s, ::s].view(np.uint8), out=claimed)
    k = 2 * UNCLAIMED_GAP + 1
    claimed = cv2.dilate(claimed, np.ones((k, k), np.uint8))
    v, u = pixel_indices(solid & (claimed == 0))
    if not v.size:
        return np.zeros((0, 3))
    return frame.deproject(u * s, v * s, depth[v, u])


def _search(frame: RGBDFrame, detections: list[Detection], plane: Plane,
            cfg: DetectionConfig) -> tuple[list[Detection], CloudModel | None]:
    """The candidate search for every detection, on one model of the frame's observed solid
    (every detection's points, so a neighbour blocks the fingers as the object itself does,
    and the solid no detection claims: :func:`unclaimed_points`)."""
    T = frame.T_world_camera
    n_w, off_w = plane_to_world(plane, T)
    try:
        table = table_plane_world(n_w, off_w)
    except InvalidInputError as e:
        return [replace(d, initial_grasp=None, candidates=(), rejection=str(e))
                for d in detections], None
    p_world = [transform_points(T, d.points_camera[:: max(1, d.points_camera.shape[0] // 800)])
               for d in detections]
    seen = np.concatenate(p_world)
    rest = unclaimed_points(frame, [d.mask for d in detections], plane,
                            cfg.quality.unclaimed_min_height, cfg.segmenter.max_height)
    bounds = None
    if len(rest):
        # The unclaimed solid within an open gripper's reach of the objects joins the model,
        # the field growing by whole cells: the objects' grid stays where it was, and a
        # sliver far away changes nothing.
        above = seen[seen @ table[:3] + table[3] > 0.0]
        if len(above):
            lo = np.array([above[:, 0].min(), above[:, 1].min()])
            hi = np.array([above[:, 0].max(), above[:, 1].max()])
            rest_w = transform_points(T, rest)
            near = np.all((rest_w[:, :2] >= lo - UNCLAIMED_REACH)
                          & (rest_w[:, :2] <= hi + UNCLAIMED_REACH), axis=1)
            if near.any():
                rest_w = rest_w[near]
                c = cfg.quality.cell
                grow_lo = np.ceil(np.maximum(lo - rest_w[:, :2].min(axis=0), 0.0) / c) * c
                grow_hi = np.ceil(np.maximum(rest_w[:, :2].max(axis=0) - hi, 0.0) / c) * c
                seen = np.concatenate([seen, rest_w])
                bounds = (lo - grow_lo, hi + grow_hi)
    # The model's own centre is never read: every candidate's balance uses its object's
    # centre (SearchItem.centre), so none is computed here (NaN = unknown).
    model = build_model(seen, table, None, cfg.quality, centre=np.full(3, np.nan),
                        bounds=bounds)
    todo = [k for k, (d, pw) in enumerate(zip(detections, p_world))
            if pw.shape[0] >= cfg.grasp.min_points and "paper_depth" in d.info]
    items = [SearchItem(detections[k].info, detections[k].initial_grasp,
                        detections[k].object_id, p_world[k],
                        np.r_[p_world[k][:, :2].mean(axis=0),
                              float(detections[k].info["table_z"])
                              + 0.5 * float(detections[k].info["object_height"])])
             for k in todo]
    found_all = dict(zip(todo, search_frame(model, items, cfg.search, cfg.quality,
                                            cfg.grasp.workspace, cfg.grasp.pregrasp_distance,
                                            seen)))
    out = []
    for k, d in enumerate(detections):
        if k not in found_all:
            out.append(d)  # rejected before any measurement: the paper's reason stands
            continue
        found, why = found_all[k]
        info = dict(d.info)
        paper = d.initial_grasp
        if paper is not None:
            info["paper_grasp"] = {"score": paper.score, "position": paper.position.tolist(),
                                   "yaw": paper.yaw, "width": paper.width}
        if d.rejection is not None:
            info["paper_rejection"] = d.rejection
        if not found and d.rejection is not None:
            why = f"{d.rejection}; searched: {why}"
        if not found and paper is not None and cfg.search.unchecked_paper > 0.0:
            # Nothing passed the check, but the paper's rule gives a grasp: tried last (the
            # check is conservative on a few millimetres of cloud: a screw, a nut).
            info["search_rejection"] = why
            found = [paper.with_(score=cfg.search.unchecked_paper * paper.score,
                                 info={**paper.info, "candidate": "paper_unchecked"})]
        out.append(replace(d, initial_grasp=found[0] if found else None,
                           rejection=None if found else why, info=info,
                           candidates=tuple(found)))
    return out, model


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
        t_kp += tb - ta
        t_pose += time.perf_counter() - tb
        detections.append(Detection(oid, mask, box, score, kp.uv, kp.conf, points, grasp,
                                    rejection, info, () if grasp is None else (grasp,)))
    solid = None
    if cfg.candidates == "search" and detections:
        ta = time.perf_counter()
        detections, solid = _search(frame, detections, plane, cfg)
        t_pose += time.perf_counter() - ta
    timings.update(keypoints=t_kp, pose=t_pose, total=time.perf_counter() - t0)
    reason = None
    if not detections:
        reason = "no detection above the score threshold"
    elif all(d.initial_grasp is None for d in detections):
        reason = "no graspable object: " + "; ".join(
            f"#{d.object_id}: {d.rejection}" for d in detections)
    return DetectionResult(detections, timings, reason, plane, solid)
