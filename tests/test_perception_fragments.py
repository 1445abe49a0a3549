"""Object-level segmentation: fragments of one object merge, touching objects stay apart (on
hand-made label images and height maps, and on a twin scene with a bowl; ground truth read
only to score)."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.perception import GeometricSegmenter, GeometricSegmenterConfig
from grasping.perception.regions import FragmentParams, merge_fragments
from grasping.perception.scoring import score_labels
from scenes.synthetic import make_scene

MPP = 0.0015  # metres per pixel at stride 2 from 0.45 m


def n_labels(lab: np.ndarray) -> int:
    return int(np.unique(lab[lab > 0]).size)


def test_a_bowls_rim_and_base_merge() -> None:
    # A ring (the rim, 50 mm high) around a disc (the base inside, 8 mm), cut apart along the
    # steep inner wall: one object.
    yy, xx = np.mgrid[:120, :120]
    r = np.hypot(yy - 60, xx - 60)
    lab = np.zeros((120, 120), np.int32)
    lab[(r >= 30) & (r < 45)] = 1
    lab[r < 30] = 2
    height = np.where(lab == 1, 0.05, np.where(lab == 2, 0.008, 0.0)).astype(np.float32)
    out = merge_fragments(lab, height, lab > 0, FragmentParams(), 4, MPP)
    assert n_labels(out) == 1
    # With the container rule off, nothing else would join them (a depth step all round).
    off = FragmentParams(enclosed_share=0.0, wrap_share=0.0)
    assert n_labels(merge_fragments(lab, height, lab > 0, off, 4, MPP)) == 2


def test_colour_cut_parts_of_one_surface_merge() -> None:
    # One dome cut in two by a colour edge: the surface runs on across the cut.
    yy, xx = np.mgrid[:100, :100]
    r = np.hypot(yy - 50, xx - 50)
    lab = np.zeros((100, 100), np.int32)
    lab[(r < 35) & (xx < 50)] = 1
    lab[(r < 35) & (xx >= 50)] = 2
    height = np.where(r < 35, 0.03 * np.sqrt(np.clip(1 - (r / 35) ** 2, 0, 1)), 0.0)
    out = merge_fragments(lab, height.astype(np.float32), lab > 0, FragmentParams(), 4, MPP)
    assert n_labels(out) == 1


@pytest.mark.parametrize("h2", [0.03, 0.05])
def test_two_touching_boxes_stay_apart(h2: float) -> None:
    # Two blocks side by side, touching along a side: of different heights (a depth step)
    # and of the same height (two convex flat tops whose union is less convex).
    lab = np.zeros((100, 120), np.int32)
    lab[20:80, 10:60] = 1
    lab[30:70, 60:100] = 2
    height = np.where(lab == 1, 0.05, np.where(lab == 2, h2, 0.0)).astype(np.float32)
    out = merge_fragments(lab, height, lab > 0, FragmentParams(), 4, MPP)
    assert n_labels(out) == 2


def test_a_tools_shaft_joins_its_handle() -> None:
    # A handle (20 mm high) and a thin shaft (6 mm) meeting end-on: one tool.
    lab = np.zeros((60, 160), np.int32)
    lab[20:40, 10:70] = 1
    lab[27:33, 70:150] = 2
    height = np.where(lab == 1, 0.02, np.where(lab == 2, 0.006, 0.0)).astype(np.float32)
    out = merge_fragments(lab, height, lab > 0, FragmentParams(), 4, MPP)
    assert n_labels(out) == 1


def test_touching_objects_in_a_rendered_row_stay_apart() -> None:
    for seed, kinds in ((1, ("box",)), (3, ("cylinder",))):
        sc = make_scene(seed, 4, touching=True, kinds=kinds, noise_std=0.002)
        s = GeometricSegmenter().segment(sc.frame)
        gt = np.full(sc.frame.shape, -1, np.int32)
        for i, m in enumerate(sc.gt_masks):
            gt[m] = i
        score = score_labels(gt, np.ones(len(sc.objects), bool),
                             [f"o_{i}" for i in range(len(sc.objects))], s.masks)
        assert score.merged_fraction == 0.0 and score.recall == 1.0


def test_a_bowl_on_the_twin_is_one_mask() -> None:
    from grasping.perception.scene_capture import capture_at_detection_pose

    cap = capture_at_detection_pose(527, 4)  # bench scene 27: the bowl split in rim and base
    try:
        gt = cap.camera.segmentation()
        names = list(cap.scene.object_names)
        bowl = [i for i, n in enumerate(names) if "bowl" in n]
        assert bowl
        scored = np.isin(np.arange(len(names)), bowl)
        old = GeometricSegmenter(GeometricSegmenterConfig(fragments=None)).segment(cap.frame)
        new = GeometricSegmenter(GeometricSegmenterConfig(fragments=FragmentParams())).segment(
            cap.frame)
        s_old = score_labels(gt, scored, names, old.masks)
        s_new = score_labels(gt, scored, names, new.masks)
    finally:
        cap.close()
    assert s_old.parts.max() >= 2  # the segmenter before object-level merging split it
    assert (s_new.parts == 1).all() and s_new.recall == 1.0 and s_new.merged_fraction == 0.0
