"""Perception on the MuJoCo twin's tabletop scenes (scenes.TabletopScene + the wrist camera at the
detection pose), and the initial grasps executed with real contact physics.

Ground truth (segmentation, object poses and meshes) is read only here, to score."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.perception import detect
from grasping.perception.scene_capture import (
    capture_at_detection_pose,
    execute_topdown,
)
from grasping.perception.scoring import SegmentationScore, score_capture
from robots.xarm6 import constants as C


@pytest.fixture(scope="module")
def captures():
    caps = []
    # Twelve scenes with 1 to 8 objects (about 60 objects at least half visible).
    for seed in range(20, 32):
        n = 1 + seed % 8
        cap = capture_at_detection_pose(seed, n, graspable_only=n > 4)
        caps.append((cap, cap.camera.segmentation()))  # type: ignore[attr-defined]
    yield caps
    for cap, _ in caps:
        cap.close()


def test_masks_match_ground_truth_on_tabletop_scenes(captures) -> None:
    rng = np.random.default_rng(0)
    ious = []
    for cap, _ in captures:
        result = detect(cap.frame)
        assert result.timings["total"] > 0
        scored, _names = score_capture(cap, [d.mask for d in result.detections], rng)
        ious.append(scored)
    score = SegmentationScore(np.concatenate(ious))
    assert score.ious.size >= 50
    assert score.recall >= 0.95, f"recall {score.recall:.3f} over {score.ious.size} objects"
    assert score.mean_iou >= 0.85, f"mean IoU {score.mean_iou:.3f}"


def test_grasps_are_above_the_table_and_in_the_stroke(captures) -> None:
    for cap, _ in captures:
        result = detect(cap.frame)
        for g in result.grasps:
            assert g.position[2] >= 0.002
            assert 0 < g.width <= C.GRIPPER_STROKE + 1e-9
            if g.info.get("candidate") == "pinch":  # an edge pinch: tilted, coming down
                assert -0.95 < g.approach[2] < 0.0
            else:  # 4-DoF: straight down
                np.testing.assert_allclose(g.approach, [0, 0, -1], atol=1e-9)
            np.testing.assert_allclose(g.pregrasp(0.15)[:3, 3], g.position - 0.15 * g.approach)
            assert 0.0 < g.score <= 1.0
        for d in result.detections:
            assert (d.initial_grasp is None) != (d.rejection is None)


def test_initial_grasps_lift_single_objects() -> None:
    """Four random graspable objects, one at a time: at least three lifted >= 10 cm and held.
    (Misses are many-coloured objects the geometric segmenter splits into parts, e.g. a toy car
    grasped by a wheel.)"""
    lifted = []
    for seed in (0, 1, 3, 6):
        cap = capture_at_detection_pose(seed, 1, graspable_only=True, x_range=(0.3, 0.5),
                                        y_range=(-0.12, 0.12))
        try:
            result = detect(cap.frame)
            assert result.grasps, result.reason
            rise = execute_topdown(cap, result.grasps[0], object_index=0)
            lifted.append((cap.scene.object_names[0], round(rise, 3)))  # type: ignore[attr-defined]
        finally:
            cap.close()
    assert sum(r > 0.10 for _, r in lifted) >= 3, lifted


def test_detect_scene_seed_3_reaches_the_pose_and_sees_objects(tmp_path) -> None:
    # Seed 3 used to drop a 25 cm storage box under the gripper: the move to the detection pose
    # wedged it on the fingers and `grasping detect --scene-seed 3` returned nothing, exit 0.
    from grasping.perception.cli import DetectArgs, run

    out = run(DetectArgs(scene_seed=3, overlay=tmp_path / "overlay.png"))
    assert len(out["detections"]) >= 3
    assert (tmp_path / "overlay.png").stat().st_size > 0


def test_an_object_on_the_arm_at_the_detection_pose_raises() -> None:
    from scenes.rig import TwinCell
    from scenes.tabletop import TabletopConfig
    from teleograsp.core.errors import ArmError

    # Seed 3's scene as it was without the keep-out (arm_clearance=1 switches it off).
    cell = TwinCell.build(TabletopConfig(n_objects=5, seed=3, arm_clearance=1.0))
    with pytest.raises(ArmError, match="storage_box"):
        cell.go_to_detection_pose()
