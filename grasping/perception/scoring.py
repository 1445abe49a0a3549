"""Scoring segmentations against simulator ground truth (tests and benchmarks only).

Everything here reads ground truth (segmentation renders, object poses and meshes); nothing in
the detection pipeline imports it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from teleograsp.core.transforms import inv_T, transform_points


def mask_iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    """Intersection over union of two (H, W) masks (0 when both are empty)."""
    return float(np.count_nonzero(a & b) / max(1, np.count_nonzero(a | b)))


def best_ious(gt_masks: list[NDArray[np.bool_]] | NDArray[np.bool_],
              masks: list[NDArray[np.bool_]] | NDArray[np.bool_]) -> NDArray[np.float64]:
    """For each ground-truth mask, the best IoU among the predicted masks, (G,)."""
    return np.array([max((mask_iou(g, m) for m in masks), default=0.0) for g in gt_masks])


def visible_fraction(capture: Any, index: int, gt_labels: NDArray[np.integer],
                     rng: np.random.Generator, samples: int = 1500) -> float:
    """Share of object ``index``'s upward-facing surface that the frame shows.

    Samples the object's library mesh at its ground-truth pose, keeps the points facing up,
    projects them into the capture's frame and counts those landing on the object's own
    ground-truth pixels (in the image and not hidden by another object).

    Args:
        capture: a :class:`grasping.perception.scene_capture.DetectionCapture`.
        index: the object's index in the scene.
        gt_labels: (H, W) ground-truth object index per pixel (``WristCamera.segmentation``).
        rng: for the surface samples.
        samples: surface points sampled.
    """
    scene = capture.scene
    mesh = scene.library.get(scene.object_types[index]).trimesh()
    pts, faces = mesh.sample(samples, return_index=True, seed=int(rng.integers(1 << 30)))
    T_world_object = list(scene.object_poses().values())[index]
    normals = mesh.face_normals[faces] @ T_world_object[:3, :3].T
    p_world = transform_points(T_world_object, pts)[normals[:, 2] > 0.2]
    frame = capture.frame
    p_cam = transform_points(inv_T(frame.T_world_camera), p_world)
    k = frame.intrinsics
    uv = np.round(k.project(p_cam, z_min=1e-6)).astype(int)
    u, v = uv[:, 0], uv[:, 1]
    inside = (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height) & (p_cam[:, 2] > 0)
    if p_world.shape[0] == 0 or not inside.any():
        return 0.0
    seen = np.zeros(len(u), bool)
    seen[inside] = gt_labels[v[inside], u[inside]] == index
    return float(seen.mean())


@dataclass(frozen=True)
class SegmentationScore:
    """Scores over many objects: ``ious`` (N,) best IoU per scored object."""

    ious: NDArray[np.float64]
    threshold: float = 0.5

    @property
    def recall(self) -> float:
        """Share of objects found (best IoU above ``threshold``)."""
        return float((self.ious > self.threshold).mean()) if self.ious.size else 0.0

    @property
    def mean_iou(self) -> float:
        """Mean IoU over the found objects."""
        found = self.ious[self.ious > self.threshold]
        return float(found.mean()) if found.size else 0.0


def score_capture(capture: Any, masks: list[NDArray[np.bool_]] | NDArray[np.bool_],
                  rng: np.random.Generator, min_visible: float = 0.5,
                  min_pixels: int = 50) -> tuple[NDArray[np.float64], list[str]]:
    """Best IoUs (and names) of the objects of a capture that are at least ``min_visible``
    visible and cover at least ``min_pixels`` pixels."""
    gt = capture.camera.segmentation()
    ious, names = [], []
    for i, name in enumerate(capture.scene.object_names):
        g = gt == i
        if np.count_nonzero(g) < min_pixels or visible_fraction(capture, i, gt, rng) < min_visible:
            continue
        ious.append(max((mask_iou(g, m) for m in masks), default=0.0))
        names.append(name)
    return np.asarray(ious, np.float64), names


@dataclass(frozen=True)
class InstanceScore:
    """Object-level scores of one or many captures (see :func:`score_instances`).

    Attributes:
        ious: (N,) best IoU per scored object (>= ``min_visible`` visible).
        parts: (N,) how many predicted masks lie mostly on each scored object (0 = missed,
            1 = one mask, >= 2 = split).
        merged: (M,) per predicted mask, whether it covers two objects.
        names: the scored objects' names, as ``ious``.
        stray: (M,) per predicted mask, whether less than half of it lies on any object (a
            false detection: the table, noise, a shadow).
    """

    ious: NDArray[np.float64]
    parts: NDArray[np.int64]
    merged: NDArray[np.bool_]
    names: tuple[str, ...] = ()
    stray: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))

    @staticmethod
    def concat(scores: list[InstanceScore]) -> InstanceScore:
        """One score over several captures."""
        return InstanceScore(np.concatenate([s.ious for s in scores] or [np.zeros(0)]),
                             np.concatenate([s.parts for s in scores]
                                            or [np.zeros(0, np.int64)]),
                             np.concatenate([s.merged for s in scores] or [np.zeros(0, bool)]),
                             tuple(n for s in scores for n in s.names),
                             np.concatenate([s.stray for s in scores] or [np.zeros(0, bool)]))

    @property
    def recall(self) -> float:
        """Share of scored objects found (best IoU > 0.5)."""
        return float((self.ious > 0.5).mean()) if self.ious.size else 0.0

    @property
    def split_fraction(self) -> float:
        """Share of scored objects split into two or more masks."""
        return float((self.parts >= 2).mean()) if self.parts.size else 0.0

    @property
    def merged_fraction(self) -> float:
        """Share of predicted masks that cover two objects."""
        return float(self.merged.mean()) if self.merged.size else 0.0


def score_instances(capture: Any, masks: list[NDArray[np.bool_]] | NDArray[np.bool_],
                    rng: np.random.Generator, min_visible: float = 0.5, min_pixels: int = 50,
                    **kwargs: float) -> InstanceScore:
    """Object-level scores of the masks of one capture against its ground truth (see
    :func:`score_labels`); objects are scored when at least ``min_visible`` visible
    (:func:`visible_fraction`) and ``min_pixels`` large."""
    gt = capture.camera.segmentation()
    names = list(capture.scene.object_names)
    scored = np.array([np.count_nonzero(gt == i) >= min_pixels
                       and visible_fraction(capture, i, gt, rng) >= min_visible
                       for i in range(len(names))], bool)
    return score_labels(gt, scored, names, masks, min_pixels=min_pixels, **kwargs)


def score_labels(gt: NDArray[np.integer], scored: NDArray[np.bool_], names: list[str],
                 masks: list[NDArray[np.bool_]] | NDArray[np.bool_], min_pixels: int = 50,
                 part_share: float = 0.5, part_cover: float = 0.05,
                 merge_cover: float = 0.2) -> InstanceScore:
    """Object-level scores of predicted masks against a ground-truth label image.

    A mask is a *part* of an object when at least ``part_share`` of the mask lies on the object
    and it covers at least ``part_cover`` of the object's pixels (and 30 pixels): an object with
    two or more parts is *split*. A mask *covers two objects* when it covers at least
    ``merge_cover`` of the pixels (and ``min_pixels``) of each of two ground-truth objects.
    Objects with ``scored`` set are scored (recall, split); every mask is scored for merging,
    and is *stray* when less than ``part_share`` of it lies on objects at all.

    Args:
        gt: (H, W) object index per pixel (-1 = none).
        scored: (G,) which objects to score.
        names: (G,) their names.
        masks: (K, H, W) predicted masks.
    """
    n_obj = len(names)
    masks_l = [np.asarray(m, bool) for m in masks]
    gt_sizes = np.bincount(gt[(gt >= 0) & (gt < n_obj)].ravel(), minlength=n_obj)[:n_obj]
    gt_sizes = gt_sizes.astype(np.float64)
    inter = np.zeros((len(masks_l), n_obj))
    for j, m in enumerate(masks_l):
        lab = gt[m]
        lab = lab[(lab >= 0) & (lab < n_obj)]
        inter[j] = np.bincount(lab.astype(np.int64), minlength=n_obj)[:n_obj]
    areas = np.array([max(1, np.count_nonzero(m)) for m in masks_l], np.float64)
    cover = inter / np.maximum(gt_sizes, 1.0)[None, :]
    merged = np.count_nonzero((cover >= merge_cover) & (inter >= min_pixels), axis=1) >= 2
    is_part = ((inter / areas[:, None] >= part_share) & (cover >= part_cover) & (inter >= 30))
    ious, parts, out_names = [], [], []
    for i, name in enumerate(names):
        if not scored[i]:
            continue
        union = areas + gt_sizes[i] - inter[:, i]
        ious.append(float((inter[:, i] / np.maximum(union, 1.0)).max(initial=0.0)))
        parts.append(int(np.count_nonzero(is_part[:, i])))
        out_names.append(name)
    stray = inter.sum(axis=1) / areas < part_share
    return InstanceScore(np.asarray(ious, np.float64), np.asarray(parts, np.int64),
                         np.asarray(merged, bool), tuple(out_names), np.asarray(stray, bool))
