"""Small objects near the depth noise floor: a lying screw a few millimetres high is an object,
the noisy empty table is not (the noise-aware threshold of the geometric segmenter)."""

from __future__ import annotations

import numpy as np
import pytest

from grasping.perception import GeometricSegmenter, GeometricSegmenterConfig
from grasping.perception.geometric import table_noise
from grasping.perception.plane import fit_table_plane, height_map
from scenes.depth_noise import D435I_NOISE, apply_depth_noise, depth_sigma
from scenes.synthetic import make_scene
from teleograsp.core.frame import RGBDFrame

# A lying x0.8 M3x15 screw, as boxes (x, y, yaw, half sizes): a 12 x 2.4 x 2.4 mm shaft and a
# 4.4 x 4.4 x 2.4 mm head at its end.
SCREW = ((0.02, 0.01, 0.5, 0.006, 0.0012, 0.0012),
         (0.02 + 0.0078 * np.cos(0.5), 0.01 + 0.0078 * np.sin(0.5), 0.5, 0.0022, 0.0022, 0.0012))


def _d435i(frame: RGBDFrame, seed: int) -> RGBDFrame:
    """``frame`` (exact depth) with the D435i noise model's depth."""
    rng = np.random.default_rng(seed)
    depth = apply_depth_noise(frame.depth, frame.rgb, frame.intrinsics, D435I_NOISE, rng)
    return RGBDFrame(frame.rgb, depth, frame.intrinsics, frame.T_world_camera)


@pytest.fixture(scope="module")
def screw_scene():
    return make_scene(0, 0, extra_boxes=SCREW)


@pytest.fixture(scope="module")
def empty_scene():
    return make_scene(0, 0)


def test_a_lying_2mm_screw_is_one_object(screw_scene) -> None:
    gt = screw_scene.gt_masks.any(axis=0)
    assert 30 < gt.sum() < 90  # the few pixels of the screw at 0.45 m
    for seed in range(6):
        s = GeometricSegmenter().segment(_d435i(screw_scene.frame, seed))
        assert len(s) == 1, (seed, [int(m.sum()) for m in s.masks])
        m = s.masks[0]
        assert (m & gt).sum() / m.sum() > 0.7 and (m & gt).sum() / gt.sum() > 0.5


def test_the_fixed_threshold_alone_misses_it(screw_scene) -> None:
    # The reason for the noise-aware threshold: 2.5 mm and 60 pixels cut the screw away.
    cfg = GeometricSegmenterConfig(noise_k=0.0, min_object_area=60 * (0.45 / 615.0) ** 2)
    found = [len(GeometricSegmenter(cfg).segment(_d435i(screw_scene.frame, seed)))
             for seed in range(6)]
    assert sum(found) <= 2, found


def test_the_noisy_empty_table_has_no_object(empty_scene) -> None:
    for seed in range(12):
        s = GeometricSegmenter().segment(_d435i(empty_scene.frame, seed))
        assert len(s) == 0 and s.reason and "above the table" in s.reason, seed


def test_table_noise_is_measured_as_sigma_over_z_squared(empty_scene) -> None:
    frame = _d435i(empty_scene.frame, 0)
    plane = fit_table_plane(frame.depth, frame.intrinsics)
    assert plane is not None
    h = height_map(frame.depth, frame.intrinsics, plane)
    c = table_noise(h, frame.depth, frame.depth > 0, 0.0025, step=1)
    z = 0.45
    # One pixel: the disparity noise plus the 1 mm quantum (uniform, variance q^2 / 12).
    sigma = float(depth_sigma(np.array(z), frame.intrinsics.fx, D435I_NOISE))
    expected = np.hypot(sigma, D435I_NOISE.quantum / np.sqrt(12.0))
    assert c * z * z == pytest.approx(expected, rel=0.25)


def test_exact_depth_keeps_the_floor(empty_scene, screw_scene) -> None:
    # No noise measured: the threshold is min_height_floor, the table still has no object.
    assert len(GeometricSegmenter().segment(empty_scene.frame)) == 0
    assert len(GeometricSegmenter().segment(screw_scene.frame)) == 1


def test_least_area_is_metric() -> None:
    # The same 6 mm cube is an object from 0.45 m and from 0.25 m (more pixels nearer).
    cube = ((0.0, 0.0, 0.0, 0.003, 0.003, 0.003),)
    for height in (0.45, 0.25):
        sc = make_scene(1, 0, height=height, extra_boxes=cube)
        s = GeometricSegmenter().segment(_d435i(sc.frame, 1))
        assert len(s) == 1, height
    # A least area above the cube's footprint drops it at any distance.
    big = GeometricSegmenterConfig(min_object_area=1e-4)
    for height in (0.45, 0.25):
        sc = make_scene(1, 0, height=height, extra_boxes=cube)
        assert len(GeometricSegmenter(big).segment(_d435i(sc.frame, 1))) == 0


def test_twin_lying_small_screw_is_detected_once() -> None:
    """The twin: Table II's never-demonstrated x0.8 M3x15 screw lying on the table, seen from
    the detection pose with the D435i noise model, is one detection in every picture."""
    from grasping.perception import detect
    from scenes.tabletop import TabletopConfig
    from teleograsp.bench.world import HARD_AREA, World, hard_library_for

    cfg = TabletopConfig(objects=("screw_m3_15mm_x080",), seed=424242,
                         x_range=HARD_AREA[0], y_range=HARD_AREA[1])
    world = World.build(cfg, hard_library_for(None))
    try:
        for _ in range(3):
            frame, _ = world.capture()
            gt = world.camera.segmentation() >= 0
            res = detect(frame)
            assert len(res.detections) == 1, res.reason
            m = np.asarray(res.detections[0].mask, bool)
            assert (m & gt).sum() / m.sum() > 0.7
    finally:
        world.close()
