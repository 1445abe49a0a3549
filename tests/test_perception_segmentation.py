"""The geometric segmenter on rendered synthetic tabletops (ground truth read only here)."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.perception import GeometricSegmenter, Segmentation, detect, fit_table_plane
from grasping.perception.segmentation import boxes_from_masks
from scenes.synthetic import make_scene
from teleograsp.core.frame import D435I_640x480, RGBDFrame
from teleograsp.core.transforms import make_T


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def match(gt: np.ndarray, masks: np.ndarray) -> list[float]:
    """Best IoU of each ground-truth mask among the predicted masks."""
    return [max((iou(g, m) for m in masks), default=0.0) for g in gt]


@pytest.fixture(scope="module")
def scenes():
    return [make_scene(seed, 1 + seed % 8, noise_std=0.002) for seed in range(16)]


def test_iou_and_recall_on_1_to_8_objects(scenes) -> None:
    seg = GeometricSegmenter()
    ious = []
    for sc in scenes:
        s = seg.segment(sc.frame)
        ious += match(sc.gt_masks, s.masks)
        assert len(s) <= len(sc.objects) + 1  # no over-segmentation of the scene
    ious = np.asarray(ious)
    assert ious.size >= 60
    found = ious > 0.5
    assert found.mean() >= 0.95, f"recall {found.mean():.3f}"
    assert ious[found].mean() >= 0.85, f"mean IoU {ious[found].mean():.3f}"


def test_plane_fit_recovers_the_table() -> None:
    sc = make_scene(4, 5, noise_std=0.002)
    plane = fit_table_plane(sc.frame.depth, sc.frame.intrinsics)
    assert plane is not None
    # Camera looks straight down from 0.45 m: normal = -z (toward the camera), offset = 0.45.
    np.testing.assert_allclose(plane.normal, [0, 0, -1], atol=0.01)
    assert plane.offset == pytest.approx(0.45, abs=0.002)
    assert plane.inlier_fraction > 0.6


def test_tilted_camera_plane_and_segments() -> None:
    sc = make_scene(5, 5, noise_std=0.002, camera_tilt_deg=25.0, camera_xy=(0.0, -0.18))
    s = GeometricSegmenter().segment(sc.frame)
    ious = np.asarray(match(sc.gt_masks, s.masks))
    assert (ious > 0.5).all() and ious.mean() > 0.85


def test_touching_objects_of_different_colour_separate() -> None:
    for seed, kinds in ((1, ("box",)), (2, ("box", "cylinder")), (3, ("cylinder",))):
        sc = make_scene(seed, 4, touching=True, kinds=kinds, noise_std=0.002)
        s = GeometricSegmenter().segment(sc.frame)
        ious = np.asarray(match(sc.gt_masks, s.masks))
        assert len(s) == len(sc.objects)
        assert (ious > 0.8).all(), ious


def test_thin_objects_are_kept() -> None:
    # A 1.5 cm screw-sized bar and a 2 cm-high plate stand out of a 4 mm threshold.
    sc = make_scene(0, 0, noise_std=0.002, extra_boxes=(
        (0.05, 0.0, 0.4, 0.03, 0.0035, 0.0075), (-0.08, 0.02, 0.0, 0.06, 0.06, 0.01)))
    s = GeometricSegmenter().segment(sc.frame)
    ious = match(sc.gt_masks, s.masks)
    assert min(ious) > 0.8, ious


def test_robot_parts_in_view_are_not_objects() -> None:
    sc = make_scene(3, 3, noise_std=0.002, fingers_in_view=True)
    s = GeometricSegmenter().segment(sc.frame)
    assert len(s) == len(sc.objects)
    assert min(match(sc.gt_masks, s.masks)) > 0.85


def test_empty_table_gives_a_reason() -> None:
    sc = make_scene(0, 0, noise_std=0.002)
    s = GeometricSegmenter().segment(sc.frame)
    assert len(s) == 0 and s.reason and "above the table" in s.reason
    r = detect(sc.frame)
    assert r.detections == [] and r.grasps == [] and r.reason


@pytest.mark.parametrize("fill", [0.0, np.nan, np.inf, -1.0])
def test_missing_depth_everywhere_gives_a_reason(fill: float) -> None:
    rgb = np.full((480, 640, 3), 128, np.uint8)
    depth = np.full((480, 640), fill, np.float32)
    frame = RGBDFrame(rgb, depth, D435I_640x480, make_T(t=[0, 0, 0.45]))
    r = detect(frame)
    assert r.grasps == [] and r.reason and "valid" in r.reason


def test_depth_holes_are_tolerated() -> None:
    sc = make_scene(6, 6, noise_std=0.002)
    rng = np.random.default_rng(0)
    d = sc.frame.depth.copy()
    d[rng.random(d.shape) < 0.15] = np.nan  # 15% of pixels without a return
    frame = RGBDFrame(sc.frame.rgb, d, sc.frame.intrinsics, sc.frame.T_world_camera)
    ious = np.asarray(match(sc.gt_masks, GeometricSegmenter().segment(frame).masks))
    assert (ious > 0.5).all() and ious.mean() > 0.8


def test_segmentation_validates_its_arrays() -> None:
    from teleograsp.core.errors import InvalidInputError

    m = np.zeros((2, 4, 4), bool)
    m[0, 1:3, 1:3] = True
    with pytest.raises(InvalidInputError, match="scores"):
        Segmentation(m, np.zeros((2, 4)), np.ones(3))
    with pytest.raises(InvalidInputError, match="masks"):
        Segmentation(np.zeros((4, 4), bool), np.zeros((1, 4)), np.ones(1))
    np.testing.assert_array_equal(boxes_from_masks(m)[0], [1, 1, 3, 3])
