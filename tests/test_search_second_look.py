"""Look again instead of giving up: an object the image border cuts gets a second picture from
straight above it, and the grasp found there picks it up (issue 14, item 4)."""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from grasping.search import (  # noqa: E402
    LOOK_RADIUS,
    detect_searcher,
    look_plan,
    look_targets,
    search_with_second_looks,
)
from scenes.tabletop import TabletopConfig  # noqa: E402
from teleograsp.bench.execute import execute_and_score  # noqa: E402
from teleograsp.bench.world import SCENE_AREA, World, library_for  # noqa: E402

pytestmark = pytest.mark.slow


@contextmanager
def apple_at(y: float, x: float = 0.40, name: str = "apple") -> Iterator[World]:
    """The benchmark's world with one upright apple (or ``name``) at ``x``, ``y`` m (within
    1 mm); closed on the way out."""
    cfg = TabletopConfig(objects=(name,), seed=1, x_range=(x, x + 0.001),
                         y_range=(y, y + 0.001), random_rest=False)
    w = World.build(cfg, library_for(None))
    try:
        yield w
    finally:
        w.close()


def test_object_cut_by_the_border_is_grasped_from_a_second_look() -> None:
    with apple_at(0.225) as w:
        frame, _ = w.capture()
        q = w.arm.get_state().q
        first = detect_searcher()(frame, q)
        assert first.grasps == [] and "border" in str(first.detections[0].rejection)
        pts = look_targets(first, frame)
        assert len(pts) == 1 and abs(pts[0][1] - 0.225) < 0.05
        res = search_with_second_looks(frame, q, detect_searcher(), w.look_over)
        assert len(res.frames) == 2 and res.view_of[-1] == 1
        g = res.ranked()[0]
        assert g.info.get("second_look") and np.linalg.norm(g.position[:2] - [0.40, 0.225]) < 0.02
        w.arm.move_to_joints(w.q_detection)
        out = execute_and_score(w, g, 0)
        assert out.success, out


def test_a_large_plates_rim_grasp_far_from_the_point_looked_at_is_kept() -> None:
    # The second picture is taken over the cut mask's centroid; the plate's rim grasp lies
    # about its radius (9.5 cm) from there, farther than LOOK_RADIUS: the plate still counts,
    # because its observed points cover the point looked at.
    with apple_at(-0.15, x=0.48, name="plate_large") as w:
        frame, _ = w.capture()
        q = w.arm.get_state().q
        first = detect_searcher()(frame, q)
        assert first.grasps == [] and "border" in str(first.detections[0].rejection)
        p = look_targets(first, frame)[0]
        res = search_with_second_looks(frame, q, detect_searcher(), w.look_over)
        g = res.ranked()[0]
        assert g.info.get("second_look") and g.info.get("candidate") == "rim"
        assert np.linalg.norm(g.position[:2] - p[:2]) > LOOK_RADIUS
        w.arm.move_to_joints(w.q_detection)
        out = execute_and_score(w, g, 0)
        assert out.success, out


def test_a_grasp_found_on_a_mask_the_border_cuts_is_replaced_from_a_second_look() -> None:
    # A standing chips can (24 cm tall, 76 mm across) at the top edge of the view: its top is
    # half out of the picture, and the side seen alone gave a 25 mm opening that landed the
    # pads on the lid. The second picture, over it, sees the whole lid.
    cfg = TabletopConfig(objects=("chips_can",), seed=5003, x_range=SCENE_AREA[0],
                         y_range=SCENE_AREA[1])
    w = World.build(cfg, library_for(None))
    try:
        frame, _ = w.capture()
        q = w.arm.get_state().q
        first = detect_searcher()(frame, q)
        partial = [i for i, _ in look_plan(first, frame) if first.grasps_for(i)]
        assert partial
        res = search_with_second_looks(frame, q, detect_searcher(), w.look_over)
        assert not res.grasps_for(partial[0])  # the partial view's grasps are gone
        g = res.ranked()[0]
        assert g.info.get("second_look") and g.width > 0.076
        w.arm.move_to_joints(w.q_detection)
        out = execute_and_score(w, g, 0)
        assert out.success, out
    finally:
        w.close()


def test_no_second_look_without_a_way_to_move() -> None:
    with apple_at(0.0) as w:
        frame, _ = w.capture()
        res = search_with_second_looks(frame, w.arm.get_state().q, detect_searcher(),
                                       w.look_over)
        assert len(res.frames) == 1 and res.grasps  # in full view: one picture is enough
        assert look_targets(res, frame) == []
