"""Initial 4-DoF grasps on rendered synthetic tabletops: position, yaw, width, height, and the
rejections (ground truth read only here)."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.perception import DetectionConfig, InitialGraspConfig, detect
from robots.xarm6 import constants as C
from robots.xarm6.safety import Workspace
from scenes.synthetic import SyntheticScene, make_scene
from teleograsp.core.frame import RGBDFrame
from teleograsp.core.transforms import make_T, rot_z


def matched(scene: SyntheticScene, result):
    """(object, detection) pairs, by best mask IoU."""
    out = []
    for g, obj in zip(scene.gt_masks, scene.objects):
        ious = [float((g & d.mask).sum() / max(1, (g | d.mask).sum())) for d in result.detections]
        if ious and max(ious) > 0.5:
            out.append((obj, result.detections[int(np.argmax(ious))]))
    return out


def yaw_error_deg(yaw: float, ref: float) -> float:
    d = (yaw - ref + np.pi / 2) % np.pi - np.pi / 2
    return float(np.rad2deg(abs(d)))


@pytest.fixture(scope="module")
def scenes():
    out = [make_scene(seed, 2 + seed % 6, noise_std=0.002) for seed in range(10)]
    out.append(make_scene(50, 4, noise_std=0.002, camera_tilt_deg=20.0, camera_xy=(0.0, -0.15)))
    out.append(make_scene(0, 0, noise_std=0.002, extra_boxes=(  # boxes at known yaws
        (-0.1, -0.08, 0.2, 0.04, 0.015, 0.02), (0.1, -0.08, 1.0, 0.03, 0.02, 0.03),
        (-0.1, 0.08, -0.7, 0.05, 0.025, 0.015), (0.1, 0.08, 2.5, 0.025, 0.012, 0.04))))
    return out


def test_symmetric_objects_centre_and_boxes_yaw(scenes) -> None:
    # The paper's grasp: centred on symmetric objects, across a box's short side. (The search
    # moves grasps along objects by design; tests/test_perception_candidates.py checks it.)
    n_sym = n_box = 0
    for sc in scenes:
        result = detect(sc.frame, config=DetectionConfig(candidates="paper"))
        for obj, det in matched(sc, result):
            g = det.initial_grasp
            if g is None:
                assert det.rejection
                continue
            if obj.kind in ("cylinder", "sphere", "disc"):
                n_sym += 1
                err = np.linalg.norm(g.position[:2] - obj.position[:2])
                assert err < 0.01, f"{obj.kind}: {1000 * err:.1f} mm off centre"
            if obj.kind == "box" and abs(obj.half_size[0] - obj.half_size[1]) > 0.004:
                n_box += 1
                short_axis = obj.yaw + (np.pi / 2 if obj.half_size[0] > obj.half_size[1] else 0)
                assert yaw_error_deg(g.yaw, short_axis) < 5.0
                assert g.width == pytest.approx(2 * min(obj.half_size[:2]) + 0.02, abs=0.006)
    assert n_sym >= 15 and n_box >= 4


def test_grasp_height_is_between_table_and_top(scenes) -> None:
    # The paper's depth rule exactly; the searched grasps (depth is one of the searched
    # variables) stay between the table and the top with the pads on the object.
    for sc in scenes:
        for mode in ("paper", "search"):
            _check_heights(sc, detect(sc.frame, config=DetectionConfig(candidates=mode)), mode)


def _check_heights(sc: SyntheticScene, result, mode: str) -> None:
    for obj, det in matched(sc, result):
        for g in det.candidates:
            top = obj.position[2] + obj.half_size[2]
            assert g.position[2] >= 0.004 - 1e-3  # never into the table
            assert g.position[2] < top
            pad_lo, pad_hi = g.position[2] - 0.0025, g.position[2] + 0.0375
            np.testing.assert_allclose(g.pregrasp(C.PREGRASP_DISTANCE)[:3, 3],
                                       g.position - C.PREGRASP_DISTANCE * g.approach)
            if mode == "search":
                assert min(pad_hi, top) - max(pad_lo, 0.0) >= min(top, 0.04) - 0.02
                assert g.provenance == "initial" and 0 < g.score <= 1
                continue
            # Pads (40 mm above the TCP from 2.5 mm below it) centred at mid-height, at most
            # 4 cm below the top, never into the table.
            expected = max(top - min(0.04, top / 2 + 0.0175), 0.004)
            assert abs(g.position[2] - expected) < 0.004
            assert pad_lo - 0.004 <= top / 2 <= pad_hi + 0.004 or top > 0.045
            assert min(pad_hi, top) - max(pad_lo, 0.0) >= min(top, 0.04) - 0.006
            assert g.provenance == "initial" and 0 < g.score <= 1
            assert g.object_id == det.object_id


def test_too_wide_object_is_rejected_with_a_reason() -> None:
    sc = make_scene(0, 0, noise_std=0.002, extra_boxes=((0.0, 0.0, 0.3, 0.07, 0.06, 0.02),))
    r = detect(sc.frame, config=DetectionConfig(candidates="paper"))
    assert len(r.detections) == 1 and r.grasps == []
    assert "stroke" in (r.detections[0].rejection or "") and r.reason
    # The candidate search records the paper's reason; whatever it finds instead is no
    # top-down grasp across the object (a chord across a corner, a pinch or none).
    (d,) = detect(sc.frame).detections
    assert "stroke" in d.info["paper_rejection"]
    assert all(g.info["candidate"] in ("chord", "pinch", "rim") for g in d.candidates)


def test_outside_the_workspace_is_rejected() -> None:
    sc = make_scene(2, 3, noise_std=0.002)
    small = Workspace(lower=(0.5, 0.5, -0.02), upper=(0.9, 0.9, 0.9))
    r = detect(sc.frame, config=DetectionConfig(grasp=InitialGraspConfig(workspace=small)))
    assert r.detections and r.grasps == []
    assert all("workspace" in (d.rejection or "") for d in r.detections)


def test_object_at_the_image_border() -> None:
    # A cylinder cut by the border across its width: no grasp, with the reason.
    sc = make_scene(0, 0, noise_std=0.002, extra_boxes=((0.0, 0.185, 0.0, 0.05, 0.02, 0.02),))
    r = detect(sc.frame)
    assert len(r.detections) == 1
    d = r.detections[0]
    assert d.initial_grasp is None and "border" in (d.rejection or "")


def test_camera_pose_moves_the_grasps_with_it() -> None:
    # The same frame with T_world_camera turned 90 deg about z and shifted: the paper's grasps
    # follow exactly; the searched ones (on a world-aligned 4 mm height field) keep their
    # qualities to within the field's resolution.
    sc = make_scene(3, 4, noise_std=0.002)
    T_shift = make_T(rot_z(np.pi / 2), [0.4, 0.05, 0.0])
    f2 = RGBDFrame(sc.frame.rgb, sc.frame.depth, sc.frame.intrinsics,
                   T_shift @ sc.frame.T_world_camera)
    q1 = sorted((g.object_id, g.score) for g in detect(sc.frame).grasps)
    q2 = sorted((g.object_id, g.score) for g in detect(f2).grasps)
    assert [i for i, _ in q1] == [i for i, _ in q2] and q1
    np.testing.assert_allclose([q for _, q in q1], [q for _, q in q2], atol=0.08)
    paper = DetectionConfig(candidates="paper")
    g1 = sorted(detect(sc.frame, config=paper).grasps, key=lambda g: g.object_id)
    g2 = sorted(detect(f2, config=paper).grasps, key=lambda g: g.object_id)
    assert len(g1) == len(g2) > 0
    for a, b in zip(g1, g2):
        np.testing.assert_allclose(T_shift[:3, :3] @ a.position + T_shift[:3, 3], b.position,
                                   atol=1e-6)
        assert yaw_error_deg(b.yaw, a.yaw + np.pi / 2) < 0.05
        assert b.width == pytest.approx(a.width)


def test_no_grasp_below_the_table_on_a_thin_sheet() -> None:
    # A 2 mm and a 5 mm sheet: the noise-aware foreground sees both (it finds 2.4 mm screws),
    # the 2 mm one gets no grasp (the pads would hit the table) and every grasp stays above it.
    sc = make_scene(0, 0, noise_std=0.002, extra_boxes=(
        (0.06, 0.0, 0.0, 0.04, 0.03, 0.001), (-0.06, 0.0, 0.0, 0.03, 0.02, 0.0025)))
    r = detect(sc.frame)
    assert len(r.detections) <= 2
    for d in r.detections:
        if d.info.get("object_height", 1.0) < 0.003:
            assert d.initial_grasp is None and "collide with the table" in (d.rejection or "")
    assert r.grasps
    for g in r.grasps:
        assert g.position[2] >= 0.003


def test_too_flat_object_is_rejected_for_table_collision() -> None:
    sc = make_scene(0, 0, extra_boxes=((0.0, 0.0, 0.3, 0.04, 0.02, 0.0016),))  # 3.2 mm tall
    r = detect(sc.frame)
    assert len(r.detections) == 1 and r.grasps == []
    assert "collide with the table" in (r.detections[0].rejection or "")
