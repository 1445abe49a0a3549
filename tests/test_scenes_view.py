"""The table area in the wrist camera's view at the detection pose, and the scenes built in it."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from scenes.view import detection_camera_pose, detection_view_area
from teleograsp.core.errors import InvalidInputError
from teleograsp.core.frame import D435I_640x480
from teleograsp.core.transforms import inv_T, transform_points


def test_the_view_area_is_the_image_footprint_less_the_margin():
    (x0, x1), (y0, y1) = detection_view_area(margin=0.0)
    T = detection_camera_pose()
    pts = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x0, y1, 0.0], [x1, y1, 0.0]])
    uv = D435I_640x480.project(transform_points(inv_T(T), pts))
    # the corners of the zero-margin area are the corners of the image
    assert np.allclose(np.sort(uv[:, 0]), [0, 0, 640, 640], atol=1e-6)
    assert np.allclose(np.sort(uv[:, 1]), [0, 0, 480, 480], atol=1e-6)
    (a0, a1), (b0, b1) = detection_view_area(margin=0.05)
    assert np.allclose([a0 - x0, x1 - a1, b0 - y0, y1 - b1], 0.05)
    with pytest.raises(InvalidInputError, match="no table area"):
        detection_view_area(margin=0.5)


def test_the_benchmark_areas_lie_in_the_view():
    from teleograsp.bench.world import HARD_AREA, SCENE_AREA

    (x0, x1), (y0, y1) = detection_view_area()
    for (ax0, ax1), (ay0, ay1) in (SCENE_AREA, HARD_AREA):
        assert x0 <= ax0 < ax1 <= x1 and y0 <= ay0 < ay1 <= y1


def test_the_apps_default_scene_has_every_object_in_view():
    """The default `webteleop` scene (5 objects) on several seeds: every object's centre in the
    view area (the old defaults placed objects up to 25 cm off-centre, out of the picture)."""
    from scenes.tabletop import TabletopConfig, TabletopScene

    (x0, x1), (y0, y1) = detection_view_area()
    for seed in range(4):
        scene = TabletopScene.build(TabletopConfig(n_objects=5, seed=seed, x_range=(x0, x1),
                                                   y_range=(y0, y1)))
        for name, box in zip(scene.object_names, scene.object_aabbs()):
            c = box.mean(axis=0)  # the footprint's centre (a mesh origin may be at one end)
            assert x0 - 0.01 <= c[0] <= x1 + 0.01 and y0 - 0.01 <= c[1] <= y1 + 0.01, name
